//! Graph observations of the learned planner (spec §5.4, §5.5, §6.1-§6.3): the lattice graph over
//! a fully known grid, and the policy's and privileged critic's node-feature tensors and masks.
//!
//! * [`LatticeGraph`]: every lattice point (same anchor and spacing as the belief graph) whose cell
//!   is free, joined by the 5x5 stencil wherever the collision rule of spec §5.3.6 passes. There is
//!   no connectivity test. Built from `P_max` every step it is the prediction-augmented graph
//!   (§5.4); built once per episode from the true map it is the ground-truth graph (§5.5).
//! * [`Observation`]: the §6.3 tensors, flattened row-major: belief nodes first (belief-graph
//!   order), then the lattice graph's nodes that are not belief nodes (lattice-graph order).
//! * [`policy_observation`] / [`critic_observation`]: build one from the belief graph and the
//!   prediction (policy) or the ground-truth graph (critic).
//!
//! Features per node (§6.1), in [`FEATURE_NAMES`] order: robot-centred cell offsets divided by
//! twice the updating-map size (`4 * window_half` cells: 392 at 0.4 m, i.e. 156.8 m); utility
//! `gain / 62` for belief nodes and −1 for the others; `p` = P(free) at the node cell (exactly 1 for
//! belief nodes); `s` = 1 for belief nodes, 0 otherwise; and the guidepost flag.
//!
//! Decisions where the spec leaves room or where this code differs on purpose:
//! * Unknown cells block edges and are not nodes, on every grid: `P_max` of a real prediction
//!   keeps cells outside the model window unknown, and without a prediction `P_max` is the belief
//!   with unknown treated as occupied.
//! * Utility is the belief node's [`Node::gain`](super::belief::Node::gain) (utility plus the
//!   residual utility of the belief graph's residual mode), the same value the classic planners and
//!   the episode's termination check use; outside residual mode it is the spec's count.
//! * The adjacency is the lattice graph's edges plus the belief graph's edges (a belief edge is
//!   collision-free in known space, so it is also a lattice-graph edge whenever the grid agrees with
//!   the belief; the union keeps the action edges in the attention mask even if it does not).
//! * Guidepost: Dijkstra with edge costs = Euclidean length rounded to whole centimetres, ties by
//!   the smaller observation index. The reference's quirk (a) (observation index 0 never flagged) is
//!   **not** reproduced: every node on the path except the robot's gets 1.
//! * `p` is a fraction in [0, 1] (the reference's `P_mean / 255` lies in [1/255, 1]).
//!
//! Navigation observations ([`ObserveOptions::navigate`]) add the goal node, three goal features,
//! a guidepost to the goal and the goal action: see [`super::goal`].

use super::belief::{BeliefGraph, NO_NODE, NodeId};
use super::goal::{
    FEAT_GOAL_DIST, FEAT_GOAL_DX, NAV_NODE_DIM, goal_features, with_goal_action, within_reach,
};
use super::guidepost::nearest_target;
use super::lattice::{K_SLOTS, Lattice, SELF_SLOT, slot_offset};
use crate::map::los::{Blocking, line_of_sight};
use crate::map::{Cell, OccupancyGrid, Pos};
use crate::predict::post::{Prediction, ProbabilityGrid};
use thiserror::Error;

/// Default node padding of the observation (spec §6.3).
pub const MAX_NODES: usize = 650;
/// Features per node (spec §6.1).
pub const NODE_DIM: usize = 6;
/// Utility normaliser: floor(16 · 3.14 / 0.8) = 62 frontier points (spec §6.1).
pub const UTILITY_NORM: f32 = 62.0;
/// Column of each feature in a `node_inputs` row.
pub const FEAT_X: usize = 0;
pub const FEAT_Y: usize = 1;
pub const FEAT_UTILITY: usize = 2;
pub const FEAT_P: usize = 3;
pub const FEAT_SIGNAL: usize = 4;
pub const FEAT_GUIDEPOST: usize = 5;
/// Names of the feature columns, in order.
pub const FEATURE_NAMES: [&str; NODE_DIM] =
    ["dx", "dy", "utility", "p_free", "explored", "guidepost"];

/// Observation errors. Each names the value at fault.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ObserveError {
    #[error("the robot cell ({}, {}) is not a node of the belief graph", .0.x, .0.y)]
    RobotNotANode(Pos),
    #[error("the goal cell ({}, {}) is outside the map", .0.x, .0.y)]
    GoalOutside(Pos),
    #[error("the observation has {nodes} nodes, more than max_nodes = {max}")]
    TooManyNodes { nodes: usize, max: usize },
    #[error("{what} is {got_w}x{got_h} cells but the belief is {want_w}x{want_h}")]
    GridMismatch {
        what: &'static str,
        got_w: usize,
        got_h: usize,
        want_w: usize,
        want_h: usize,
    },
    #[error("{what} does not share the belief graph's lattice (anchor, spacing and extent)")]
    LatticeMismatch { what: &'static str },
}

/// Guidepost edge cost: Euclidean length in centimetres, rounded (spec §6.1: rounded to 0.01 m).
fn cost_cm(a: Pos, b: Pos, resolution: f64) -> u64 {
    (a.dist(b) * resolution * 100.0).round().max(0.0) as u64
}

fn check_size(
    what: &'static str,
    got_w: usize,
    got_h: usize,
    belief: &OccupancyGrid,
) -> Result<(), ObserveError> {
    if got_w == belief.width() && got_h == belief.height() {
        Ok(())
    } else {
        Err(ObserveError::GridMismatch {
            what,
            got_w,
            got_h,
            want_w: belief.width(),
            want_h: belief.height(),
        })
    }
}

/// A lattice graph over a fully known grid: nodes at every lattice point whose cell is free, edges
/// by the 5x5 stencil where the straight line passes the collision rule (occupied and unknown cells
/// block). Edges are symmetric. Node ids follow the lattice's dense (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub struct LatticeGraph {
    lattice: Lattice,
    /// The grid the graph was built on (the goal node's edges are checked on it).
    grid: OccupancyGrid,
    /// Dense lattice index -> node id (`NO_NODE` where the cell is not free).
    by_lattice: Vec<NodeId>,
    /// Node id -> dense lattice index.
    dense: Vec<u32>,
    /// Node id -> cell.
    cells: Vec<Pos>,
    /// Node id -> neighbour per stencil slot (`NO_NODE` = none); the self slot holds the node.
    nbrs: Vec<[NodeId; K_SLOTS]>,
}

