//! `cogniplan maps generate`: writes procedural maps as reference-convention PNGs (free 255,
//! occupied 1, start marker 208, goal marker 232) plus a manifest.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use cogniplan::map::image_codec::encode_reference_png;
use cogniplan::sim::LayoutKind;
use cogniplan::sim::worlds::{WorldSpec, generate};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum MapsCmd {
    /// Generate seeded maps of one layout kind.
    Generate(GenArgs),
}

#[derive(Args)]
pub struct GenArgs {
    /// Layout kind: room, tunnel or outdoor.
    #[arg(long, value_parser = parse_kind)]
    kind: LayoutKind,
    /// Number of maps.
    #[arg(long, default_value_t = 10)]
    count: u64,
    /// Seed of the first map (map i uses SEED + i).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Map width in cells (0.4 m each).
    #[arg(long, default_value_t = 250)]
    width: usize,
    /// Map height in cells.
    #[arg(long, default_value_t = 250)]
    height: usize,
    /// Do not place a navigation goal marker.
    #[arg(long)]
    no_goal: bool,
}

fn parse_kind(s: &str) -> Result<LayoutKind, String> {
    LayoutKind::parse(s)
        .ok_or_else(|| format!("'{s}' is not a layout kind (room, tunnel, outdoor)"))
}

#[derive(serde::Serialize)]
struct Entry {
    file: String,
    kind: LayoutKind,
    seed: u64,
    width: usize,
    height: usize,
    start: cogniplan::map::Pos,
    goal: Option<cogniplan::map::Pos>,
    free_cells: usize,
}

pub fn run(cmd: MapsCmd) -> Result<()> {
    let MapsCmd::Generate(a) = cmd;
    if a.count == 0 {
        anyhow::bail!("--count must be at least 1");
    }
    if a.seed.checked_add(a.count - 1).is_none() {
        anyhow::bail!(
            "--seed {} with --count {}: the last seed does not fit in 64 bits",
            a.seed,
            a.count
        );
    }
    super::ensure_dir(&a.out)?;
    let pb = ProgressBar::new(a.count).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} maps {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut manifest = Vec::new();
    for i in 0..a.count {
        let mut spec = WorldSpec::new(a.kind, a.seed + i).with_size(a.width, a.height);
        if a.no_goal {
            spec = spec.without_goal();
        }
        let mut w =
            generate(&spec).with_context(|| format!("generating {} seed {}", a.kind, spec.seed))?;
        if !a.no_goal {
            cogniplan::sim::load::ensure_reachable_goal(&mut w, spec.seed);
        }
        let file = format!("{}.png", w.name);
        let png = encode_reference_png(&w.grid, Some(w.start), w.goal)?;
        let path = a.out.join(&file);
        std::fs::write(&path, png).with_context(|| format!("cannot write {}", path.display()))?;
        manifest.push(Entry {
            file,
            kind: a.kind,
            seed: spec.seed,
            width: a.width,
            height: a.height,
            start: w.start,
            goal: w.goal,
            free_cells: w.free_cells(),
        });
        pb.inc(1);
    }
    pb.finish_and_clear();
    let mpath = a.out.join("manifest.json");
    std::fs::write(&mpath, serde_json::to_vec_pretty(&manifest)?)
        .with_context(|| format!("cannot write {}", mpath.display()))?;
    println!(
        "wrote {} {} maps ({}x{}, seeds {}..{}) to {}",
        a.count,
        a.kind,
        a.width,
        a.height,
        a.seed,
        a.seed + a.count.saturating_sub(1),
        a.out.display()
    );
    Ok(())
}
