//! Episodes: exploration (done when no reachable frontier utility remains or the explored rate
//! exceeds 0.9999) and point-goal navigation (done at the goal). The robot jumps node to node along
//! graph edges that are collision-free in known space, scans with the LiDAR on arrival, and the
//! episode tracks travel distance, explored rate and a per-step log.
//!
//! Termination uses fresh utilities (spec §3.2's one-step-late check is not reproduced).

use super::World;
use super::lidar::Lidar;
use crate::graph::{BeliefGraph, GraphParams};
use crate::map::los::{Blocking, line_of_sight};
use crate::map::{Cell, OccupancyGrid, Pos};
use crate::plan::{Decision, PlanContext, PlanError, Planner, Status, Task};
use serde::{Deserialize, Serialize};
use std::time::Instant;
use thiserror::Error;

/// Episode errors. Each names the offending position or value.
#[derive(Debug, Error)]
pub enum SimError {
    #[error("the map has no free cell")]
    NoFreeCell,
    #[error("start ({x}, {y}) is outside the {w}x{h} map")]
    StartOutside { x: i32, y: i32, w: usize, h: usize },
    #[error("start ({x}, {y}) is inside an obstacle; choose a free cell")]
    StartInObstacle { x: i32, y: i32 },
    #[error("goal ({x}, {y}) is outside the {w}x{h} map")]
    GoalOutside { x: i32, y: i32, w: usize, h: usize },
    #[error("goal ({x}, {y}) is inside an obstacle; choose a free cell")]
    GoalInObstacle { x: i32, y: i32 },
    #[error("navigation needs a goal: the map has no goal marker and none was given")]
    NoGoal,
    #[error("illegal move from ({}, {}) to ({}, {}): {reason}", from.x, from.y, to.x, to.y)]
    IllegalMove { from: Pos, to: Pos, reason: String },
    #[error(transparent)]
    Plan(#[from] PlanError),
}

/// Episode settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeConfig {
    pub task: Task,
    /// Step limit; `None` = [`default_max_steps`] of the map.
    pub max_steps: Option<usize>,
    pub lidar: Lidar,
    /// Graph constants; `None` = the reference constants at the map's resolution.
    pub graph: Option<GraphParams>,
}

impl EpisodeConfig {
    /// Defaults for a task.
    pub fn new(task: Task) -> EpisodeConfig {
        EpisodeConfig {
            task,
            max_steps: None,
            lidar: Lidar::default(),
            graph: None,
        }
    }
}

/// The default step limit, scaled to the map's free area: twice the number of lattice nodes that
/// fit in the free area, and at least the reference's 128 (a 250x250 map at 0.4 m with 30 000 free
/// cells gets 740; a 640x480 dungeon map with 70 000 free cells gets 1728).
pub fn default_max_steps(free_cells: usize, spacing: i32) -> usize {
    let per_node = (spacing.max(1) as usize).pow(2);
    (2 * free_cells / per_node).max(128)
}

/// One line of the per-step log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub step: usize,
    /// Robot cell after the step.
    pub cell: Pos,
    /// Robot position in metres (cell centre in the map frame).
    pub position_m: [f64; 2],
    pub travel_m: f64,
    pub explored_rate: f64,
    pub frontiers: usize,
    pub nodes: usize,
    pub utility: u64,
}

/// The outcome of a finished episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeOutcome {
    pub status: Status,
    pub success: bool,
    pub steps: usize,
    pub travel_m: f64,
    pub explored_rate: f64,
}

/// A running episode.
#[derive(Debug, Clone)]
pub struct Episode {
    world: World,
    cfg: EpisodeConfig,
    params: GraphParams,
    max_steps: usize,
    belief: OccupancyGrid,
    graph: Option<BeliefGraph>,
    robot: Pos,
    goal: Option<Pos>,
    steps: usize,
    travel_m: f64,
    truth_free: usize,
    known_free: usize,
    status: Option<Status>,
    log: Vec<StepRecord>,
    trajectory: Vec<Pos>,
    /// The LiDAR's ray walks for this map, computed once (`None`: scan without a table).
    rays: Option<super::lidar::RayTable>,
}

