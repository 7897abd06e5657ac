//! The evaluation harness: runs maps x planners in parallel, one record per episode, and writes
//! JSON, CSV, a Markdown table shaped like the paper's Tables 1 and 2, and a progress plot.

pub mod csv_read;
pub mod journal;
pub mod merge;
pub mod paired;
pub mod report;

use crate::plan::Task;
use crate::plan::registry::{Models, build_planner};
use crate::sim::load::{LoadOptions, MapRef, world_from_ref};
use crate::sim::{Episode, EpisodeConfig, SimError};
use rayon::prelude::*;
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::HashMap;
use thiserror::Error;

/// Bench errors.
#[derive(Debug, Error)]
pub enum BenchError {
    #[error("map {map}: {source}")]
    Load {
        map: String,
        #[source]
        source: crate::sim::load::LoadError,
    },
    #[error("map {map}, planner {planner}: {source}")]
    Episode {
        map: String,
        planner: String,
        #[source]
        source: SimError,
    },
    #[error(transparent)]
    Plan(#[from] crate::plan::PlanError),
    #[error("cannot build the thread pool: {0}")]
    Pool(String),
    #[error("{what} {name} is given twice: each (map, planner) episode runs once")]
    Duplicate { what: &'static str, name: String },
    #[error("--jobs {0} is more than the {MAX_JOBS} worker threads a bench may use")]
    TooManyJobs(usize),
    #[error("the bench has no map or no planner to run")]
    Empty,
    #[error("--max-steps must be at least 1")]
    ZeroSteps,
}

/// The most worker threads a bench builds (more only cost memory and start-up).
pub const MAX_JOBS: usize = 1024;

/// One episode's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    pub map: String,
    pub kind: String,
    pub planner: String,
    pub task: Task,
    pub status: crate::plan::Status,
    pub success: bool,
    pub travel_m: f64,
    pub explored_rate: f64,
    pub steps: usize,
    pub max_steps: usize,
    /// Decision latency percentiles and mean, milliseconds (NaN, written as null, when the
    /// episode made no decision).
    #[serde(deserialize_with = "f64_or_nan")]
    pub latency_ms_p50: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub latency_ms_p95: f64,
    #[serde(deserialize_with = "f64_or_nan")]
    pub latency_ms_mean: f64,
    /// Exploration progress: (travel m, explored rate) after each step.
    pub progress: Vec<(f64, f64)>,
    /// Stage timings of model-backed planners.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stages: Option<crate::plan::StageTimes>,
    /// Navigation: the shortest route from the start to the goal on the true map's navigation
    /// graph, metres ([`crate::plan::astar::shortest_route_m`]); `None` in exploration, in
    /// records from before it was kept, and in records read back from CSV.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimal_m: Option<f64>,
}

impl EpisodeRecord {
    /// SPL of a navigation episode: success × shortest / max(travel, shortest) (Anderson et al.,
    /// 2018); `None` without a shortest route.
    pub fn spl(&self) -> Option<f64> {
        let best = self.optimal_m?;
        Some(if !self.success {
            0.0
        } else if self.travel_m <= best || self.travel_m <= 0.0 {
            1.0
        } else {
            best / self.travel_m
        })
    }
}

/// A number that JSON wrote as null (serde_json writes NaN so) reads back as NaN.
fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Option::<f64>::deserialize(d).map(|v| v.unwrap_or(f64::NAN))
}

/// An explored-room episode record for tests: the given map, planner, task and travel, 10 steps,
/// zero latencies, and progress from 0.1 to 1.0.
#[cfg(test)]
pub(crate) fn test_record(map: &str, planner: &str, task: Task, travel_m: f64) -> EpisodeRecord {
    EpisodeRecord {
        map: map.into(),
        kind: "room".into(),
        planner: planner.into(),
        task,
        status: crate::plan::Status::ExplorationComplete,
        success: true,
        travel_m,
        explored_rate: 1.0,
        steps: 10,
        max_steps: 100,
        latency_ms_p50: 0.0,
        latency_ms_p95: 0.0,
        latency_ms_mean: 0.0,
        progress: vec![(0.0, 0.1), (travel_m, 1.0)],
        stages: None,
        optimal_m: None,
    }
}

/// Bench settings.
#[derive(Debug, Clone)]
pub struct BenchConfig {
    pub task: Task,
    pub maps: Vec<MapRef>,
    pub planners: Vec<String>,
    pub max_steps: Option<usize>,
    /// Worker threads (0 = all cores).
    pub jobs: usize,
    /// Seed for starts/goals of maps without markers.
    pub seed: u64,
    /// Models of the learned planners.
    pub models: Models,
}

/// The `q`-quantile (nearest rank) of unsorted values.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let i = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
    s[i]
}

