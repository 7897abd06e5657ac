//! Planners: the [`Planner`] trait and the classic planners (nearest / utility frontier for
//! exploration, optimistic A* and D* Lite for navigation). Every planner returns a waypoint that is
//! a graph neighbour of the robot reachable in known free space, plus the whole planned path.

pub mod astar;
pub mod dstar_lite;
pub mod inpaint;
pub mod learned;
pub mod nearest;
pub mod oracle;
mod predicted;
pub mod region_oracle;
pub mod registry;
pub mod risk;
pub mod utility;

use crate::graph::BeliefGraph;
use crate::map::{OccupancyGrid, Pos};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The two tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    Explore,
    Navigate,
}

impl Task {
    pub fn name(self) -> &'static str {
        match self {
            Task::Explore => "explore",
            Task::Navigate => "navigate",
        }
    }
}

/// Why a decision has (or has no) waypoint (DESIGN.md's status list, plus `Moving`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Status {
    Moving,
    ExplorationComplete,
    GoalReached,
    NoReachableFrontier,
    RobotInObstacle,
    GoalUnreachable,
    /// The episode hit its step limit (episodes only).
    StepLimit,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Moving => "MOVING",
            Status::ExplorationComplete => "EXPLORATION_COMPLETE",
            Status::GoalReached => "GOAL_REACHED",
            Status::NoReachableFrontier => "NO_REACHABLE_FRONTIER",
            Status::RobotInObstacle => "ROBOT_IN_OBSTACLE",
            Status::GoalUnreachable => "GOAL_UNREACHABLE",
            Status::StepLimit => "STEP_LIMIT",
        }
    }
}

/// Everything a planner may read for one decision.
#[derive(Debug, Clone, Copy)]
pub struct PlanContext<'a> {
    pub task: Task,
    pub belief: &'a OccupancyGrid,
    /// The robot's cell; always a graph vertex.
    pub robot: Pos,
    /// The lattice anchor (the start cell).
    pub anchor: Pos,
    /// The belief graph (exploration).
    pub graph: Option<&'a BeliefGraph>,
    /// The goal cell (navigation).
    pub goal: Option<Pos>,
    /// The ground truth: only the simulator has it, and only the privileged `oracle` reads it.
    pub truth: Option<&'a OccupancyGrid>,
    /// The grid as sensed, when `belief` is a grown copy of it (the service's `robot_radius`):
    /// layout prediction reads this one, as the generator learnt walls as sensors see them.
    /// `None`: `belief` is as sensed.
    pub sensed: Option<&'a OccupancyGrid>,
}

impl PlanContext<'_> {
    /// The grid layout prediction reads: [`PlanContext::sensed`], else the belief.
    pub fn sensed_belief(&self) -> &OccupancyGrid {
        self.sensed.unwrap_or(self.belief)
    }
}

/// One planning decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// The next waypoint (a graph neighbour of the robot), if any.
    pub waypoint: Option<Pos>,
    /// The planned path from the robot (included) to the current target.
    pub path: Vec<Pos>,
    pub status: Status,
}

impl Decision {
    /// A decision without waypoint.
    pub fn stop(status: Status) -> Decision {
        Decision {
            waypoint: None,
            path: Vec::new(),
            status,
        }
    }
    /// A decision moving along `path` (at least two cells).
    pub fn along(path: Vec<Pos>) -> Decision {
        Decision {
            waypoint: path.get(1).copied(),
            path,
            status: Status::Moving,
        }
    }
}