impl LatticeGraph {
    /// The graph of `grid`'s lattice anchored at `anchor` with `spacing` cells between points.
    pub fn new(grid: &OccupancyGrid, anchor: Pos, spacing: i32) -> LatticeGraph {
        let lattice = Lattice::new(grid, anchor, spacing);
        let mut by_lattice = vec![NO_NODE; lattice.len()];
        let mut dense = Vec::new();
        let mut cells = Vec::new();
        for (d, slot) in by_lattice.iter_mut().enumerate() {
            let (i, j) = lattice.coords(d);
            let c = lattice.cell(i, j);
            if grid.is_free(c) {
                *slot = cells.len() as NodeId;
                dense.push(d as u32);
                cells.push(c);
            }
        }
        let mut nbrs: Vec<[NodeId; K_SLOTS]> = (0..cells.len())
            .map(|id| {
                let mut s = [NO_NODE; K_SLOTS];
                s[SELF_SLOT] = id as NodeId;
                s
            })
            .collect();
        // Each unordered pair once: the slots after the self slot are the offsets with dj > 0 or
        // (dj = 0, di > 0); the reverse slot of `s` is `K_SLOTS - 1 - s`.
        for id in 0..cells.len() {
            let (i, j) = lattice.coords(dense[id] as usize);
            let a = cells[id];
            for s in SELF_SLOT + 1..K_SLOTS {
                let (di, dj) = slot_offset(s);
                let Some(d) = lattice.dense(i + di, j + dj) else {
                    continue;
                };
                let m = by_lattice[d];
                if m == NO_NODE {
                    continue;
                }
                if line_of_sight(grid, a, cells[m as usize], Blocking::OccupiedOrUnknown) {
                    nbrs[id][s] = m;
                    nbrs[m as usize][K_SLOTS - 1 - s] = id as NodeId;
                }
            }
        }
        LatticeGraph {
            lattice,
            grid: grid.clone(),
            by_lattice,
            dense,
            cells,
            nbrs,
        }
    }

    /// The graph of `grid` on the lattice of `graph` (its anchor and spacing); fails when the grid's
    /// size gives another lattice.
    pub fn for_graph(
        grid: &OccupancyGrid,
        graph: &BeliefGraph,
    ) -> Result<LatticeGraph, ObserveError> {
        let g = LatticeGraph::new(grid, graph.lattice.anchor, graph.lattice.spacing);
        if g.lattice != graph.lattice {
            return Err(ObserveError::LatticeMismatch { what: "the grid" });
        }
        Ok(g)
    }

    pub fn lattice(&self) -> &Lattice {
        &self.lattice
    }

    /// Width and height (cells) of the grid the graph was built on.
    pub fn grid_size(&self) -> (usize, usize) {
        (self.grid.width(), self.grid.height())
    }

    pub fn resolution(&self) -> f64 {
        self.grid.resolution()
    }

    /// The grid the graph was built on.
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Node cells, by node id.
    pub fn cells(&self) -> &[Pos] {
        &self.cells
    }

    /// The cell of a node (`None` for an unknown id).
    pub fn cell(&self, id: NodeId) -> Option<Pos> {
        self.cells.get(id as usize).copied()
    }

    /// The node at a cell, if any.
    pub fn node_at(&self, p: Pos) -> Option<NodeId> {
        let (i, j) = self.lattice.coords_of_cell(p)?;
        let id = *self.by_lattice.get(self.lattice.dense(i, j)?)?;
        (id != NO_NODE).then_some(id)
    }

    /// Neighbour per stencil slot (`NO_NODE` = none; the self slot holds the node itself).
    pub fn slots(&self, id: NodeId) -> Option<&[NodeId; K_SLOTS]> {
        self.nbrs.get(id as usize)
    }

    /// Neighbour ids of a node, self excluded, in slot order (empty for an unknown id).
    pub fn neighbours(&self, id: NodeId) -> impl Iterator<Item = NodeId> + '_ {
        self.nbrs
            .get(id as usize)
            .into_iter()
            .flat_map(|s| s.iter().enumerate())
            .filter(|&(s, &n)| s != SELF_SLOT && n != NO_NODE)
            .map(|(_, &n)| n)
    }

    /// Whether `a` and `b` are joined by an edge (`a != b`).
    pub fn has_edge(&self, a: NodeId, b: NodeId) -> bool {
        a != b && self.neighbours(a).any(|n| n == b)
    }

    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        (0..self.len() as NodeId)
            .map(|id| self.neighbours(id).count())
            .sum::<usize>()
            / 2
    }
}

/// The §6.3 observation tensors (batch dimension dropped, flattened row-major) plus the index ->
/// cell map needed to turn an action slot into a waypoint.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Padded node count (rows of `node_inputs`, side of `edge_mask`).
    pub max_nodes: usize,
    /// Features per node: [`NODE_DIM`] (exploration) or [`NAV_NODE_DIM`] (navigation).
    pub feature_dim: usize,
    /// Real nodes (`n_nodes <= max_nodes`).
    pub n_nodes: usize,
    /// Belief nodes: observation indices `0..n_belief` are the belief graph's node ids.
    pub n_belief: usize,
    /// `max_nodes x feature_dim` features, zero rows for padding.
    pub node_inputs: Vec<f32>,
    /// `max_nodes`: 0 = real node, 1 = padding.
    pub node_padding_mask: Vec<u8>,
    /// `max_nodes x max_nodes`: 0 = edge or self, 1 = no edge (padding rows and columns are 1).
    pub edge_mask: Vec<u8>,
    /// Observation index of the robot's node.
    pub current_index: usize,
    /// Sorted observation indices of the robot node's belief-graph neighbours, self included,
    /// padded with 0.
    pub current_edge: [usize; K_SLOTS],
    /// 1 = invalid action slot: padding, and the slot holding the robot's own node.
    pub edge_padding_mask: [u8; K_SLOTS],
    /// Observation index -> cell (`n_nodes` entries).
    pub cells: Vec<Pos>,
    /// The guidepost path as observation indices, robot node first; empty when no target (the
    /// nearest node with utility; in navigation the goal) is reachable.
    pub guidepost_path: Vec<usize>,
    /// Observation index of the goal node (navigation).
    pub goal_index: Option<usize>,
}

impl Observation {
    /// The waypoint of an action slot: the cell of `current_edge[slot]` if the slot is valid (a
    /// belief-graph neighbour of the robot other than itself), `None` otherwise.
    pub fn slot_cell(&self, slot: usize) -> Option<Pos> {
        if slot >= K_SLOTS || self.edge_padding_mask[slot] != 0 {
            return None;
        }
        self.cells.get(self.current_edge[slot]).copied()
    }

    /// The valid action slots, in slot order.
    pub fn valid_slots(&self) -> impl Iterator<Item = usize> + '_ {
        (0..K_SLOTS).filter(|&s| self.edge_padding_mask[s] == 0)
    }

    /// The valid action slots with their cells, in slot order.
    pub fn actions(&self) -> impl Iterator<Item = (usize, Pos)> + '_ {
        self.valid_slots()
            .filter_map(|s| self.slot_cell(s).map(|c| (s, c)))
    }

    /// The feature row of an observation index (`None` beyond `max_nodes`).
    pub fn features(&self, index: usize) -> Option<&[f32]> {
        let f = self.feature_dim;
        self.node_inputs.get(index * f..(index + 1) * f)
    }

    /// Whether the attention mask joins `a` and `b` (self included).
    pub fn attends(&self, a: usize, b: usize) -> bool {
        a < self.max_nodes && b < self.max_nodes && self.edge_mask[a * self.max_nodes + b] == 0
    }

    /// The observation index of a cell, if it is a node.
    pub fn index_of(&self, cell: Pos) -> Option<usize> {
        self.cells.iter().position(|&c| c == cell)
    }

    /// The cell of the robot's node.
    pub fn robot_cell(&self) -> Option<Pos> {
        self.cells.get(self.current_index).copied()
    }
}

