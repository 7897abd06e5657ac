//! Reading a bench run's `episodes.csv` back (`cogniplan report --episodes X.csv`): the compact
//! record of a run that a repository can keep. The CSV has no progress curves or stage times, so
//! its episodes count in the tables and the paired comparisons but draw no progress curve.

use super::EpisodeRecord;
use super::report::CSV_HEADER;
use crate::plan::{Status, Task};
use thiserror::Error;

/// Why a CSV does not read as bench episodes.
#[derive(Debug, Error, PartialEq)]
pub enum CsvError {
    #[error("the first line is not the bench CSV header ({CSV_HEADER})")]
    Header,
    #[error("line {line}: {reason}")]
    Line { line: usize, reason: String },
}

fn field<T: std::str::FromStr>(v: &str, name: &str, line: usize) -> Result<T, CsvError> {
    v.parse().map_err(|_| CsvError::Line {
        line,
        reason: format!("{name} {v:?} is not valid"),
    })
}

fn named<T: serde::de::DeserializeOwned>(v: &str, name: &str, line: usize) -> Result<T, CsvError> {
    serde_json::from_value(serde_json::Value::String(v.to_string())).map_err(|_| CsvError::Line {
        line,
        reason: format!("unknown {name} {v:?}"),
    })
}

/// The episodes of a bench CSV (as [`super::report::csv`] writes it).
pub fn read(text: &str) -> Result<Vec<EpisodeRecord>, CsvError> {
    let mut lines = text.lines();
    if lines.next().map(str::trim_end) != Some(CSV_HEADER) {
        return Err(CsvError::Header);
    }
    let fields = CSV_HEADER.split(',').count();
    let mut out = Vec::new();
    for (i, l) in lines.enumerate() {
        let line = i + 2;
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = l.trim_end().split(',').collect();
        if f.len() != fields {
            return Err(CsvError::Line {
                line,
                reason: format!("{} fields, not {fields}", f.len()),
            });
        }
        let travel_m: f64 = field(f[6], "travel_m", line)?;
        let explored_rate: f64 = field(f[7], "explored_rate", line)?;
        if !(travel_m.is_finite() && travel_m >= 0.0) {
            return Err(CsvError::Line {
                line,
                reason: format!("travel_m {travel_m} is not a length in metres (>= 0)"),
            });
        }
        if !(0.0..=1.0).contains(&explored_rate) {
            return Err(CsvError::Line {
                line,
                reason: format!("explored_rate {explored_rate} is not a share in 0..=1"),
            });
        }
        out.push(EpisodeRecord {
            map: f[0].to_string(),
            kind: f[1].to_string(),
            planner: f[2].to_string(),
            task: named::<Task>(f[3], "task", line)?,
            status: named::<Status>(f[4], "status", line)?,
            success: field(f[5], "success", line)?,
            travel_m,
            explored_rate,
            steps: field(f[8], "steps", line)?,
            max_steps: field(f[9], "max_steps", line)?,
            latency_ms_p50: field(f[10], "latency_ms_p50", line)?,
            latency_ms_p95: field(f[11], "latency_ms_p95", line)?,
            latency_ms_mean: field(f[12], "latency_ms_mean", line)?,
            progress: Vec::new(),
            stages: None,
            optimal_m: None,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::report::csv;
    use crate::bench::test_record;

    #[test]
    fn a_written_csv_reads_back_without_curves() {
        let mut recs = vec![
            test_record("room_1", "nearest", Task::Explore, 123.4567),
            test_record("room_1", "cogniplan", Task::Explore, 100.0),
        ];
        recs[1].latency_ms_p50 = f64::NAN;
        let back = read(&csv(&recs)).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(
            (back[0].map.as_str(), back[0].planner.as_str()),
            ("room_1", "nearest")
        );
        assert!((back[0].travel_m - 123.457).abs() < 1e-9);
        assert_eq!(back[1].status, recs[1].status);
        assert!(back[1].latency_ms_p50.is_nan());
        assert!(
            back.iter()
                .all(|r| r.progress.is_empty() && r.stages.is_none())
        );
    }

    #[test]
    fn bad_csv_is_refused_with_the_line() {
        assert_eq!(read("map,kind\n").unwrap_err(), CsvError::Header);
        let good = csv(&[test_record("room_1", "nearest", Task::Explore, 1.0)]);
        let cut = format!("{good}room_2,room,nearest\n");
        assert!(matches!(read(&cut), Err(CsvError::Line { line: 3, .. })));
        let bad = good
            .replace("EXPLORATION_COMPLETE", "FLYING")
            .replace("GOAL_REACHED", "FLYING");
        let e = read(&bad).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("FLYING"), "{e}");
        // Out-of-range values are refused too, not tabled.
        let mut rec = test_record("room_1", "nearest", Task::Explore, 1.0);
        rec.explored_rate = 7.5;
        let e = read(&csv(&[rec])).unwrap_err().to_string();
        assert!(
            e.contains("line 2") && e.contains("explored_rate 7.5"),
            "{e}"
        );
        let rec = test_record("room_1", "nearest", Task::Explore, -5.0);
        let e = read(&csv(&[rec])).unwrap_err().to_string();
        assert!(e.contains("travel_m -5"), "{e}");
    }
}
