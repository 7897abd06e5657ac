//! The request and response types of the planning core. The HTTP front end serves them as JSON
//! as they are (their OpenAPI schemas come from these derives); the gRPC front end converts
//! `proto/cogniplan/v1/planner.proto` messages to and from them, field for field.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Optional bytes as base64 in JSON (`png_base64` fields).
mod base64_opt {
    use base64::Engine;
    use base64::engine::general_purpose::STANDARD;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<Vec<u8>>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(b) => s.serialize_str(&STANDARD.encode(b)),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<u8>>, D::Error> {
        Option::<String>::deserialize(d)?
            .map(|t| STANDARD.decode(t).map_err(serde::de::Error::custom))
            .transpose()
    }
}

/// A point in the world frame (metres).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

/// A robot pose in the world frame (metres, radians).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub yaw: f64,
}

/// A cell index: column `x`, row `y`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct CellIndex {
    pub x: i32,
    pub y: i32,
}

/// The cells of an input grid.
#[derive(Debug, Clone, PartialEq)]
pub enum CellData {
    /// ROS int8 values (-1 unknown, 0..100), as gRPC sends them.
    Int8(Vec<i8>),
    /// Integer values as JSON sends them; checked to be -1 or 0..=100.
    Values(Vec<i64>),
    /// A PNG image: 255 free, 127 unknown, 0 occupied.
    Png(Vec<u8>),
    /// Neither was given.
    Missing,
}

/// An occupancy grid as a client sends it (ROS `nav_msgs/OccupancyGrid` conventions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct GridIn {
    /// Cells per row; may be 0 with `png_base64` (taken from the image).
    #[serde(default)]
    pub width: u32,
    /// Rows; may be 0 with `png_base64`.
    #[serde(default)]
    pub height: u32,
    /// Metres per cell, > 0.
    pub resolution: f64,
    /// World position of cell (0, 0)'s corner.
    #[serde(default)]
    pub origin: Point,
    /// Row-major values: -1 unknown, 0..=100 occupancy in percent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<Vec<i64>>,
    /// Alternatively a base64 PNG: 255 free, 127 unknown, 0 occupied.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub png_base64: Option<String>,
    /// Values >= this are occupied (default 65).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub occupied_threshold: Option<i32>,
    /// Values <= this are free (default 19).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_threshold: Option<i32>,
    /// Decoded cells (set by the front ends; not part of the JSON).
    #[serde(skip)]
    #[schema(ignore)]
    pub cells: Option<CellData>,
}

/// The two tasks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum TaskName {
    #[default]
    Explore,
    Navigate,
}

impl From<TaskName> for crate::plan::Task {
    fn from(t: TaskName) -> Self {
        match t {
            TaskName::Explore => crate::plan::Task::Explore,
            TaskName::Navigate => crate::plan::Task::Navigate,
        }
    }
}

/// Extras a response may carry.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct Extras {
    /// Each predicted layout (needs `n_predictions` >= 1).
    #[serde(default)]
    pub predictions: bool,
    /// The P(free) map (needs `n_predictions` >= 1).
    #[serde(default)]
    pub probability: bool,
    /// Nodes and edges of the planning graph.
    #[serde(default)]
    pub graph: bool,
    /// Layouts and P(free) as PNG images (`png_base64`) instead of cell arrays: a 4000x4000
    /// map's four layouts and P(free) were 251 MB as JSON arrays, 0.8 MB as PNGs.
    #[serde(default)]
    pub png: bool,
}

/// One planning decision's input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PlanRequest {
    pub grid: GridIn,
    pub pose: Pose,
    #[serde(default)]
    pub task: TaskName,
    /// Required for navigation; refused for exploration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<Point>,
    /// "nearest", "utility" (explore), "astar", "dstar" (navigate); empty = the task's default.
    #[serde(default)]
    pub planner: String,
    /// Layout predictions to run, 0..=7.
    #[serde(default)]
    pub n_predictions: u32,
    #[serde(default)]
    pub extras: Extras,
    /// Deadline in milliseconds; 0 = the server's default.
    #[serde(default)]
    pub deadline_ms: u32,
    /// Navigation: GOAL_REACHED once the pose is within this many metres of the goal, with no
    /// known obstacle on the line between them (0 = only in the goal's cell). Must be finite and
    /// >= 0; refused for exploration when > 0.
    #[serde(default)]
    pub goal_tolerance: f64,
    /// The robot's radius in metres (0 = a point robot). Planning runs on the grid with known
    /// obstacles grown by it: a cell whose centre lies within `robot_radius` plus half a cell of
    /// a known occupied cell's centre counts as occupied, so a robot centred in a cell left free
    /// keeps about `robot_radius` from the occupied cell's edge (diagonally up to 0.21 cell
    /// less). A robot (or goal) nearer a wall keeps its way out (the cells near it where it
    /// overlaps no wall cell it does not already). Prediction reads the grid as sent; predicted
    /// walls are not grown. Finite and >= 0.
    #[serde(default)]
    pub robot_radius: f64,
}