/// P(free) per cell: a prediction's mean, or (without one) 1 on known free cells, 0 elsewhere.
#[derive(Clone, Copy)]
enum PFree<'a> {
    Grid(&'a ProbabilityGrid),
    Belief(&'a OccupancyGrid),
}

impl PFree<'_> {
    fn at(self, p: Pos) -> f32 {
        match self {
            PFree::Grid(g) => g.get(p).unwrap_or(0.0),
            PFree::Belief(b) => f32::from(u8::from(b.get(p) == Some(Cell::Free))),
        }
    }
}

/// The prediction-augmented graph of spec §5.4: the lattice graph of `P_max` (of the belief with
/// unknown treated as occupied when there is no prediction).
pub fn prediction_graph(
    graph: &BeliefGraph,
    prediction: Option<&Prediction>,
    belief: &OccupancyGrid,
) -> Result<LatticeGraph, ObserveError> {
    check_belief(graph, belief)?;
    let grid = match prediction {
        Some(p) => {
            check_prediction(p, belief)?;
            &p.max
        }
        None => belief,
    };
    LatticeGraph::for_graph(grid, graph)
}

fn check_belief(graph: &BeliefGraph, belief: &OccupancyGrid) -> Result<(), ObserveError> {
    if Lattice::new(belief, graph.lattice.anchor, graph.lattice.spacing) != graph.lattice {
        return Err(ObserveError::LatticeMismatch { what: "the belief" });
    }
    Ok(())
}

fn check_prediction(p: &Prediction, belief: &OccupancyGrid) -> Result<(), ObserveError> {
    check_size(
        "the prediction's P_max",
        p.max.width(),
        p.max.height(),
        belief,
    )?;
    check_size(
        "the prediction's P(free)",
        p.p_free.width,
        p.p_free.height,
        belief,
    )?;
    if p.p_free.data.len() != p.p_free.width * p.p_free.height {
        return Err(ObserveError::GridMismatch {
            what: "the prediction's P(free) data",
            got_w: p.p_free.data.len(),
            got_h: 1,
            want_w: belief.width(),
            want_h: belief.height(),
        });
    }
    Ok(())
}

/// What an observation is for: its node padding and, for navigation, the goal cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObserveOptions {
    /// Node rows of the tensors (0: as many as there are nodes, no padding).
    pub max_nodes: usize,
    /// The goal (navigation: goal node, goal features and the goal action; see [`super::goal`]).
    pub goal: Option<Pos>,
}

impl ObserveOptions {
    /// An exploration observation with `max_nodes` rows.
    pub fn explore(max_nodes: usize) -> ObserveOptions {
        ObserveOptions {
            max_nodes,
            goal: None,
        }
    }

    /// A navigation observation towards `goal` with `max_nodes` rows.
    pub fn navigate(max_nodes: usize, goal: Pos) -> ObserveOptions {
        ObserveOptions {
            max_nodes,
            goal: Some(goal),
        }
    }

    /// Features per node.
    pub fn feature_dim(&self) -> usize {
        if self.goal.is_some() {
            NAV_NODE_DIM
        } else {
            NODE_DIM
        }
    }
}

impl From<usize> for ObserveOptions {
    fn from(max_nodes: usize) -> ObserveOptions {
        ObserveOptions::explore(max_nodes)
    }
}

/// The policy observation (spec §5.4, §6.1, §6.3): belief nodes plus the nodes of the
/// prediction-augmented graph built from `prediction.max`; without a prediction, `P_max` is the
/// belief with unknown treated as occupied and P(free) is 1 on known free cells, 0 elsewhere.
pub fn policy_observation(
    graph: &BeliefGraph,
    robot: Pos,
    prediction: Option<&Prediction>,
    belief: &OccupancyGrid,
    opts: impl Into<ObserveOptions>,
) -> Result<Observation, ObserveError> {
    let aug = prediction_graph(graph, prediction, belief)?;
    observation_on(
        graph,
        robot,
        &aug,
        prediction.map(|p| &p.p_free),
        belief,
        opts,
    )
}

/// The privileged critic's observation (spec §5.5, §6.2): the same layout on the ground-truth graph
/// `truth` (built once per episode with [`LatticeGraph::for_graph`] on the true map); P(free) as in
/// [`policy_observation`]. The current-edge list is the same belief-neighbour set, and since belief
/// nodes come first in both observations, its indices equal the policy's (in navigation the goal
/// action may differ: it is the goal node of each observation).
pub fn critic_observation(
    graph: &BeliefGraph,
    robot: Pos,
    truth: &LatticeGraph,
    prediction: Option<&Prediction>,
    belief: &OccupancyGrid,
    opts: impl Into<ObserveOptions>,
) -> Result<Observation, ObserveError> {
    check_belief(graph, belief)?;
    if let Some(p) = prediction {
        check_prediction(p, belief)?;
    }
    observation_on(
        graph,
        robot,
        truth,
        prediction.map(|p| &p.p_free),
        belief,
        opts,
    )
}