/// Runs one map with one planner.
pub fn run_one(
    map: &MapRef,
    planner: &str,
    task: Task,
    max_steps: Option<usize>,
    seed: u64,
    models: &Models,
) -> Result<EpisodeRecord, BenchError> {
    let opts = LoadOptions {
        seed,
        need_goal: task == Task::Navigate,
        ..LoadOptions::default()
    };
    let world = world_from_ref(map, &opts).map_err(|source| BenchError::Load {
        map: map.name(),
        source,
    })?;
    let mut cfg = EpisodeConfig::new(task);
    cfg.max_steps = max_steps;
    let err = |source| BenchError::Episode {
        map: map.name(),
        planner: planner.to_string(),
        source,
    };
    let mut ep = match Episode::new(world, cfg) {
        Ok(ep) => ep,
        // A navigation map on which no goal is reachable from the start counts as a failed episode.
        Err(SimError::NoGoal) => {
            return Ok(EpisodeRecord {
                map: map.name(),
                kind: map.kind(),
                planner: planner.to_string(),
                task,
                status: crate::plan::Status::GoalUnreachable,
                success: false,
                travel_m: 0.0,
                explored_rate: 0.0,
                steps: 0,
                max_steps: 0,
                latency_ms_p50: f64::NAN,
                latency_ms_p95: f64::NAN,
                latency_ms_mean: f64::NAN,
                progress: Vec::new(),
                stages: None,
                optimal_m: None,
            });
        }
        Err(e) => return Err(err(e)),
    };
    let optimal_m = ep.goal().and_then(|goal| {
        crate::plan::astar::shortest_route_m(&ep.world().grid, ep.world().start, goal)
    });
    let mut p = build_planner(planner, task, models)?;
    let (out, lat) = ep.run(p.as_mut()).map_err(err)?;
    let ms: Vec<f64> = lat.iter().map(|u| u / 1000.0).collect();
    Ok(EpisodeRecord {
        map: map.name(),
        kind: map.kind(),
        planner: planner.to_string(),
        task,
        status: out.status,
        success: out.success,
        travel_m: out.travel_m,
        explored_rate: out.explored_rate,
        steps: out.steps,
        max_steps: ep.max_steps(),
        latency_ms_p50: quantile(&ms, 0.5),
        latency_ms_p95: quantile(&ms, 0.95),
        latency_ms_mean: if ms.is_empty() {
            f64::NAN
        } else {
            ms.iter().sum::<f64>() / ms.len() as f64
        },
        progress: ep
            .log()
            .iter()
            .map(|r| (r.travel_m, r.explored_rate))
            .collect(),
        stages: p.stage_times(),
        optimal_m,
    })
}

/// Checks a bench before anything runs or is written: it has maps and planners, every planner
/// builds, no planner or map is given twice, the step limit is at least 1 and `--jobs` is within
/// [`MAX_JOBS`].
pub fn check(cfg: &BenchConfig) -> Result<(), BenchError> {
    if cfg.maps.is_empty() || cfg.planners.is_empty() {
        return Err(BenchError::Empty);
    }
    if cfg.max_steps == Some(0) {
        return Err(BenchError::ZeroSteps);
    }
    if cfg.jobs > MAX_JOBS {
        return Err(BenchError::TooManyJobs(cfg.jobs));
    }
    let mut seen = std::collections::HashSet::new();
    for p in &cfg.planners {
        if !seen.insert(p.as_str()) {
            return Err(BenchError::Duplicate {
                what: "planner",
                name: p.clone(),
            });
        }
        build_planner(p, cfg.task, &cfg.models)?;
    }
    if let Some(name) = crate::sim::load::repeated_map(&cfg.maps) {
        return Err(BenchError::Duplicate { what: "map", name });
    }
    Ok(())
}

/// Runs every (map, planner) pair in parallel; records come back in (map, planner) order.
/// A pair with a record in `done` (a resumed run's journal) is not run again: that record is
/// returned in its place. `on_done` is called after each episode that runs (for progress bars
/// and the journal).
pub fn run_bench(
    cfg: &BenchConfig,
    done: &[EpisodeRecord],
    on_done: &(dyn Fn(&EpisodeRecord) + Sync),
) -> Result<Vec<EpisodeRecord>, BenchError> {
    check(cfg)?;
    let have = done_index(cfg.task, done);
    let names: Vec<String> = cfg.maps.iter().map(MapRef::name).collect();
    let jobs: Vec<(usize, usize)> = (0..cfg.maps.len())
        .flat_map(|m| (0..cfg.planners.len()).map(move |p| (m, p)))
        .collect();
    // No more threads than episodes (0 = rayon's default, one per core).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.jobs.min(jobs.len()))
        .build()
        .map_err(|e| BenchError::Pool(e.to_string()))?;
    pool.install(|| {
        jobs.par_iter()
            .map(|&(m, p)| {
                if let Some(r) = have.get(&(names[m].as_str(), cfg.planners[p].as_str())) {
                    return Ok((*r).clone());
                }
                let r = run_one(
                    &cfg.maps[m],
                    &cfg.planners[p],
                    cfg.task,
                    cfg.max_steps,
                    cfg.seed,
                    &cfg.models,
                )?;
                on_done(&r);
                Ok(r)
            })
            .collect()
    })
}

/// The records of `task` in `done` by (map, planner).
fn done_index(task: Task, done: &[EpisodeRecord]) -> HashMap<(&str, &str), &EpisodeRecord> {
    done.iter()
        .filter(|r| r.task == task)
        .map(|r| ((r.map.as_str(), r.planner.as_str()), r))
        .collect()
}

/// How many (map, planner) pairs of `cfg` have a record in `done` (see [`run_bench`]).
pub fn count_done(cfg: &BenchConfig, done: &[EpisodeRecord]) -> usize {
    let have = done_index(cfg.task, done);
    cfg.maps
        .iter()
        .map(MapRef::name)
        .map(|m| {
            cfg.planners
                .iter()
                .filter(|p| have.contains_key(&(m.as_str(), p.as_str())))
                .count()
        })
        .sum()
}