fn check_pos(p: Pos, g: &OccupancyGrid, goal: bool) -> Result<(), SimError> {
    let (x, y, w, h) = (p.x, p.y, g.width(), g.height());
    match (g.get(p), goal) {
        (None, false) => Err(SimError::StartOutside { x, y, w, h }),
        (None, true) => Err(SimError::GoalOutside { x, y, w, h }),
        (Some(Cell::Free), _) => Ok(()),
        (Some(_), false) => Err(SimError::StartInObstacle { x, y }),
        (Some(_), true) => Err(SimError::GoalInObstacle { x, y }),
    }
}

impl Episode {
    /// Starts an episode: checks the world, scans at the start and builds the graph.
    pub fn new(world: World, cfg: EpisodeConfig) -> Result<Episode, SimError> {
        let truth_free = world.grid.count(Cell::Free);
        if truth_free == 0 {
            return Err(SimError::NoFreeCell);
        }
        check_pos(world.start, &world.grid, false)?;
        let goal = match cfg.task {
            Task::Navigate => {
                let g = world.goal.ok_or(SimError::NoGoal)?;
                check_pos(g, &world.grid, true)?;
                Some(g)
            }
            Task::Explore => None,
        };
        let params = cfg
            .graph
            .unwrap_or_else(|| GraphParams::for_resolution(world.grid.resolution()));
        let max_steps = cfg
            .max_steps
            .unwrap_or_else(|| default_max_steps(truth_free, params.spacing));
        let belief = world.grid.like(Cell::Unknown);
        // Both tasks keep the belief graph: exploration plans on it, navigation observes it (the
        // learned planner's graph observation, `graph::goal`).
        let graph = Some(BeliefGraph::new(&belief, world.start, params));
        let mut ep = Episode {
            robot: world.start,
            goal,
            params,
            max_steps,
            belief,
            graph,
            steps: 0,
            travel_m: 0.0,
            truth_free,
            known_free: 0,
            status: None,
            log: Vec::new(),
            trajectory: vec![world.start],
            rays: super::lidar::RayTable::new(&cfg.lidar, world.grid.width()),
            cfg,
            world,
        };
        ep.sense();
        ep.check_done();
        Ok(ep)
    }

    /// Scan, graph update and log line at the current position.
    fn sense(&mut self) {
        let lidar = &self.cfg.lidar;
        let revealed = match &self.rays {
            Some(t) => lidar.scan_table(t, &self.world.grid, &mut self.belief, self.robot),
            None => lidar.scan(&self.world.grid, &mut self.belief, self.robot),
        };
        self.known_free += revealed
            .iter()
            .filter(|&&p| self.belief.at(p) == Cell::Free)
            .count();
        if let Some(g) = self.graph.as_mut() {
            g.visit(self.robot);
            g.update(&self.belief, self.robot);
        }
        let (frontiers, nodes, utility) = match &self.graph {
            Some(g) => (g.global_frontiers().len(), g.len(), g.total_utility()),
            None => (0, 0, 0),
        };
        self.log.push(StepRecord {
            step: self.steps,
            cell: self.robot,
            position_m: self.world.grid.cell_to_world(self.robot),
            travel_m: self.travel_m,
            explored_rate: self.explored_rate(),
            frontiers,
            nodes,
            utility,
        });
    }

    fn check_done(&mut self) {
        if self.status.is_some() {
            return;
        }
        match self.cfg.task {
            Task::Explore => {
                let no_utility = self.graph.as_ref().is_none_or(|g| !g.has_utility());
                if no_utility || self.explored_rate() > 0.9999 {
                    self.status = Some(Status::ExplorationComplete);
                }
            }
            Task::Navigate => {
                if Some(self.robot) == self.goal {
                    self.status = Some(Status::GoalReached);
                }
            }
        }
        if self.status.is_none() && self.steps >= self.max_steps {
            self.status = Some(Status::StepLimit);
        }
    }

