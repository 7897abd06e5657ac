//! The bench journal (`OUT/episodes.jsonl`): every finished episode is appended as one JSON line
//! the moment it ends, so a long run that is stopped keeps what it finished, and `bench --resume`
//! runs only the (map, planner) pairs the journal lacks.
//!
//! The first line is a header with the settings that change an episode's result (task, seed,
//! step limit); a resumed run must have the same ones. A last line cut short (the process was
//! killed while writing it) is dropped; a bad line anywhere else is an error.

use super::EpisodeRecord;
use crate::plan::Task;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use thiserror::Error;

/// The journal's file name in a bench output folder.
pub const JOURNAL_FILE: &str = "episodes.jsonl";

/// Journal errors.
#[derive(Debug, Error)]
pub enum JournalError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: line {line} is not a bench journal line: {why}")]
    Bad {
        path: PathBuf,
        line: usize,
        why: String,
    },
    #[error(
        "{path} was written by a run with other settings ({found}); this run has {want}: \
         use another --out, or run without --resume to start it again"
    )]
    Mismatch {
        path: PathBuf,
        found: String,
        want: String,
    },
}

/// The settings a resumed run must share with the journal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JournalHeader {
    pub task: Task,
    pub seed: u64,
    pub max_steps: Option<usize>,
}

impl JournalHeader {
    fn describe(&self) -> String {
        let limit = self
            .max_steps
            .map_or("the map's default".to_string(), |n| n.to_string());
        format!(
            "task {}, seed {}, step limit {limit}",
            self.task.name(),
            self.seed
        )
    }
}

#[derive(Serialize, Deserialize)]
struct HeaderLine {
    cogniplan_bench_journal: u32,
    #[serde(flatten)]
    header: JournalHeader,
}

/// An open journal that finished episodes are appended to (from any worker thread).
pub struct Journal {
    path: PathBuf,
    file: Mutex<File>,
}

impl Journal {
    /// Starts a new journal at `path` (an old one is replaced).
    pub fn create(path: &Path, header: &JournalHeader) -> Result<Journal, JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = File::create(path).map_err(io)?;
        let line = HeaderLine {
            cogniplan_bench_journal: 1,
            header: header.clone(),
        };
        let text = serde_json::to_string(&line).map_err(|e| io(e.into()))?;
        writeln!(file, "{text}").map_err(io)?;
        file.flush().map_err(io)?;
        Ok(Journal {
            path: path.to_path_buf(),
            file: Mutex::new(file),
        })
    }

    /// Opens the journal at `path` to go on with it: the episodes it holds, and the journal that
    /// appends to it. Without a file there (or with an empty one) this is [`Journal::create`]
    /// with no episodes.
    pub fn resume(
        path: &Path,
        header: &JournalHeader,
    ) -> Result<(Journal, Vec<EpisodeRecord>), JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(io(e)),
        };
        if text.is_empty() {
            // No journal yet (or stopped before its header was written): start one.
            return Ok((Journal::create(path, header)?, Vec::new()));
        }
        let (found, recs, keep) = parse(path, &text)?;
        if &found != header {
            return Err(JournalError::Mismatch {
                path: path.to_path_buf(),
                found: found.describe(),
                want: header.describe(),
            });
        }
        let file = OpenOptions::new().append(true).open(path).map_err(io)?;
        // Drop a last line cut short, so that the next record starts on a line of its own.
        file.set_len(keep as u64).map_err(io)?;
        Ok((
            Journal {
                path: path.to_path_buf(),
                file: Mutex::new(file),
            },
            recs,
        ))
    }

    /// Appends one finished episode (written and flushed at once).
    pub fn append(&self, rec: &EpisodeRecord) -> Result<(), JournalError> {
        let io = |source| JournalError::Io {
            path: self.path.clone(),
            source,
        };
        let text = serde_json::to_string(rec).map_err(|e| io(e.into()))?;
        let mut f = self
            .file
            .lock()
            .map_err(|_| io(std::io::Error::other("the journal lock is poisoned")))?;
        writeln!(f, "{text}").map_err(io)?;
        f.flush().map_err(io)
    }
}

