//! `cogniplan dataset inpaint`: belief/ground-truth pairs for training the layout predictor.
//! Writes `full/<map>.png` (ground truth, 255 free / 1 occupied), `part/<map>_e<E>_<K>.png`
//! (beliefs, 255 / 1 / 127 unknown) and `manifest.jsonl` (one sample per line).

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use cogniplan::map::image_codec::{encode_belief_png, encode_reference_png};
use cogniplan::sim::dataset::snapshots;
use cogniplan::sim::load::{EVAL_SEED_BASE, select_maps};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::io::Write;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum DatasetCmd {
    /// Belief snapshots of exploration episodes, with their ground truth.
    Inpaint(InpaintArgs),
}

#[derive(Args)]
pub struct InpaintArgs {
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Map sets (folders or generated:KIND:COUNT[:SEED]); repeat the flag to combine. Keep
    /// generated seeds below 1000000: those from it up are the held-out evaluation maps.
    #[arg(long, required = true)]
    maps: Vec<String>,
    /// Leave out the first N maps of each set (folders are sorted by name, numbers numerically),
    /// before `--limit` applies: `--skip 50 --limit 50` takes maps 51-100.
    #[arg(long, default_value_t = 0)]
    skip: usize,
    /// Use only the first N maps of each set (after `--skip`).
    #[arg(long)]
    limit: Option<usize>,
    /// Seed of the random starts.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Episodes per map (alternating nearest and utility).
    #[arg(long, default_value_t = 2)]
    episodes: usize,
    /// Save a belief each time the explored rate has grown by this much since the last save.
    #[arg(long, default_value_t = 0.1)]
    growth: f64,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    jobs: usize,
    /// Replace a dataset already in `--out`: the images its manifest lists are removed first
    /// (without this flag such a folder is refused).
    #[arg(long)]
    overwrite: bool,
}

/// A dataset already in `out`: refused, or with `overwrite` its manifest's images are removed
/// (only files under `full/` and `part/`, as this command writes them) and the manifest with them.
fn clear_old_dataset(out: &std::path::Path, overwrite: bool) -> Result<()> {
    let path = out.join("manifest.jsonl");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let samples = text.lines().filter(|l| !l.trim().is_empty()).count();
    if !overwrite {
        anyhow::bail!(
            "{} already holds a dataset ({} with {samples} samples); pick another folder, or pass \
             --overwrite to replace it",
            out.display(),
            path.display()
        );
    }
    let mut files = std::collections::BTreeSet::new();
    let mut unread = 0;
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        // A line cut short (a run stopped while writing) names no files to remove; the rest do.
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else {
            unread += 1;
            continue;
        };
        for key in ["part", "full"] {
            if let Some(f) = v.get(key).and_then(|f| f.as_str()) {
                let p = std::path::Path::new(f);
                let ours = p.components().count() == 2
                    && (p.starts_with("part") || p.starts_with("full"))
                    && p.extension().is_some_and(|e| e == "png");
                if ours {
                    files.insert(out.join(p));
                }
            }
        }
    }
    for f in &files {
        match std::fs::remove_file(f) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("cannot remove {}", f.display()));
            }
            _ => {}
        }
    }
    std::fs::remove_file(&path).with_context(|| format!("cannot remove {}", path.display()))?;
    eprintln!(
        "replacing the dataset in {} ({samples} samples, {} images removed{})",
        out.display(),
        files.len(),
        if unread > 0 {
            format!("; {unread} manifest lines were not JSON and named nothing to remove")
        } else {
            String::new()
        }
    );
    Ok(())
}

#[derive(serde::Serialize)]
struct Line<'a> {
    part: String,
    full: String,
    #[serde(flatten)]
    snap: &'a cogniplan::sim::dataset::Snapshot,
}

pub fn run(cmd: DatasetCmd) -> Result<()> {
    let DatasetCmd::Inpaint(a) = cmd;
    if a.episodes == 0 {
        anyhow::bail!("--episodes must be at least 1");
    }
    if !(a.growth > 0.0 && a.growth <= 1.0) {
        anyhow::bail!("--growth must be in (0, 1] (got {})", a.growth);
    }
    // Each map's episode seeds follow its index: the maps taken from the sets before it, plus
    // `--skip`, plus its place in its own set's selection. Without `--skip` this is its place in
    // the run; with it, one set's maps get the seeds they have in the run that skips none.
    let mut maps = Vec::new();
    let mut indices = Vec::new();
    for m in &a.maps {
        // Every error of select_maps names the set already.
        let set = select_maps(m, a.skip, a.limit)?;
        let first = maps.len() + a.skip;
        indices.extend(first..first + set.len());
        maps.extend(set);
    }
    // Sample files are named after their map: a map given twice would overwrite its own.
    if let Some(name) = cogniplan::sim::load::repeated_map(&maps) {
        anyhow::bail!("map {name} is given twice (its samples would overwrite each other)");
    }
    if a.jobs > cogniplan::bench::MAX_JOBS {
        anyhow::bail!(
            "--jobs {} is more than the {} worker threads a run may use",
            a.jobs,
            cogniplan::bench::MAX_JOBS
        );
    }
    let held_out = maps.iter().filter(|m| m.is_held_out()).count();
    if held_out > 0 {
        eprintln!(
            "warning: {held_out} of the {} maps have seeds >= {EVAL_SEED_BASE}, the held-out \
             evaluation range; data made from them must not steer training or selection \
             (training/README.md, \"Map seeds\")",
            maps.len()
        );
    }
    clear_old_dataset(&a.out, a.overwrite)?;
    for d in ["full", "part"] {
        super::ensure_dir(&a.out.join(d))?;
    }
    let pb = ProgressBar::new(maps.len() as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} maps {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.jobs.min(maps.len()))
        .build()
        .context("thread pool")?;
    let per_map: Vec<Result<Vec<String>>> = pool.install(|| {
        maps.par_iter()
            .zip(&indices)
            .map(|(m, &i)| {
                let (truth, snaps) = snapshots(m, i, a.episodes, a.growth, a.seed)?;
                let full = format!("full/{}.png", m.name());
                std::fs::write(a.out.join(&full), encode_reference_png(&truth, None, None)?)
                    .with_context(|| format!("writing {full}"))?;
                let mut lines = Vec::new();
                for (k, s) in snaps.iter().enumerate() {
                    let part = format!("part/{}_e{}_{}.png", m.name(), s.episode, k);
                    if let Some(b) = &s.belief {
                        std::fs::write(a.out.join(&part), encode_belief_png(b)?)
                            .with_context(|| format!("writing {part}"))?;
                    }
                    lines.push(serde_json::to_string(&Line {
                        part,
                        full: full.clone(),
                        snap: s,
                    })?);
                }
                pb.inc(1);
                Ok(lines)
            })
            .collect()
    });
    pb.finish_and_clear();
    let path = a.out.join("manifest.jsonl");
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(&path).with_context(|| format!("cannot write {}", path.display()))?,
    );
    let mut n = 0;
    for lines in per_map {
        for l in lines? {
            writeln!(f, "{l}")?;
            n += 1;
        }
    }
    f.flush()?;
    println!(
        "wrote {n} samples from {} maps to {}",
        maps.len(),
        a.out.display()
    );
    Ok(())
}