    /// What a planner sees now.
    pub fn context(&self) -> PlanContext<'_> {
        PlanContext {
            task: self.cfg.task,
            belief: &self.belief,
            robot: self.robot,
            anchor: self.world.start,
            graph: self.graph.as_ref(),
            goal: self.goal,
            truth: Some(&self.world.grid),
            sensed: None,
        }
    }

    /// Applies a planner's decision: a stop status ends the episode; a waypoint must be within
    /// two lattice spacings per axis and reachable along a straight line of known free cells.
    pub fn apply(&mut self, d: &Decision) -> Result<(), SimError> {
        if self.status.is_some() {
            return Ok(());
        }
        let Some(to) = d.waypoint.filter(|_| d.status == Status::Moving) else {
            self.status = Some(if d.status == Status::Moving {
                Status::NoReachableFrontier
            } else {
                d.status
            });
            return Ok(());
        };
        self.move_to(to)
    }

    /// Moves the robot to `to` (see [`Self::apply`]) and senses there.
    pub fn move_to(&mut self, to: Pos) -> Result<(), SimError> {
        let from = self.robot;
        let reach = 2 * self.params.spacing;
        let illegal = |reason: &str| SimError::IllegalMove {
            from,
            to,
            reason: reason.to_string(),
        };
        if to == from {
            return Err(illegal("the waypoint is the robot's own cell"));
        }
        if (to.x - from.x).abs() > reach || (to.y - from.y).abs() > reach {
            return Err(illegal(
                "the waypoint is not a graph neighbour (more than two spacings away)",
            ));
        }
        if !line_of_sight(&self.belief, from, to, Blocking::OccupiedOrUnknown) {
            return Err(illegal(
                "the straight line crosses occupied or unknown cells",
            ));
        }
        self.travel_m += from.dist(to) * self.world.grid.resolution();
        self.robot = to;
        self.steps += 1;
        self.trajectory.push(to);
        self.sense();
        self.check_done();
        Ok(())
    }

    /// Runs the episode to its end with `planner`; returns the outcome and the decision latencies
    /// in microseconds.
    pub fn run(
        &mut self,
        planner: &mut dyn Planner,
    ) -> Result<(EpisodeOutcome, Vec<f64>), SimError> {
        self.run_for(planner, None)
    }

    /// As [`Episode::run`], but stops after at most `max_decisions` of `planner`'s decisions when
    /// given (the episode may then still be running: see [`EpisodeOutcome::status`]).
    pub fn run_for(
        &mut self,
        planner: &mut dyn Planner,
        max_decisions: Option<usize>,
    ) -> Result<(EpisodeOutcome, Vec<f64>), SimError> {
        planner.reset();
        let mut lat = Vec::new();
        while self.status.is_none() && max_decisions.is_none_or(|m| lat.len() < m) {
            let t = Instant::now();
            let d = planner.plan(&self.context())?;
            lat.push(t.elapsed().as_secs_f64() * 1e6);
            self.apply(&d)?;
        }
        Ok((self.outcome(), lat))
    }

    /// The outcome so far.
    pub fn outcome(&self) -> EpisodeOutcome {
        let status = self.status.unwrap_or(Status::Moving);
        EpisodeOutcome {
            status,
            success: matches!(status, Status::ExplorationComplete | Status::GoalReached),
            steps: self.steps,
            travel_m: self.travel_m,
            explored_rate: self.explored_rate(),
        }
    }

    pub fn explored_rate(&self) -> f64 {
        self.known_free as f64 / self.truth_free as f64
    }
    pub fn status(&self) -> Option<Status> {
        self.status
    }
    pub fn is_done(&self) -> bool {
        self.status.is_some()
    }
    pub fn belief(&self) -> &OccupancyGrid {
        &self.belief
    }
    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn graph(&self) -> Option<&BeliefGraph> {
        self.graph.as_ref()
    }
    pub fn robot(&self) -> Pos {
        self.robot
    }
    pub fn goal(&self) -> Option<Pos> {
        self.goal
    }
    pub fn steps(&self) -> usize {
        self.steps
    }
    pub fn max_steps(&self) -> usize {
        self.max_steps
    }
    pub fn travel_m(&self) -> f64 {
        self.travel_m
    }
    pub fn log(&self) -> &[StepRecord] {
        &self.log
    }
    pub fn trajectory(&self) -> &[Pos] {
        &self.trajectory
    }
    pub fn task(&self) -> Task {
        self.cfg.task
    }
}
