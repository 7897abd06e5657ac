//! `cogniplan bench`: maps x planners in parallel on all cores.

use anyhow::{Context, Result};
use clap::Args;
use cogniplan::bench::journal::{JOURNAL_FILE, Journal, JournalHeader};
use cogniplan::bench::{BenchConfig, count_done, report, run_bench};
use cogniplan::plan::Task;
use cogniplan::sim::load::select_maps;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

#[derive(Args)]
pub struct BenchArgs {
    /// explore or navigate.
    #[arg(long, value_parser = parse_task)]
    task: Task,
    /// Map set: a folder of map files, or generated:KIND:COUNT[:SEED] (KIND may be all);
    /// repeat the flag to combine sets.
    #[arg(long, required = true)]
    maps: Vec<String>,
    /// Comma-separated planners.
    #[arg(long, value_delimiter = ',', required = true)]
    planners: Vec<String>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Leave out the first N maps of each set (folders are sorted by name, numbers numerically),
    /// before `--limit` applies: `--skip 50 --limit 50` runs maps 51-100.
    #[arg(long, default_value_t = 0)]
    skip: usize,
    /// Use only the first N maps of each set (after `--skip`).
    #[arg(long)]
    limit: Option<usize>,
    /// Step limit per episode (default: scaled to the map's free area).
    #[arg(long)]
    max_steps: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    jobs: usize,
    /// Seed for starts/goals of maps without markers.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Models of the learned planners (`cogniplan`, `cogniplan-zN`): generator.onnx (else the
    /// embedded one), explore.onnx, navigate.onnx.
    #[arg(long, default_value = "models")]
    models: PathBuf,
    /// ONNX Runtime intra-op threads per model session. The generator keeps up to (cores / this)
    /// sessions, so that `--jobs` episodes predict at the same time.
    #[arg(long, default_value_t = 1)]
    ort_threads: usize,
    /// Go on with the run whose journal (OUT/episodes.jsonl, one line per finished episode) is in
    /// OUT: only the (map, planner) pairs it lacks run. Without this a new journal is started.
    #[arg(long)]
    resume: bool,
}

fn parse_task(s: &str) -> Result<Task, String> {
    match s {
        "explore" => Ok(Task::Explore),
        "navigate" => Ok(Task::Navigate),
        _ => Err(format!("'{s}' is not a task (explore, navigate)")),
    }
}

pub fn run(a: BenchArgs) -> Result<()> {
    super::check_models_dir(&a.models)?;
    let mut maps = Vec::new();
    for m in &a.maps {
        // Every error of select_maps names the set already.
        maps.extend(select_maps(m, a.skip, a.limit)?);
    }
    let cfg = BenchConfig {
        task: a.task,
        maps,
        planners: a.planners.clone(),
        max_steps: a.max_steps,
        jobs: a.jobs,
        seed: a.seed,
        models: if a
            .planners
            .iter()
            .any(|p| cogniplan::plan::registry::model_planner(p).is_some())
        {
            cogniplan::plan::registry::Models::load(&a.models, a.ort_threads)
        } else {
            Default::default()
        },
    };
    // Before the journal is started: a bad planner name must not empty a run's journal.
    cogniplan::bench::check(&cfg)?;
    super::ensure_dir(&a.out)?;
    let header = JournalHeader {
        task: cfg.task,
        seed: cfg.seed,
        max_steps: cfg.max_steps,
    };
    let path = a.out.join(JOURNAL_FILE);
    let (journal, done) = if a.resume {
        Journal::resume(&path, &header)?
    } else {
        (Journal::create(&path, &header)?, Vec::new())
    };
    let total = (cfg.maps.len() * cfg.planners.len()) as u64;
    let skipped = count_done(&cfg, &done) as u64;
    let pb = ProgressBar::new(total).with_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes {elapsed_precise} eta {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_position(skipped);
    // Without a terminal (a run in the background, logged to a file) the bar is hidden: one
    // plain line per episode instead.
    let lines = pb.is_hidden();
    if skipped > 0 {
        eprintln!(
            "resuming {}: {skipped} of {total} episodes already done",
            path.display()
        );
    }
    let t = std::time::Instant::now();
    let ran = std::sync::atomic::AtomicU64::new(skipped);
    let recs = run_bench(&cfg, &done, &|r| {
        if let Err(e) = journal.append(r) {
            pb.suspend(|| eprintln!("warning: {e}"));
        }
        let n = ran.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if lines {
            eprintln!(
                "[{:>7.0} s] {n}/{total} {} {} {} {:.1} m",
                t.elapsed().as_secs_f64(),
                r.map,
                r.planner,
                r.status.name(),
                r.travel_m
            );
        }
        pb.set_message(format!("{} {} {}", r.map, r.planner, r.status.name()));
        pb.inc(1);
    })?;
    pb.finish_and_clear();
    let summary = format!(
        "{} episodes ({} run now) in {:.1} s",
        recs.len(),
        total - skipped,
        t.elapsed().as_secs_f64()
    );
    write_outputs(&recs, &a.out, &summary)
}

/// Writes the bench outputs into `out`, prints the table and `summary; wrote PATHS`.
fn write_outputs(
    recs: &[cogniplan::bench::EpisodeRecord],
    out: &std::path::Path,
    summary: &str,
) -> Result<()> {
    let written = report::write_all(recs, out)?;
    print!("{}", report::markdown_table(recs));
    let paths: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
    println!("{summary}; wrote {}", paths.join(" "));
    Ok(())
}

#[derive(Args)]
pub struct ReportArgs {
    /// A bench run's episodes.json, its journal episodes.jsonl (the episodes finished so far), or
    /// its episodes.csv (no progress curves); repeat the flag to merge runs (a later run's episode replaces an earlier one for the same
    /// map and planner).
    #[arg(long = "episodes", required = true)]
    episodes: Vec<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

/// `cogniplan report`: merge saved runs and write the bench outputs again.
pub fn report(a: ReportArgs) -> Result<()> {
    let mut runs = Vec::new();
    for p in &a.episodes {
        if p.extension().is_some_and(|e| e == "jsonl") {
            // A run's journal: the episodes it has finished so far.
            runs.push(cogniplan::bench::journal::read(p)?.1);
            continue;
        }
        if p.extension().is_some_and(|e| e == "csv") {
            // A run's episodes.csv: travel and counts, no progress curves.
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read {}", p.display()))?;
            let recs = cogniplan::bench::csv_read::read(&text)
                .with_context(|| format!("{} is not a bench episodes.csv", p.display()))?;
            runs.push(recs);
            continue;
        }
        let bytes = std::fs::read(p).with_context(|| format!("cannot read {}", p.display()))?;
        let recs: Vec<cogniplan::bench::EpisodeRecord> = serde_json::from_slice(&bytes)
            .with_context(|| format!("{} is not a bench episodes.json", p.display()))?;
        runs.push(recs);
    }
    let recs = cogniplan::bench::merge::merge_runs(&runs)?;
    super::ensure_dir(&a.out)?;
    let summary = format!("{} episodes from {} runs", recs.len(), runs.len());
    write_outputs(&recs, &a.out, &summary)
}
