//! Decision latency of the learned planner `cogniplan` (|Z| = 4) on a 250x250 room map: a
//! criterion timing of one decision mid-episode, then p50/p95 over the decisions of a whole
//! episode with the share of layout prediction, graph/observation building and the policy.
//! Uses `models/` (or `COGNIPLAN_MODELS`); `COGNIPLAN_ORT_THREADS` sets ONNX Runtime's threads
//! (default 1). Skips, saying why, when the models or ONNX Runtime cannot be loaded.

use cogniplan::plan::registry::{Models, build_planner};
use cogniplan::plan::{Planner, Task, make_planner};
use cogniplan::sim::worlds::{WorldSpec, generate};
use cogniplan::sim::{Episode, EpisodeConfig, LayoutKind};
use criterion::Criterion;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

fn models() -> Option<Models> {
    let dir = std::env::var_os("COGNIPLAN_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models")));
    let threads = std::env::var("COGNIPLAN_ORT_THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(1);
    let m = Models::load(&dir, threads);
    if m.generator.is_none() || m.explore.is_none() {
        eprintln!(
            "decision bench skipped: {}; {}",
            m.why("generator.onnx"),
            m.why("explore.onnx")
        );
        return None;
    }
    Some(m)
}

fn episode() -> Episode {
    let world = generate(&WorldSpec::new(LayoutKind::Room, 1_000_000)).expect("world");
    Episode::new(world, EpisodeConfig::new(Task::Explore)).expect("episode")
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

fn main() {
    let Some(models) = models() else { return };
    // Criterion: one decision after 15 nearest-frontier steps.
    let mut ep = episode();
    let mut nearest = make_planner("nearest", Task::Explore).expect("nearest");
    for _ in 0..15 {
        let d = nearest.plan(&ep.context()).expect("plan");
        ep.apply(&d).expect("apply");
    }
    let mut p = build_planner("cogniplan", Task::Explore, &models).expect("cogniplan");
    let mut c = Criterion::default().sample_size(20).configure_from_args();
    c.bench_function("cogniplan_z4_decision_250x250", |b| {
        b.iter(|| black_box(p.plan(&ep.context()).expect("decision").waypoint))
    });
    c.final_summary();

    // Every decision of one whole episode by the learned planner.
    let mut ep = episode();
    let mut p: Box<dyn Planner> = build_planner("cogniplan", Task::Explore, &models).expect("p");
    let mut times = Vec::new();
    while !ep.is_done() && times.len() < 400 {
        let t = Instant::now();
        let d = p.plan(&ep.context()).expect("decision");
        times.push(t.elapsed().as_secs_f64() * 1e3);
        ep.apply(&d).expect("apply");
    }
    times.sort_by(f64::total_cmp);
    let st = p.stage_times().unwrap_or_default();
    let total = (st.predict_ms + st.graph_ms + st.policy_ms).max(1e-9);
    println!(
        "cogniplan |Z|=4, room 250x250 seed 1000000, {} decisions: p50 {:.1} ms, p95 {:.1} ms, \
         mean {:.1} ms; shares: prediction {:.0}%, graph {:.0}%, policy {:.0}%",
        times.len(),
        percentile(&times, 0.5),
        percentile(&times, 0.95),
        times.iter().sum::<f64>() / times.len() as f64,
        100.0 * st.predict_ms / total,
        100.0 * st.graph_ms / total,
        100.0 * st.policy_ms / total,
    );
}