/// The observation of the belief graph synced onto a lattice graph `lg` (the prediction-augmented
/// or the ground-truth graph), with P(free) from `p_free` (or, if `None`, 1 on the belief's known
/// free cells and 0 elsewhere).
pub fn observation_on(
    graph: &BeliefGraph,
    robot: Pos,
    lg: &LatticeGraph,
    p_free: Option<&ProbabilityGrid>,
    belief: &OccupancyGrid,
    opts: impl Into<ObserveOptions>,
) -> Result<Observation, ObserveError> {
    let opts = opts.into();
    let dim = opts.feature_dim();
    check_belief(graph, belief)?;
    let (lw, lh) = lg.grid_size();
    check_size("the lattice graph's grid", lw, lh, belief)?;
    if lg.lattice != graph.lattice {
        return Err(ObserveError::LatticeMismatch {
            what: "the lattice graph",
        });
    }
    if let Some(g) = opts.goal.filter(|&g| !belief.contains(g)) {
        return Err(ObserveError::GoalOutside(g));
    }
    let pf = match p_free {
        Some(g) => {
            check_size("P(free)", g.width, g.height, belief)?;
            PFree::Grid(g)
        }
        None => PFree::Belief(belief),
    };
    let at_node = graph.node_at(robot);
    if at_node.is_none() && opts.goal != Some(robot) {
        return Err(ObserveError::RobotNotANode(robot));
    }
    let lattice = &graph.lattice;
    let spacing = lattice.spacing;
    let nodes = graph.nodes();
    let nb = nodes.len();

    // Node list: belief nodes (ids = observation indices), then the lattice graph's other nodes,
    // then (navigation) the goal if it is none of those.
    let mut obs_of = vec![NO_NODE; lattice.len()];
    let mut dense_of: Vec<Option<usize>> = Vec::with_capacity(nb + lg.len() + 1);
    let mut cells: Vec<Pos> = Vec::with_capacity(nb + lg.len() + 1);
    for n in nodes {
        // Belief nodes always lie on the lattice; `dense` fails only for a foreign graph.
        let d = lattice
            .dense(n.lat.0, n.lat.1)
            .ok_or(ObserveError::LatticeMismatch {
                what: "a belief node",
            })?;
        obs_of[d] = cells.len() as u32;
        dense_of.push(Some(d));
        cells.push(n.cell);
    }
    for (id, &c) in lg.cells.iter().enumerate() {
        let d = lg.dense[id] as usize;
        if obs_of[d] == NO_NODE {
            obs_of[d] = cells.len() as u32;
            dense_of.push(Some(d));
            cells.push(c);
        }
    }
    let n_lattice = cells.len();
    let goal_index = opts.goal.map(|g| {
        let on_lattice = lattice
            .coords_of_cell(g)
            .and_then(|(i, j)| lattice.dense(i, j))
            .map(|d| obs_of[d])
            .filter(|&k| k != NO_NODE);
        match on_lattice {
            Some(k) => k as usize,
            None => {
                dense_of.push(None);
                cells.push(g);
                cells.len() - 1
            }
        }
    });
    // The robot is on a belief node, or (a finished navigation episode) on the goal node.
    let current = match (at_node, goal_index) {
        (Some(c), _) => c as usize,
        (None, Some(gk)) => gk,
        (None, None) => return Err(ObserveError::RobotNotANode(robot)),
    };
    let n = cells.len();
    // `max_nodes` 0: exactly the real nodes, no padding rows (what the Rust policy runs on).
    let max_nodes = if opts.max_nodes == 0 {
        n
    } else {
        opts.max_nodes
    };
    if n > max_nodes {
        return Err(ObserveError::TooManyNodes {
            nodes: n,
            max: max_nodes,
        });
    }

    // Adjacency per observation node: lattice-graph edges plus belief-graph edges, plus the edges
    // of an appended goal node.
    let mut adj: Vec<Vec<u32>> = (0..n)
        .map(|k| {
            let Some(dk) = dense_of[k] else {
                return Vec::new();
            };
            let (i, j) = lattice.coords(dk);
            let lslots = match lg.by_lattice[dk] {
                NO_NODE => None,
                id => lg.nbrs.get(id as usize),
            };
            (0..K_SLOTS)
                .filter(|&s| s != SELF_SLOT)
                .filter(|&s| {
                    let belief_edge = k < nb && nodes[k].nbrs[s] != NO_NODE;
                    let lattice_edge = lslots.is_some_and(|l| l[s] != NO_NODE);
                    belief_edge || lattice_edge
                })
                .filter_map(|s| {
                    let (di, dj) = slot_offset(s);
                    lattice.dense(i + di, j + dj).map(|d| obs_of[d])
                })
                .filter(|&v| v != NO_NODE)
                .collect()
        })
        .collect();
    if let Some(gk) = goal_index.filter(|&gk| gk >= n_lattice) {
        let g = cells[gk];
        for k in 0..n_lattice {
            let c = cells[k];
            if within_reach(c, g, spacing)
                && line_of_sight(lg.grid(), c, g, Blocking::OccupiedOrUnknown)
            {
                adj[k].push(gk as u32);
                adj[gk].push(k as u32);
            }
        }
    }

    // Guidepost (spec §6.1): nearest node with utility > 0 by graph distance, robot excluded; in
    // navigation the goal node.
    let res = belief.resolution();
    let succ = |u: u32| {
        let a = cells[u as usize];
        let cells = &cells;
        adj[u as usize]
            .iter()
            .map(move |&v| (v, cost_cm(a, cells[v as usize], res)))
    };
    let found = match goal_index {
        Some(gk) => nearest_target(n, current as u32, succ, |v| v as usize == gk),
        None => nearest_target(n, current as u32, succ, |v| {
            (v as usize) < nb && nodes[v as usize].gain() > 0
        }),
    };
    let path: Vec<usize> = found
        .map(|(p, _)| p.into_iter().map(|v| v as usize).collect())
        .unwrap_or_default();

    // Features.
    let norm = (4 * graph.params.window_half).max(1) as f32;
    let goal_cap = (2 * graph.params.window_half).max(1) as f32;
    let mut node_inputs = vec![0f32; max_nodes * dim];
    for (k, &c) in cells.iter().enumerate() {
        let row = &mut node_inputs[k * dim..(k + 1) * dim];
        row[FEAT_X] = (c.x - robot.x) as f32 / norm;
        row[FEAT_Y] = (c.y - robot.y) as f32 / norm;
        if k < nb {
            row[FEAT_UTILITY] = nodes[k].gain() as f32 / UTILITY_NORM;
            row[FEAT_P] = 1.0;
            row[FEAT_SIGNAL] = 1.0;
        } else {
            row[FEAT_UTILITY] = -1.0;
            row[FEAT_P] = pf.at(c);
            row[FEAT_SIGNAL] = 0.0;
        }
        if let Some(g) = opts.goal {
            row[FEAT_GOAL_DX..=FEAT_GOAL_DIST].copy_from_slice(&goal_features(c, g, goal_cap));
        }
    }
    for &v in path.iter().skip(1) {
        node_inputs[v * dim + FEAT_GUIDEPOST] = 1.0;
    }
    let mut node_padding_mask = vec![1u8; max_nodes];
    node_padding_mask[..n].fill(0);
    let mut edge_mask = vec![1u8; max_nodes * max_nodes];
    for (k, a) in adj.iter().enumerate() {
        edge_mask[k * max_nodes + k] = 0;
        for &v in a {
            edge_mask[k * max_nodes + v as usize] = 0;
        }
    }

    // Action set: the robot node's belief-graph neighbours, self included, sorted; in navigation
    // also the goal when the robot can move there now.
    let mut nbr: Vec<usize> = match nodes.get(current) {
        Some(node) => node
            .nbrs
            .iter()
            .filter(|&&v| v != NO_NODE)
            .map(|&v| v as usize)
            .collect(),
        None => vec![current],
    };
    nbr.sort_unstable();
    if let Some(gk) = goal_index.filter(|&gk| gk != current) {
        let g = cells[gk];
        if within_reach(robot, g, spacing)
            && line_of_sight(belief, robot, g, Blocking::OccupiedOrUnknown)
        {
            nbr = with_goal_action(nbr, gk, current, &cells, K_SLOTS);
            if !edge_mask_has(&edge_mask, max_nodes, current, gk) {
                // A goal reachable in known space is an edge of every graph built on a grid that
                // keeps the known cells; mark it anyway so that the action is always attended.
                edge_mask[current * max_nodes + gk] = 0;
                edge_mask[gk * max_nodes + current] = 0;
            }
        }
    }
    let mut current_edge = [0usize; K_SLOTS];
    let mut edge_padding_mask = [1u8; K_SLOTS];
    for (s, &v) in nbr.iter().enumerate() {
        current_edge[s] = v;
        edge_padding_mask[s] = u8::from(v == current);
    }

    Ok(Observation {
        max_nodes,
        feature_dim: dim,
        n_nodes: n,
        n_belief: nb,
        node_inputs,
        node_padding_mask,
        edge_mask,
        current_index: current,
        current_edge,
        edge_padding_mask,
        cells,
        guidepost_path: path,
        goal_index,
    })
}