/// A grid the server returns: -1 unknown, 0 free, 100 occupied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct GridOut {
    pub width: u32,
    pub height: u32,
    pub resolution: f64,
    pub origin: Point,
    /// Empty when `png_base64` carries the cells.
    pub data: Vec<i8>,
    /// With `extras.png`: an 8-bit grey PNG (image row r = grid row r, unfiltered rows): 255
    /// free, 127 unknown, 1 occupied.
    #[serde(
        default,
        rename = "png_base64",
        with = "base64_opt",
        skip_serializing_if = "Option::is_none"
    )]
    #[schema(value_type = Option<String>, format = Byte)]
    pub png: Option<Vec<u8>>,
}

/// P(free) per cell, row-major, in [0, 1].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ProbabilityMap {
    pub width: u32,
    pub height: u32,
    pub resolution: f64,
    pub origin: Point,
    /// Empty when `png_base64` carries the values.
    pub p_free: Vec<f32>,
    /// With `extras.png`: an 8-bit grey PNG of round(255 P(free)) (image row r = grid row r,
    /// unfiltered rows).
    #[serde(
        default,
        rename = "png_base64",
        with = "base64_opt",
        skip_serializing_if = "Option::is_none"
    )]
    #[schema(value_type = Option<String>, format = Byte)]
    pub png: Option<Vec<u8>>,
}

/// Predicted layouts and the uncertainty map.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct PredictionOut {
    /// One layout per conditioning vector (when asked for).
    #[serde(default)]
    pub layouts: Vec<GridOut>,
    /// The conditioning vectors, 3 values (room, tunnel, outdoor) each.
    #[serde(default)]
    pub z: Vec<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probability: Option<ProbabilityMap>,
}

/// A node of the planning graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct GraphNode {
    pub position: Point,
    pub cell: CellIndex,
    pub utility: u32,
    pub visited: bool,
    /// Indices into the node list.
    pub neighbours: Vec<u32>,
}

/// The planning graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct GraphOut {
    pub nodes: Vec<GraphNode>,
    pub robot_node: u32,
}

/// Milliseconds per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Timings {
    pub queue_ms: f64,
    pub validate_ms: f64,
    pub predict_ms: f64,
    pub graph_ms: f64,
    pub plan_ms: f64,
    pub total_ms: f64,
}

/// One planning decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PlanResponse {
    /// MOVING, EXPLORATION_COMPLETE, GOAL_REACHED, NO_REACHABLE_FRONTIER, ROBOT_IN_OBSTACLE,
    /// GOAL_UNREACHABLE.
    pub status: String,
    /// The next waypoint (cell centre); absent unless MOVING.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waypoint: Option<Point>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waypoint_cell: Option<CellIndex>,
    /// The planned path from the robot to its target (cell centres).
    pub path: Vec<Point>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prediction: Option<PredictionOut>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub graph: Option<GraphOut>,
    pub timings: Timings,
    pub planner: String,
    /// The stream's session id (streams only).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub session: String,
}

/// Layout prediction only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PredictRequest {
    pub grid: GridIn,
    pub pose: Pose,
    /// 1..=7; 0 = 4.
    #[serde(default)]
    pub n_predictions: u32,
    /// Return each layout too (P(free) is always returned).
    #[serde(default)]
    pub layouts: bool,
    /// Layouts and P(free) as PNG images (see [`Extras::png`]).
    #[serde(default)]
    pub png: bool,
}

/// Predicted layouts and P(free).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PredictResponse {
    pub prediction: PredictionOut,
    pub timings: Timings,
}

/// A model the server knows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ModelInfo {
    pub name: String,
    pub sha256: String,
    pub bytes: u64,
    /// "embedded" or the file it was loaded from.
    pub source: String,
    pub loaded: bool,
}

/// The server's limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Limits {
    pub max_cells: u64,
    pub max_predictions: u32,
    pub max_body_bytes: u64,
    pub max_sessions: u32,
    pub max_concurrent: u32,
    pub max_queue: u32,
    pub session_idle_s: u32,
    pub deadline_ms: u32,
}

/// The shape of the simulator's graph observations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ObservationShape {
    /// Default node rows (a session may ask for more at reset).
    pub max_nodes: u32,
    /// Features per node of exploration observations.
    pub feature_dim: u32,
    /// Neighbour slots (the action space).
    pub k_slots: u32,
    /// Features per node of navigation observations (exploration's plus goal_dx, goal_dy,
    /// goal_dist).
    pub navigate_feature_dim: u32,
}

/// Version, models, planners, limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct InfoResponse {
    pub version: String,
    pub models: Vec<ModelInfo>,
    pub explore_planners: Vec<String>,
    pub navigate_planners: Vec<String>,
    pub limits: Limits,
    pub observation: ObservationShape,
}

// ------------------------------------------------------------------ simulator