/// The header and the episodes of the journal at `path` (a last line cut short is left out), to
/// report on a run that is still going or was stopped.
pub fn read(path: &Path) -> Result<(JournalHeader, Vec<EpisodeRecord>), JournalError> {
    let text = std::fs::read_to_string(path).map_err(|source| JournalError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let (header, recs, _) = parse(path, &text)?;
    Ok((header, recs))
}

/// The header, the records and the length in bytes of the complete lines of a journal's text.
fn parse(
    path: &Path,
    text: &str,
) -> Result<(JournalHeader, Vec<EpisodeRecord>, usize), JournalError> {
    let bad = |line: usize, why: String| JournalError::Bad {
        path: path.to_path_buf(),
        line,
        why,
    };
    let mut lines = text.split_inclusive('\n');
    let first = lines
        .next()
        .filter(|l| l.ends_with('\n'))
        .ok_or_else(|| bad(1, "no complete header line".into()))?;
    let header = serde_json::from_str::<HeaderLine>(first)
        .map_err(|e| bad(1, format!("the header: {e}")))?
        .header;
    let (mut recs, mut keep) = (Vec::new(), first.len());
    for (i, l) in lines.enumerate() {
        if !l.ends_with('\n') {
            // Only the last line can lack its newline: the process stopped while writing it,
            // and that episode runs again.
            break;
        }
        recs.push(serde_json::from_str(l).map_err(|e| bad(i + 2, e.to_string()))?);
        keep += l.len();
    }
    Ok((header, recs, keep))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record whose median latency is NaN (written as null).
    fn rec(map: &str, travel_m: f64) -> EpisodeRecord {
        let mut r = crate::bench::test_record(map, "nearest", Task::Explore, travel_m);
        r.latency_ms_p50 = f64::NAN;
        r
    }

    fn header() -> JournalHeader {
        JournalHeader {
            task: Task::Explore,
            seed: 0,
            max_steps: None,
        }
    }

    #[test]
    fn appended_episodes_come_back_on_resume_and_a_cut_last_line_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(JOURNAL_FILE);
        let j = Journal::create(&path, &header()).unwrap();
        j.append(&rec("a", 1.5)).unwrap();
        j.append(&rec("b", 2.5)).unwrap();
        drop(j);
        let (_, recs) = Journal::resume(&path, &header()).unwrap();
        assert_eq!(recs.len(), 2);
        assert_eq!(recs[1].travel_m, 2.5);
        // NaN latencies (an episode with no decisions) are written as null and read back as NaN.
        assert!(recs[0].latency_ms_p50.is_nan());
        // The process was killed in the middle of a line: that record is dropped, the file is
        // cut back to the complete lines, and the next record lands on a line of its own.
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("{\"map\":\"c\",\"kind\":\"ro");
        std::fs::write(&path, &text).unwrap();
        let (j, recs) = Journal::resume(&path, &header()).unwrap();
        assert_eq!(recs.len(), 2);
        j.append(&rec("c", 3.5)).unwrap();
        drop(j);
        let (_, recs) = Journal::resume(&path, &header()).unwrap();
        let maps: Vec<&str> = recs.iter().map(|r| r.map.as_str()).collect();
        assert_eq!(maps, ["a", "b", "c"]);
    }

    #[test]
    fn other_settings_or_a_bad_line_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(JOURNAL_FILE);
        let j = Journal::create(&path, &header()).unwrap();
        j.append(&rec("a", 1.5)).unwrap();
        drop(j);
        let other = JournalHeader {
            seed: 3,
            ..header()
        };
        let e = Journal::resume(&path, &other).err().unwrap().to_string();
        assert!(e.contains("seed 0") && e.contains("seed 3"), "{e}");
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, format!("{text}not json\n{text}")).unwrap();
        let e = Journal::resume(&path, &header()).err().unwrap().to_string();
        assert!(e.contains("line 3"), "{e}");
        std::fs::write(&path, "{}\n").unwrap();
        let e = Journal::resume(&path, &header()).err().unwrap().to_string();
        assert!(e.contains("the header"), "{e}");
        // No journal yet, or an empty one: resuming starts one.
        let fresh = dir.path().join("none.jsonl");
        let (_, recs) = Journal::resume(&fresh, &header()).unwrap();
        assert!(recs.is_empty() && fresh.exists());
        std::fs::write(&fresh, "").unwrap();
        let (_, recs) = Journal::resume(&fresh, &header()).unwrap();
        assert!(recs.is_empty());
        assert!(std::fs::read_to_string(&fresh).unwrap().starts_with('{'));
    }
}