/// Planner errors (a planner asked to do what it cannot).
#[derive(Debug, Error)]
pub enum PlanError {
    #[error("planner '{planner}' does not support the {task} task")]
    WrongTask { planner: String, task: &'static str },
    #[error("planner '{0}' needs {1} in the plan context")]
    MissingInput(String, &'static str),
    #[error("unknown planner '{0}' (available: {1})")]
    Unknown(String, String),
    #[error("planner '{0}' failed: {1}")]
    Failed(String, String),
}

/// Where a model-backed planner's decision time goes: totals over `decisions` decisions (ms).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimes {
    pub decisions: usize,
    /// Layout prediction (input building, ONNX Runtime, post-processing).
    pub predict_ms: f64,
    /// The prediction-augmented graph and the observation tensors.
    pub graph_ms: f64,
    /// The policy network.
    pub policy_ms: f64,
    /// Decisions on which the policy network ran.
    #[serde(default)]
    pub policy_runs: usize,
    /// Who decided the learned planner's steps: the policy, the classic planner behind the
    /// confidence gate (deferred) or the trust region (vetoed), and safe mode (the guidepost
    /// path or the fallback planner).
    #[serde(default)]
    pub policy_steps: usize,
    #[serde(default)]
    pub deferred_steps: usize,
    #[serde(default)]
    pub vetoed_steps: usize,
    #[serde(default)]
    pub safe_steps: usize,
}

impl StageTimes {
    /// Adds another planner's totals.
    pub fn add(&mut self, o: &StageTimes) {
        self.decisions += o.decisions;
        self.predict_ms += o.predict_ms;
        self.graph_ms += o.graph_ms;
        self.policy_ms += o.policy_ms;
        self.policy_runs += o.policy_runs;
        self.policy_steps += o.policy_steps;
        self.deferred_steps += o.deferred_steps;
        self.vetoed_steps += o.vetoed_steps;
        self.safe_steps += o.safe_steps;
    }
}

/// A planner: one decision per call. Planners may keep state between calls of one episode
/// (`reset` starts a new one).
pub trait Planner: Send {
    fn name(&self) -> &str;
    fn task(&self) -> Task;
    fn reset(&mut self) {}
    fn plan(&mut self, ctx: &PlanContext) -> Result<Decision, PlanError>;
    /// Whether [`Planner::plan`] reads the belief graph ([`PlanContext::graph`]): every
    /// exploration planner, and in navigation the learned one (its observation is the graph).
    fn needs_graph(&self) -> bool {
        self.task() == Task::Explore
    }
    /// Stage timings since the last reset, for planners that measure them.
    fn stage_times(&self) -> Option<StageTimes> {
        None
    }
}

/// Names of the built-in planners per task that need no ground truth (the simulator also has the
/// privileged exploration expert `oracle`, see [`oracle`]).
pub fn planner_names(task: Task) -> &'static [&'static str] {
    match task {
        Task::Explore => &["nearest", "utility"],
        Task::Navigate => &["astar", "dstar"],
    }
}

/// Builds a planner by name.
pub fn make_planner(name: &str, task: Task) -> Result<Box<dyn Planner>, PlanError> {
    let p: Box<dyn Planner> = match (name, task) {
        ("nearest", Task::Explore) => Box::new(nearest::Nearest),
        ("utility", Task::Explore) => Box::new(utility::UtilityFrontier::default()),
        ("oracle", Task::Explore) => Box::new(oracle::Oracle::default()),
        ("oracle-fresh", Task::Explore) => Box::new(oracle::Oracle::fresh()),
        ("astar" | "optimistic-astar", Task::Navigate) => {
            Box::new(astar::OptimisticAstar::default())
        }
        ("dstar" | "dstar-lite", Task::Navigate) => {
            Box::new(dstar_lite::DStarLitePlanner::default())
        }
        ("nearest" | "utility" | "oracle" | "oracle-fresh", _)
        | ("astar" | "optimistic-astar" | "dstar" | "dstar-lite", _) => {
            return Err(PlanError::WrongTask {
                planner: name.to_string(),
                task: task.name(),
            });
        }
        _ => {
            return Err(PlanError::Unknown(
                name.to_string(),
                planner_names(task).join(", "),
            ));
        }
    };
    Ok(p)
}

/// Shared helper of the exploration planners: the belief graph and the robot's node.
pub(crate) fn explore_inputs<'a>(
    name: &str,
    ctx: &PlanContext<'a>,
) -> Result<(&'a BeliefGraph, Option<crate::graph::NodeId>), PlanError> {
    let g = ctx
        .graph
        .ok_or_else(|| PlanError::MissingInput(name.to_string(), "a belief graph"))?;
    Ok((g, g.node_at(ctx.robot)))
}
