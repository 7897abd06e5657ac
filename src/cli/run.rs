//! `cogniplan explore` and `cogniplan navigate`: one episode, a one-line summary, run.json (the
//! per-step log; deterministic, so no timings in it), run.png and optionally run.gif.

use anyhow::{Context, Result};
use clap::Args;
use cogniplan::bench::quantile;
use cogniplan::plan::Task;
use cogniplan::plan::registry::{Models, build_planner, model_planner};
use cogniplan::render;
use cogniplan::sim::load::{LoadOptions, load_world};
use cogniplan::sim::{Episode, EpisodeConfig};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct RunArgs {
    /// Map: a .png/.pgm file (dungeon, reference or belief convention), a map_server .yaml, or
    /// generated:KIND[:SEED] (KIND = room, tunnel, outdoor).
    #[arg(long)]
    map: String,
    /// Planner (explore: nearest, utility, oracle, inpaint+nearest, cogniplan; navigate: astar,
    /// dstar, inpaint+astar, risk+astar, cogniplan; `-zN` after a model-backed one sets |Z|).
    #[arg(long)]
    planner: Option<String>,
    /// Models of the model-backed planners (generator.onnx, else the embedded one; explore.onnx,
    /// navigate.onnx).
    #[arg(long, default_value = "models")]
    models: PathBuf,
    /// Seed for choosing a start (and goal) on maps without markers.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Start cell X,Y (column,row), overriding the map's start marker.
    #[arg(long, allow_hyphen_values = true)]
    start: Option<String>,
    /// Goal cell X,Y (column,row) for navigation, overriding the map's goal marker.
    #[arg(long, allow_hyphen_values = true)]
    goal: Option<String>,
    /// Step limit (default: scaled to the map's free area).
    #[arg(long)]
    max_steps: Option<usize>,
    /// Cell size in metres for image maps.
    #[arg(long, default_value_t = 0.4)]
    resolution: f64,
    /// Output folder for run.json, run.png and run.gif.
    #[arg(long, default_value = ".")]
    out: PathBuf,
    /// Also write an animation of the run (run.gif).
    #[arg(long)]
    gif: bool,
}

#[derive(serde::Serialize)]
struct RunFile<'a> {
    map: &'a str,
    kind: &'a str,
    task: Task,
    planner: &'a str,
    seed: u64,
    width: usize,
    height: usize,
    resolution: f64,
    start: cogniplan::map::Pos,
    goal: Option<cogniplan::map::Pos>,
    max_steps: usize,
    outcome: cogniplan::sim::EpisodeOutcome,
    steps: &'a [cogniplan::sim::StepRecord],
}

pub fn run(a: RunArgs, task: Task) -> Result<()> {
    if task == Task::Explore && a.goal.is_some() {
        anyhow::bail!("--goal is for navigate; an exploration has no goal");
    }
    if a.max_steps == Some(0) {
        anyhow::bail!("--max-steps must be at least 1");
    }
    cogniplan::map::check_resolution(a.resolution).context("--resolution")?;
    super::check_models_dir(&a.models)?;
    let opts = LoadOptions {
        resolution: Some(a.resolution),
        start: a.start.as_deref().map(super::parse_pos).transpose()?,
        goal: a.goal.as_deref().map(super::parse_pos).transpose()?,
        seed: a.seed,
        need_goal: task == Task::Navigate,
    };
    let world = load_world(&a.map, &opts).with_context(|| format!("loading map {}", a.map))?;
    let planner_name = a.planner.clone().unwrap_or_else(|| {
        match task {
            Task::Explore => "nearest",
            Task::Navigate => "dstar",
        }
        .to_string()
    });
    let models = if model_planner(&planner_name).is_some() {
        Models::load(
            &a.models,
            std::thread::available_parallelism().map_or(1, |n| n.get()),
        )
    } else {
        Models::default()
    };
    let mut planner = build_planner(&planner_name, task, &models)?;
    let mut cfg = EpisodeConfig::new(task);
    cfg.max_steps = a.max_steps;
    let (name, kind) = (world.name.clone(), world.kind.clone());
    let mut ep =
        Episode::new(world, cfg).with_context(|| format!("starting an episode on {}", a.map))?;
    super::ensure_dir(&a.out)?;
    let pb = ProgressBar::new(ep.max_steps() as u64).with_style(
        ProgressStyle::with_template("{spinner} step {pos} (limit {len}) {msg} {elapsed_precise}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    let gif_scale = render::auto_scale(ep.belief(), 400);
    let gif_every = (ep.max_steps() / 150).max(1);
    let mut frames = Vec::new();
    if a.gif {
        frames.push(render::frame(&ep, gif_scale));
    }
    planner.reset();
    let mut lat = Vec::new();
    let mut last_path = Vec::new();
    while !ep.is_done() {
        let t = Instant::now();
        let d = planner.plan(&ep.context())?;
        lat.push(t.elapsed().as_secs_f64() * 1e3);
        last_path.clone_from(&d.path);
        ep.apply(&d)?;
        pb.set_position(ep.steps() as u64);
        pb.set_message(format!("explored {:.1}%", ep.explored_rate() * 100.0));
        if a.gif && (ep.steps() % gif_every == 0 || ep.is_done()) {
            frames.push(render::frame(&ep, gif_scale));
        }
    }
    pb.finish_and_clear();
    let out = ep.outcome();
    let file = RunFile {
        map: &name,
        kind: &kind,
        task,
        planner: &planner_name,
        seed: a.seed,
        width: ep.world().grid.width(),
        height: ep.world().grid.height(),
        resolution: ep.world().grid.resolution(),
        start: ep.world().start,
        goal: ep.goal(),
        max_steps: ep.max_steps(),
        outcome: out.clone(),
        steps: ep.log(),
    };
    let json_path = a.out.join("run.json");
    std::fs::write(&json_path, serde_json::to_vec_pretty(&file)?)
        .with_context(|| format!("cannot write {}", json_path.display()))?;
    let png_path = a.out.join("run.png");
    render::save_png(&render::run_panels(&ep, &last_path), &png_path)?;
    let mut written = vec![
        json_path.display().to_string(),
        png_path.display().to_string(),
    ];
    if a.gif {
        let gif_path = a.out.join("run.gif");
        render::save_gif(frames, &gif_path, 120)?;
        written.push(gif_path.display().to_string());
    }
    println!(
        "{} map={} kind={} planner={} status={} steps={} travel={:.1} m explored={:.2}% decision p50={:.3} ms p95={:.3} ms wrote {}",
        task.name(),
        name,
        kind,
        planner_name,
        out.status.name(),
        out.steps,
        out.travel_m,
        out.explored_rate * 100.0,
        quantile(&lat, 0.5),
        quantile(&lat, 0.95),
        written.join(" ")
    );
    if !out.success {
        anyhow::bail!("the episode did not succeed: {}", out.status.name());
    }
    Ok(())
}