/// Starts a simulated episode.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct ResetRequest {
    /// "room", "tunnel" or "outdoor" (a generated map)...
    #[serde(default)]
    pub map_kind: String,
    /// ...or an uploaded ground truth (unknown cells count as occupied).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<GridIn>,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub task: TaskName,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<CellIndex>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<CellIndex>,
    /// 0 = the map's default step limit.
    #[serde(default)]
    pub max_steps: u32,
    /// Layout predictions behind each observation (0..=7; 0 = belief graph only).
    #[serde(default)]
    pub n_predictions: u32,
    /// Node rows of the observation tensors (0 = the paper's 650; at most 4096).
    #[serde(default)]
    pub max_nodes: u32,
}

/// Where an episode stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct EpisodeState {
    pub session: String,
    /// MOVING while the episode runs.
    pub status: String,
    pub done: bool,
    pub steps: u32,
    pub max_steps: u32,
    pub travel_m: f64,
    pub explored_rate: f64,
    pub robot: CellIndex,
    /// Reward of the last step (spec §8; 0 after reset).
    pub reward: f64,
}

/// A new episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ResetResponse {
    pub state: EpisodeState,
    pub width: u32,
    pub height: u32,
    pub resolution: f64,
    pub start: CellIndex,
    /// The goal (navigation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<CellIndex>,
    /// Node rows of this session's observations.
    pub max_nodes: u32,
}

/// One action: exactly one of `slot`, `waypoint`, `planner`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct StepRequest {
    pub session: String,
    /// An index into the observation's `current_edge` (0..25).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slot: Option<u32>,
    /// A belief-graph neighbour cell of the robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waypoint: Option<CellIndex>,
    /// Let a planner decide: built-in, or model-backed (`cogniplan`, `inpaint+nearest`, ...);
    /// empty = the task's default (utility, astar).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planner: Option<String>,
}

/// The episode after the step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct StepResponse {
    pub state: EpisodeState,
}

/// What to observe.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct ObserveRequest {
    pub session: String,
    /// Also the privileged critic observation.
    #[serde(default)]
    pub critic: bool,
    /// Also the belief grid.
    #[serde(default)]
    pub belief: bool,
    /// Also the slot this planner would take now, without moving (an expert label): a built-in
    /// planner or `oracle`, the privileged expert that sees the ground truth.
    #[serde(default)]
    pub label: String,
    /// Also the privileged cost-to-go of every policy slot (navigation sessions only).
    #[serde(default)]
    pub costs: bool,
    /// Also the trust region of `cogniplan`'s steps (navigation sessions with predictions only).
    #[serde(default)]
    pub trust_region: bool,
    /// Also the rollout cost of policy slots under this planner (navigation sessions only);
    /// empty: no rollouts.
    #[serde(default)]
    pub rollout: String,
    /// The slots to roll out (valid actions of this observation); empty: every valid slot.
    #[serde(default)]
    pub rollout_slots: Vec<u32>,
    /// The most steps a rollout's planner takes after the slot (0: to the end of the episode).
    #[serde(default)]
    pub rollout_steps: u32,
}

/// Spec §6.3 tensors, flattened row-major.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct GraphObservation {
    pub n_nodes: u32,
    pub max_nodes: u32,
    pub feature_dim: u32,
    /// max_nodes x feature_dim.
    pub node_inputs: Vec<f32>,
    /// max_nodes; 1 = padding.
    pub node_padding_mask: Vec<u32>,
    /// max_nodes x max_nodes; 1 = no edge.
    pub edge_mask: Vec<u8>,
    pub current_index: u32,
    /// 25 observation indices.
    pub current_edge: Vec<u32>,
    /// 25; 1 = invalid slot.
    pub edge_padding_mask: Vec<u32>,
    /// Observation index -> cell.
    pub cells: Vec<CellIndex>,
}

/// Observation tensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ObserveResponse {
    pub state: EpisodeState,
    /// The policy's graph tensors (navigation: with the goal node and goal features).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<GraphObservation>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critic: Option<GraphObservation>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub belief: Option<GridOut>,
    /// The slot of the `label` planner's decision (absent when it stops).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label_slot: Option<u32>,
    /// When asked (`costs`): per policy slot (25), the step length plus the true geodesic
    /// distance on to the goal, in metres; `-1` for invalid slots and an unreachable goal.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub slot_costs: Vec<f32>,
    /// When asked (`trust_region`): per policy slot (25), whether `cogniplan` may take it (its
    /// best route costs at most `1 + NAV_TRUST_SLACK` times `risk+astar`'s best, priced on
    /// `risk+astar`'s edge costs and this observation's prediction); `false` for invalid slots.
    /// Empty when the robot cannot move.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trust_region: Vec<bool>,
    /// When asked (`rollout`): per policy slot (25), the travel in metres of taking the slot and
    /// then following the `rollout` planner (built afresh) to the end, on a copy of the episode;
    /// a rollout that misses the goal (or is cut short by `rollout_steps`) also counts the true
    /// distance left. `-1` where not rolled out.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rollout_costs: Vec<f32>,
}

/// Ends a session.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct CloseRequest {
    pub session: String,
}

/// Whether a session was closed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct CloseResponse {
    pub closed: bool,
}

/// A JSON error body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ErrorBody {
    /// "invalid", "overloaded", "deadline", "no_session", "unavailable", "internal".
    pub error: String,
    /// The offending field, for validation errors.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    pub message: String,
}