fn edge_mask_has(mask: &[u8], m: usize, a: usize, b: usize) -> bool {
    mask[a * m + b] == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::GraphParams;
    use crate::graph::search::dijkstra_all;
    use crate::map::frontier::Rect;
    use crate::predict::post::combine;

    const RES: f64 = 0.4;

    /// A 100x21 corridor (occupied outer ring, free inside); the belief knows columns 0..=60.
    fn corridor() -> (OccupancyGrid, OccupancyGrid) {
        let mut truth = OccupancyGrid::filled(100, 21, RES, [0.0, 0.0], Cell::Free).unwrap();
        for p in truth.positions().collect::<Vec<_>>() {
            if p.x == 0 || p.y == 0 || p.x == 99 || p.y == 20 {
                truth.set(p, Cell::Occupied);
            }
        }
        let mut belief = truth.clone();
        for p in truth.positions().filter(|p| p.x > 60).collect::<Vec<_>>() {
            belief.set(p, Cell::Unknown);
        }
        (truth, belief)
    }

    const ROBOT: Pos = Pos::new(5, 10);

    fn corridor_graph(belief: &OccupancyGrid) -> BeliefGraph {
        let mut g = BeliefGraph::new(belief, ROBOT, GraphParams::for_resolution(RES));
        g.update(belief, ROBOT);
        g.visit(ROBOT);
        g
    }

    /// Layouts: the truth (where unknown) and an all-occupied guess, so P_max = truth and
    /// P(free) = 0.5 on unknown cells that are truly free.
    fn half_prediction(truth: &OccupancyGrid, belief: &OccupancyGrid) -> Prediction {
        let mut pessimistic = belief.clone();
        for c in pessimistic.cells_mut() {
            if *c == Cell::Unknown {
                *c = Cell::Occupied;
            }
        }
        combine(
            belief,
            vec![truth.clone(), pessimistic],
            Rect::of_grid(belief),
        )
    }

    /// Only the all-occupied guess: P_max is the belief with unknown as occupied.
    fn pessimistic_prediction(belief: &OccupancyGrid) -> Prediction {
        let mut pessimistic = belief.clone();
        for c in pessimistic.cells_mut() {
            if *c == Cell::Unknown {
                *c = Cell::Occupied;
            }
        }
        combine(belief, vec![pessimistic], Rect::of_grid(belief))
    }

    fn feat(o: &Observation, k: usize, f: usize) -> f32 {
        o.node_inputs[k * NODE_DIM + f]
    }

    /// Every invariant of an observation of `g` with the robot at `robot`.
    fn check_invariants(o: &Observation, g: &BeliefGraph, robot: Pos) {
        let (m, n, nb) = (o.max_nodes, o.n_nodes, o.n_belief);
        assert!(n <= m);
        assert_eq!(nb, g.len());
        assert!(nb <= n);
        assert_eq!(o.node_inputs.len(), m * NODE_DIM);
        assert_eq!(o.node_padding_mask.len(), m);
        assert_eq!(o.edge_mask.len(), m * m);
        assert_eq!(o.cells.len(), n);
        for (k, node) in g.nodes().iter().enumerate() {
            assert_eq!(o.cells[k], node.cell, "belief nodes first, in belief order");
        }
        let mut seen = std::collections::HashSet::new();
        assert!(
            o.cells.iter().all(|c| seen.insert(*c)),
            "cells are distinct"
        );
        // Masks.
        for k in 0..m {
            assert_eq!(o.node_padding_mask[k], u8::from(k >= n));
            for l in 0..m {
                let v = o.edge_mask[k * m + l];
                assert_eq!(
                    v,
                    o.edge_mask[l * m + k],
                    "edge mask symmetric at ({k}, {l})"
                );
                if k >= n || l >= n {
                    assert_eq!(v, 1, "padding is masked");
                } else if k == l {
                    assert_eq!(v, 0, "self is attended");
                } else if v == 0 {
                    let d = o.cells[k] - o.cells[l];
                    let s = g.lattice.spacing;
                    assert!(d.x.abs() <= 2 * s && d.y.abs() <= 2 * s, "stencil edge");
                }
            }
        }
        for (k, node) in g.nodes().iter().enumerate() {
            for v in node.neighbours() {
                assert!(o.attends(k, v as usize), "belief edge {k}-{v} in the mask");
            }
        }
        // Features.
        let norm = (4 * g.params.window_half) as f32;
        for k in 0..m {
            let row = o.features(k).unwrap();
            if k >= n {
                assert!(row.iter().all(|&v| v == 0.0), "padding rows are zero");
                continue;
            }
            let c = o.cells[k];
            assert_eq!(row[FEAT_X], (c.x - robot.x) as f32 / norm);
            assert_eq!(row[FEAT_Y], (c.y - robot.y) as f32 / norm);
            if k < nb {
                assert_eq!(row[FEAT_UTILITY], g.node(k as u32).gain() as f32 / 62.0);
                assert_eq!(row[FEAT_P], 1.0);
                assert_eq!(row[FEAT_SIGNAL], 1.0);
            } else {
                assert_eq!(row[FEAT_UTILITY], -1.0);
                assert!((0.0..=1.0).contains(&row[FEAT_P]));
                assert_eq!(row[FEAT_SIGNAL], 0.0);
            }
        }
        // Current node and action set.
        let cur = g.node_at(robot).unwrap() as usize;
        assert_eq!(o.current_index, cur);
        assert_eq!(o.robot_cell(), Some(robot));
        let k_real = g
            .node(cur as u32)
            .nbrs
            .iter()
            .filter(|&&v| v != NO_NODE)
            .count();
        assert!(
            o.current_edge[..k_real].windows(2).all(|w| w[0] < w[1]),
            "sorted"
        );
        assert!(o.current_edge[..k_real].contains(&cur), "self included");
        for s in 0..K_SLOTS {
            if s >= k_real {
                assert_eq!((o.current_edge[s], o.edge_padding_mask[s]), (0, 1));
            } else {
                let v = o.current_edge[s];
                assert_eq!(o.edge_padding_mask[s], u8::from(v == cur));
                assert!(v < nb && o.attends(cur, v));
            }
        }
        let mut from_slots: Vec<Pos> = (0..K_SLOTS + 3).filter_map(|s| o.slot_cell(s)).collect();
        let mut nbrs: Vec<Pos> = g
            .node(cur as u32)
            .neighbours()
            .map(|v| g.node(v).cell)
            .collect();
        from_slots.sort();
        nbrs.sort();
        assert_eq!(
            from_slots, nbrs,
            "slot cells are exactly the belief neighbours"
        );
        assert_eq!(o.valid_slots().count(), nbrs.len());
        // Guidepost: flags exactly on the path after the robot; the path is a shortest one to the
        // nearest utility node.
        for k in 0..n {
            let on_path = o.guidepost_path.iter().skip(1).any(|&v| v == k);
            assert_eq!(feat(o, k, FEAT_GUIDEPOST), f32::from(u8::from(on_path)));
        }
        let succ = |u: u32| {
            let u = u as usize;
            (0..n)
                .filter(move |&v| v != u && o.attends(u, v))
                .map(move |v| (v as u32, cost_cm(o.cells[u], o.cells[v], RES)))
                .collect::<Vec<_>>()
        };
        let (dist, _) = dijkstra_all(n, cur as u32, succ);
        let best = (0..nb)
            .filter(|&v| v != cur && g.node(v as u32).gain() > 0 && dist[v] != u64::MAX)
            .map(|v| dist[v])
            .min();
        match best {
            None => assert!(o.guidepost_path.is_empty()),
            Some(best) => {
                let p = &o.guidepost_path;
                assert_eq!(p[0], cur);
                let last = *p.last().unwrap();
                assert!(
                    last < nb && g.node(last as u32).gain() > 0,
                    "ends at a utility node"
                );
                let mut cost = 0;
                for w in p.windows(2) {
                    assert!(o.attends(w[0], w[1]), "path follows edges");
                    cost += cost_cm(o.cells[w[0]], o.cells[w[1]], RES);
                }
                assert_eq!(cost, best, "shortest path to the nearest utility node");
            }
        }
    }

    #[test]
    fn lattice_graph_edges_follow_the_collision_rule() {
        let mut grid = OccupancyGrid::filled(28, 28, RES, [0.0, 0.0], Cell::Free).unwrap();
        // Lattice x, y in {1, 10, 19}: 9 points, all within the 5x5 stencil of each other.
        let open = LatticeGraph::new(&grid, Pos::new(1, 1), 9);
        assert_eq!(open.len(), 9);
        assert_eq!(open.edge_count(), 36);
        // A wall at x = 14 cuts the third column off; an unknown cell cuts (1,1)-(10,1).
        for y in 0..28 {
            grid.set(Pos::new(14, y), Cell::Occupied);
        }
        grid.set(Pos::new(5, 1), Cell::Unknown);
        let lg = LatticeGraph::new(&grid, Pos::new(1, 1), 9);
        assert_eq!(lg.len(), 9);
        assert_eq!(lg.edge_count(), 15 - 1 + 3);
        let id = |x, y| lg.node_at(Pos::new(x, y)).unwrap();
        assert!(!lg.has_edge(id(1, 1), id(10, 1)));
        assert!(lg.has_edge(id(1, 1), id(10, 10)));
        assert!(lg.has_edge(id(19, 1), id(19, 19)));
        assert!(!lg.has_edge(id(10, 10), id(19, 10)));
        for a in 0..lg.len() as u32 {
            assert_eq!(lg.slots(a).unwrap()[SELF_SLOT], a);
            assert!(!lg.has_edge(a, a));
            for b in 0..lg.len() as u32 {
                assert_eq!(lg.has_edge(a, b), lg.has_edge(b, a));
            }
        }
        // Non-free lattice points are not nodes; off-lattice cells have none.
        grid.set(Pos::new(10, 10), Cell::Occupied);
        let lg = LatticeGraph::new(&grid, Pos::new(1, 1), 9);
        assert_eq!(lg.len(), 8);
        assert_eq!(lg.node_at(Pos::new(10, 10)), None);
        assert_eq!(lg.node_at(Pos::new(2, 1)), None);
        assert_eq!(lg.cells()[0], Pos::new(1, 1));
        assert_eq!(lg.cell(99), None);
        assert_eq!(lg.neighbours(99).count(), 0);
    }

    #[test]
    fn corridor_policy_observation_without_prediction() {
        let (_, belief) = corridor();
        let g = corridor_graph(&belief);
        // Known columns 5..=59 (7) x rows 1, 10, 19: 21 belief nodes.
        assert_eq!(g.len(), 21);
        let o = policy_observation(&g, ROBOT, None, &belief, MAX_NODES).unwrap();
        check_invariants(&o, &g, ROBOT);
        assert_eq!((o.n_nodes, o.n_belief, o.max_nodes), (21, 21, 650));
        let cur = o.current_index;
        assert_eq!(o.cells[cur], ROBOT);
        // The robot at (5, 10) has 2 + 3 + 3 = 8 stencil neighbours in the corridor, plus itself.
        assert_eq!(o.valid_slots().count(), 8);
        assert_eq!(o.edge_padding_mask.iter().filter(|&&v| v == 0).count(), 8);
        let self_slot = o.current_edge.iter().position(|&v| v == cur).unwrap();
        assert_eq!(o.edge_padding_mask[self_slot], 1);
        assert_eq!(o.slot_cell(self_slot), None);
        assert_eq!(o.slot_cell(9), None, "padded slot");
        // Features of a known node two columns right of the robot: (+18, 0) / 392.
        let k = o.index_of(Pos::new(23, 10)).unwrap();
        assert_eq!(feat(&o, k, FEAT_X), 18.0 / 392.0);
        assert_eq!(feat(&o, k, FEAT_Y), 0.0);
        assert_eq!(feat(&o, cur, FEAT_UTILITY), 0.0, "visited node");
        // Nodes near the frontier at x = 60 have utility, those 28+ cells away none.
        let u = |x, y| feat(&o, o.index_of(Pos::new(x, y)).unwrap(), FEAT_UTILITY);
        assert!(u(23, 10) == 0.0 && u(32, 10) > 2.0 / 62.0 && u(59, 10) > 2.0 / 62.0);
        // Guidepost: to (32, 10), 3 x 3.6 m away; every path node but the robot's is flagged.
        let last = *o.guidepost_path.last().unwrap();
        assert_eq!(o.cells[last], Pos::new(32, 10));
        assert_eq!(feat(&o, last, FEAT_GUIDEPOST), 1.0);
        assert_eq!(feat(&o, cur, FEAT_GUIDEPOST), 0.0);
        let flagged = (0..o.n_nodes)
            .filter(|&k| feat(&o, k, FEAT_GUIDEPOST) == 1.0)
            .count();
        assert_eq!(flagged, o.guidepost_path.len() - 1);
        let cost: u64 = o
            .guidepost_path
            .windows(2)
            .map(|w| cost_cm(o.cells[w[0]], o.cells[w[1]], RES))
            .sum();
        assert_eq!(cost, 1080);
    }

    #[test]
    fn corridor_prediction_adds_unexplored_nodes() {
        let (truth, belief) = corridor();
        let g = corridor_graph(&belief);
        let pred = half_prediction(&truth, &belief);
        let o = policy_observation(&g, ROBOT, Some(&pred), &belief, MAX_NODES).unwrap();
        check_invariants(&o, &g, ROBOT);
        // Columns 68, 77, 86, 95 x 3 rows are predicted free: 12 more nodes, in lattice order.
        assert_eq!((o.n_nodes, o.n_belief), (33, 21));
        assert_eq!(o.cells[21], Pos::new(68, 1));
        assert_eq!(o.cells[22], Pos::new(77, 1));
        assert_eq!(o.cells[32], Pos::new(95, 19));
        for k in 21..33 {
            assert_eq!(feat(&o, k, FEAT_UTILITY), -1.0);
            assert_eq!(feat(&o, k, FEAT_SIGNAL), 0.0);
            assert_eq!(feat(&o, k, FEAT_P), 0.5);
        }
        for k in 0..21 {
            assert_eq!(feat(&o, k, FEAT_P), 1.0);
            assert_eq!(feat(&o, k, FEAT_SIGNAL), 1.0);
        }
        // Edges into predicted space run through unknown cells predicted free; they are not actions.
        let at = |x, y| o.index_of(Pos::new(x, y)).unwrap();
        assert!(o.attends(at(59, 10), at(68, 10)));
        assert!(o.attends(at(50, 10), at(68, 19)));
        assert!(!o.attends(at(41, 10), at(68, 10)), "three spacings apart");
        assert!(o.current_edge.iter().all(|&v| v < 21));
        // The same observation from the prediction graph built explicitly.
        let aug = prediction_graph(&g, Some(&pred), &belief).unwrap();
        assert_eq!(aug.len(), 33);
        let o2 = observation_on(&g, ROBOT, &aug, Some(&pred.p_free), &belief, MAX_NODES).unwrap();
        assert_eq!(o, o2);
        // A pessimistic prediction adds nothing.
        let o3 = policy_observation(
            &g,
            ROBOT,
            Some(&pessimistic_prediction(&belief)),
            &belief,
            MAX_NODES,
        )
        .unwrap();
        assert_eq!(o3.n_nodes, 21);
    }

    #[test]
    fn critic_and_policy_agree_on_belief_nodes() {
        let (truth, belief) = corridor();
        let g = corridor_graph(&belief);
        let gt = LatticeGraph::for_graph(&truth, &g).unwrap();
        assert_eq!(gt.len(), 33);
        let policy = policy_observation(
            &g,
            ROBOT,
            Some(&pessimistic_prediction(&belief)),
            &belief,
            MAX_NODES,
        )
        .unwrap();
        let critic = critic_observation(&g, ROBOT, &gt, None, &belief, MAX_NODES).unwrap();
        check_invariants(&critic, &g, ROBOT);
        assert_eq!((policy.n_nodes, critic.n_nodes), (21, 33));
        assert_eq!(policy.current_index, critic.current_index);
        assert_eq!(policy.current_edge, critic.current_edge);
        assert_eq!(policy.edge_padding_mask, critic.edge_padding_mask);
        assert_eq!(policy.cells[..], critic.cells[..21]);
        assert_eq!(
            policy.node_inputs[..21 * NODE_DIM],
            critic.node_inputs[..21 * NODE_DIM]
        );
        // Without a prediction the critic's unexplored nodes carry p = 0 (unknown cells).
        assert!((21..33).all(|k| feat(&critic, k, FEAT_P) == 0.0));
        // With P_max = truth the policy sees exactly the critic's graph.
        let pred = half_prediction(&truth, &belief);
        let p2 = policy_observation(&g, ROBOT, Some(&pred), &belief, MAX_NODES).unwrap();
        let c2 = critic_observation(&g, ROBOT, &gt, Some(&pred), &belief, MAX_NODES).unwrap();
        assert_eq!(p2, c2);
    }

    #[test]
    fn errors_name_the_problem() {
        let (truth, belief) = corridor();
        let g = corridor_graph(&belief);
        let pred = half_prediction(&truth, &belief);
        assert_eq!(
            policy_observation(&g, ROBOT, Some(&pred), &belief, 30),
            Err(ObserveError::TooManyNodes { nodes: 33, max: 30 })
        );
        let e = policy_observation(&g, ROBOT, None, &belief, 5).unwrap_err();
        assert_eq!(e, ObserveError::TooManyNodes { nodes: 21, max: 5 });
        assert!(e.to_string().contains("21 nodes"), "{e}");
        // Exactly max_nodes nodes fit.
        let o = policy_observation(&g, ROBOT, None, &belief, 21).unwrap();
        check_invariants(&o, &g, ROBOT);
        assert!(o.node_padding_mask.iter().all(|&v| v == 0));
        let off = Pos::new(6, 10);
        assert_eq!(
            policy_observation(&g, off, None, &belief, MAX_NODES),
            Err(ObserveError::RobotNotANode(off))
        );
        // A prediction of another map size.
        let small = OccupancyGrid::filled(50, 21, RES, [0.0, 0.0], Cell::Unknown).unwrap();
        let bad = combine(&small, vec![small.clone()], Rect::of_grid(&small));
        assert!(matches!(
            policy_observation(&g, ROBOT, Some(&bad), &belief, MAX_NODES),
            Err(ObserveError::GridMismatch {
                got_w: 50,
                want_w: 100,
                ..
            })
        ));
        // A ground-truth graph on another lattice or size.
        let shifted = LatticeGraph::new(&truth, Pos::new(6, 10), 9);
        assert_eq!(
            critic_observation(&g, ROBOT, &shifted, None, &belief, MAX_NODES),
            Err(ObserveError::LatticeMismatch {
                what: "the lattice graph"
            })
        );
        assert!(LatticeGraph::for_graph(&small, &g).is_err());
        let other = LatticeGraph::new(&small, ROBOT, 9);
        assert!(matches!(
            critic_observation(&g, ROBOT, &other, None, &belief, MAX_NODES),
            Err(ObserveError::GridMismatch { .. })
        ));
        // A belief of another size than the graph's.
        assert_eq!(
            policy_observation(&g, ROBOT, None, &small, MAX_NODES),
            Err(ObserveError::LatticeMismatch { what: "the belief" })
        );
    }

    /// Two corridors joined only through a long known detour; between them a 1-cell gap in each
    /// wall (no frontier: one unknown neighbour) that the prediction extends into a free shaft.
    fn detour_belief() -> OccupancyGrid {
        let mut b = OccupancyGrid::filled(64, 38, RES, [0.0, 0.0], Cell::Occupied).unwrap();
        for p in b.positions().collect::<Vec<_>>() {
            let (x, y) = (p.x, p.y);
            let inside = (1..=62).contains(&x) && (1..=36).contains(&y);
            let top = y <= 9;
            let left = x <= 9;
            let bottom = y >= 28 && x <= 54;
            let block = (11..=62).contains(&x) && (11..=26).contains(&y);
            let far_end = x >= 55 && y >= 28;
            let gap = x == 32 && (y == 10 || y == 27);
            let c = if !inside {
                Cell::Occupied
            } else if top || left || bottom {
                Cell::Free
            } else if block || far_end || gap {
                Cell::Unknown
            } else {
                Cell::Occupied
            };
            b.set(p, c);
        }
        b
    }

    #[test]
    fn guidepost_may_cross_predicted_space() {
        let belief = detour_belief();
        let robot = Pos::new(32, 5);
        let mut g = BeliefGraph::new(&belief, Pos::new(5, 5), GraphParams::for_resolution(RES));
        g.update(&belief, robot);
        g.visit(robot);
        // Top corridor 7, left column 2, bottom corridor 6.
        assert_eq!(g.len(), 15);
        let mut layout = belief.clone();
        for p in belief.positions() {
            if belief.at(p) == Cell::Unknown {
                let shaft = (29..=35).contains(&p.x);
                let far_end = p.x >= 55 && p.y >= 28;
                layout.set(
                    p,
                    if shaft || far_end {
                        Cell::Free
                    } else {
                        Cell::Occupied
                    },
                );
            }
        }
        let mut pessimistic = belief.clone();
        for c in pessimistic.cells_mut() {
            if *c == Cell::Unknown {
                *c = Cell::Occupied;
            }
        }
        let pred = combine(&belief, vec![layout, pessimistic], Rect::of_grid(&belief));
        let o = policy_observation(&g, robot, Some(&pred), &belief, MAX_NODES).unwrap();
        check_invariants(&o, &g, robot);
        assert_eq!(o.n_nodes, 18);
        assert_eq!(
            o.cells[15..],
            [Pos::new(32, 14), Pos::new(32, 23), Pos::new(59, 32)]
        );
        let path_cells: Vec<Pos> = o.guidepost_path.iter().map(|&k| o.cells[k]).collect();
        assert_eq!(path_cells.first(), Some(&robot));
        assert_eq!(path_cells.last(), Some(&Pos::new(32, 32)));
        let cost: u64 = path_cells
            .windows(2)
            .map(|w| cost_cm(w[0], w[1], RES))
            .sum();
        assert_eq!(cost, 1080, "down the predicted shaft");
        // Through (32, 14) or (32, 23) (equal costs), both prediction-only nodes.
        let shaft: Vec<usize> = o.guidepost_path[1..o.guidepost_path.len() - 1].to_vec();
        assert!(!shaft.is_empty());
        for &k in &shaft {
            assert!(k >= o.n_belief && o.cells[k].x == 32);
            assert_eq!(feat(&o, k, FEAT_GUIDEPOST), 1.0);
            assert_eq!(feat(&o, k, FEAT_SIGNAL), 0.0);
            assert_eq!(feat(&o, k, FEAT_UTILITY), -1.0);
            assert_eq!(feat(&o, k, FEAT_P), 0.5);
        }
        let shaft = o.index_of(Pos::new(32, 14)).unwrap();
        // The shaft is attended to but is no action.
        assert!(o.attends(o.current_index, shaft));
        assert!((0..K_SLOTS).all(|s| o.slot_cell(s) != Some(Pos::new(32, 14))));
        // Without the prediction the guidepost takes the known detour.
        let plain = policy_observation(&g, robot, None, &belief, MAX_NODES).unwrap();
        check_invariants(&plain, &g, robot);
        assert_eq!(plain.n_nodes, 15);
        let cells: Vec<Pos> = plain
            .guidepost_path
            .iter()
            .map(|&k| plain.cells[k])
            .collect();
        assert!(plain.guidepost_path.iter().all(|&k| k < 15));
        assert!(
            cells.iter().any(|c| c.x == 5 && (14..=23).contains(&c.y)),
            "down the left column: {cells:?}"
        );
        assert_eq!(cells.last().map(|c| c.y), Some(32));
        let cost: u64 = cells.windows(2).map(|w| cost_cm(w[0], w[1], RES)).sum();
        assert!(cost > 2000, "{cost}");
    }

    /// A real episode on generated worlds: every step's policy and critic observations satisfy the
    /// invariants, and the robot moves by the observation's action slots (the guidepost's next node
    /// when it is an action, else the nearest-frontier planner's waypoint).
    #[test]
    fn invariants_hold_along_simulated_episodes() {
        use crate::plan::{Task, make_planner};
        use crate::sim::worlds::{WorldSpec, generate};
        use crate::sim::{Episode, EpisodeConfig, LayoutKind};
        for (i, kind) in LayoutKind::ALL.into_iter().enumerate() {
            let spec = WorldSpec::new(kind, 11 + i as u64)
                .with_size(150, 150)
                .without_goal();
            let world = generate(&spec).unwrap();
            let mut ep = Episode::new(world, EpisodeConfig::new(Task::Explore)).unwrap();
            let truth = LatticeGraph::for_graph(&ep.world().grid, ep.graph().unwrap()).unwrap();
            let mut planner = make_planner("nearest", Task::Explore).unwrap();
            let mut by_slot = 0;
            let mut steps = 0;
            while !ep.is_done() && steps < 40 {
                let (g, belief, robot) = (ep.graph().unwrap(), ep.belief(), ep.robot());
                let pred = half_prediction(&ep.world().grid, belief);
                let plain = policy_observation(g, robot, None, belief, MAX_NODES).unwrap();
                let policy = policy_observation(g, robot, Some(&pred), belief, MAX_NODES).unwrap();
                let critic =
                    critic_observation(g, robot, &truth, Some(&pred), belief, MAX_NODES).unwrap();
                for o in [&plain, &policy, &critic] {
                    check_invariants(o, g, robot);
                }
                assert_eq!(
                    policy, critic,
                    "{kind}: P_max = truth gives the critic's graph"
                );
                assert!(critic.n_nodes >= truth.len());
                let nb = g.len();
                assert_eq!(
                    plain.node_inputs[..nb * NODE_DIM],
                    critic.node_inputs[..nb * NODE_DIM]
                );
                assert_eq!(plain.current_edge, critic.current_edge);
                for k in nb..critic.n_nodes {
                    // Unknown cells that are truly free: half of the layouts say free.
                    let want = if belief.is_free(critic.cells[k]) {
                        1.0
                    } else {
                        0.5
                    };
                    assert_eq!(feat(&critic, k, FEAT_P), want);
                }
                // Move.
                let next = policy.guidepost_path.get(1).copied();
                let slot = policy
                    .valid_slots()
                    .find(|&s| Some(policy.current_edge[s]) == next);
                let to = match slot {
                    Some(s) => {
                        by_slot += 1;
                        policy.slot_cell(s)
                    }
                    None => planner.plan(&ep.context()).unwrap().waypoint,
                };
                let Some(to) = to else { break };
                ep.move_to(to).unwrap();
                steps += 1;
            }
            assert!(steps > 5, "{kind}: only {steps} steps");
            assert!(by_slot > 0, "{kind}: no move by slot");
        }
    }
}
