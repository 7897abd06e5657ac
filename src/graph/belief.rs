//! The belief graph (spec §5.3): lattice nodes on known free space reachable from the robot, with
//! frontier utilities and collision-free 5x5-stencil edges, updated incrementally after each scan.
//!
//! Kept from the reference: the 78.4 m updating window, utility = number of downsampled frontiers
//! strictly within 12.8 m in line of sight, counts <= 2 become 0, existing nodes re-evaluated only
//! within 32 m and while their utility is > 0, new frontiers taken within 16.8 m, symmetric edges,
//! nodes and edges never removed (but see (3)), a visited node's utility set to 0.
//!
//! Changed on purpose (2): when no reachable node has utility left while frontier points remain,
//! the graph enters a residual mode that gives each point to one observing node (see
//! `residual_pass`), so narrow doors are not left unexplored.
//!
//! Changed on purpose (1): unresolved edge slots are retried for nodes within 26.2 m of the robot
//! (sensor range 16 m + the longest stencil edge 10.18 m) instead of 19.6 m, and for every node
//! created this step. A slot can only become free when a cell on it is revealed, which happens
//! within the sensor range, so this radius is exactly the set of slots that can change; with
//! 19.6 m some edges towards far new nodes were never formed.
//!
//! Changed on purpose (3): a belief can lose free space (a robot's map, not the simulator's);
//! edges whose line crosses a cell no longer known free are then cut, and put back when the line is
//! clear again, and nodes near cells that were occupied and are free again look for frontier
//! points anew (`repair`).

mod repair;

use super::lattice::{K_SLOTS, Lattice, SELF_SLOT, offset_slot, slot_offset};
use crate::map::frontier::{Rect, downsample, frontier_cells_in, window_cells_from};
use crate::map::los::{Blocking, line_of_sight};
use crate::map::morph::Connectivity;
use crate::map::runs::FreeRuns;
use crate::map::{OccupancyGrid, Pos};

/// Length of a straight move between two cells in whole centimetres, rounded up, so that sums
/// of edge costs never undercut the straight-line heuristic (A* stays admissible and consistent).
pub fn edge_cost_cm(a: Pos, b: Pos, resolution: f64) -> u64 {
    (a.dist(b) * resolution * 100.0 - 1e-9).ceil().max(0.0) as u64
}

/// Straight-line distance between two cells in whole centimetres, rounded down (a heuristic).
pub fn heuristic_cm(a: Pos, b: Pos, resolution: f64) -> u64 {
    (a.dist(b) * resolution * 100.0).floor().max(0.0) as u64
}

/// Dense node id.
pub type NodeId = u32;
/// Marker for "no node".
pub const NO_NODE: NodeId = u32::MAX;

/// Graph constants in cells, derived from the reference's metric values and the grid resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraphParams {
    /// Node spacing (3.6 m).
    pub spacing: i32,
    /// Half-size of the updating window (39.2 m).
    pub window_half: i32,
    /// Frontiers strictly closer than this count towards a node's utility (12.8 m).
    pub utility_range: f64,
    /// Counts `<=` this become 0 (2).
    pub min_utility: u32,
    /// Existing nodes farther than this are not re-evaluated (32 m).
    pub node_update_radius: f64,
    /// New frontiers are taken within this distance of the robot (16.8 m).
    pub new_frontier_radius: f64,
    /// Unresolved edge slots are retried within this distance of the robot (26.2 m).
    pub edge_update_radius: f64,
}

impl GraphParams {
    /// The reference constants for a grid of `resolution` metres per cell.
    pub fn for_resolution(resolution: f64) -> GraphParams {
        let c = |m: f64| m / resolution;
        GraphParams {
            spacing: c(3.6).round().max(1.0) as i32,
            window_half: c(39.2).round() as i32,
            utility_range: c(12.8),
            min_utility: 2,
            node_update_radius: c(32.0),
            new_frontier_radius: c(16.8),
            edge_update_radius: c(16.0 + 3.6 * 2.0 * std::f64::consts::SQRT_2 + 0.01),
        }
    }
}

/// One node of the belief graph.
#[derive(Debug, Clone)]
pub struct Node {
    pub cell: Pos,
    /// Lattice coordinates.
    pub lat: (i32, i32),
    /// Number of observable downsampled frontiers (0 or > min_utility).
    pub utility: u32,
    /// The frontier points counted in `utility`.
    pub observable: Vec<Pos>,
    pub visited: bool,
    /// Residual utility: frontier points assigned to this node in residual mode (step 6 of
    /// [`BeliefGraph::update`]); 0 outside that mode.
    pub residual: u32,
    needs_update: bool,
    /// Neighbour per stencil slot (`NO_NODE` = none or not yet resolved); slot 12 is the node.
    pub nbrs: [NodeId; K_SLOTS],
}

impl Node {
    /// What the planners maximise: the utility, or the residual utility in residual mode.
    pub fn gain(&self) -> u32 {
        self.utility + self.residual
    }

    /// Neighbour ids, self excluded, in slot order.
    pub fn neighbours(&self) -> impl Iterator<Item = NodeId> + '_ {
        self.nbrs
            .iter()
            .enumerate()
            .filter(|&(s, &n)| s != SELF_SLOT && n != NO_NODE)
            .map(|(_, &n)| n)
    }
}

/// The incremental belief graph.
#[derive(Debug, Clone)]
pub struct BeliefGraph {
    pub params: GraphParams,
    pub lattice: Lattice,
    resolution: f64,
    nodes: Vec<Node>,
    /// Dense lattice index -> node id.
    by_lattice: Vec<NodeId>,
    /// Downsampled frontiers of the window at the last update, with a membership map.
    prev_win: Vec<Pos>,
    prev_win_mark: Vec<bool>,
    /// Membership map of the whole-belief frontier set.
    global_mark: Vec<bool>,
    global: Vec<Pos>,
    /// Free-cell components of the window (reused buffers).
    runs: FreeRuns,
    first_update: bool,
    /// Residual mode (see [`BeliefGraph::update`] step 6): frontier points given up on, and the
    /// current (frontier point, node) assignments.
    dead: Vec<bool>,
    residual: Vec<(Pos, NodeId)>,
    /// Frontier cells of the whole belief (row-major) and the belief they were computed on.
    raw: Vec<Pos>,
    raw_belief: Option<OccupancyGrid>,
    /// The occupied cells of the grid as sensed at the last update (a bitset, row-major), when
    /// the belief was a grown copy of it ([`BeliefGraph::update_sensed`]).
    prev_occupied: Option<Vec<u64>>,
    /// Edges cut because free space under them was lost (node, slot; from the smaller id), to be
    /// put back when their line is clear again (`repair`).
    cut: Vec<(NodeId, usize)>,
}

impl BeliefGraph {
    /// An empty graph over a grid whose lattice is anchored at `anchor` (the start cell).
    pub fn new(grid: &OccupancyGrid, anchor: Pos, params: GraphParams) -> BeliefGraph {
        let lattice = Lattice::new(grid, anchor, params.spacing);
        let n = grid.width() * grid.height();
        BeliefGraph {
            params,
            by_lattice: vec![NO_NODE; lattice.len()],
            lattice,
            resolution: grid.resolution(),
            nodes: Vec::new(),
            prev_win: Vec::new(),
            prev_win_mark: vec![false; n],
            global_mark: vec![false; n],
            global: Vec::new(),
            runs: FreeRuns::default(),
            first_update: true,
            dead: vec![false; n],
            residual: Vec::new(),
            raw: Vec::new(),
            raw_belief: None,
            prev_occupied: None,
            cut: Vec::new(),
        }
    }

    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id as usize]
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The node at a cell, if any.
    pub fn node_at(&self, p: Pos) -> Option<NodeId> {
        let (i, j) = self.lattice.coords_of_cell(p)?;
        let d = self.lattice.dense(i, j)?;
        let id = self.by_lattice[d];
        (id != NO_NODE).then_some(id)
    }

    /// The downsampled frontier points of the whole belief at the last update.
    pub fn global_frontiers(&self) -> &[Pos] {
        &self.global
    }

    /// Whether any node still has utility > 0.
    pub fn has_utility(&self) -> bool {
        self.nodes.iter().any(|n| n.gain() > 0)
    }

    /// Whether every node with utility that the node at `robot` would reach is behind an edge
    /// cut because the belief lost free space (see `repair`): none is reachable now, and one
    /// would be with the cut edges back (a door that shut). Never so in a belief that only
    /// grows, which cuts nothing.
    pub fn utility_cut_off(&self, robot: Pos) -> bool {
        if self.cut.is_empty() || self.reaches_utility(robot) {
            return false;
        }
        let mut cut_nbrs = vec![Vec::new(); self.nodes.len()];
        for &(id, s) in &self.cut {
            if let Some(m) = self.edge_end(id, s) {
                cut_nbrs[id as usize].push(m);
                cut_nbrs[m as usize].push(id);
            }
        }
        self.has_reachable_utility(self.reach(robot, &cut_nbrs))
    }

    /// Whether a node with utility (or residual gain) is reachable along graph edges from the
    /// node at `robot` (none is when the robot is on no node).
    pub fn reaches_utility(&self, robot: Pos) -> bool {
        self.has_reachable_utility(self.reachable_from(robot))
    }

    fn has_reachable_utility(&self, reach: Vec<bool>) -> bool {
        self.nodes.iter().zip(reach).any(|(n, r)| r && n.gain() > 0)
    }

    /// Sum of node utilities.
    pub fn total_utility(&self) -> u64 {
        self.nodes.iter().map(|n| n.gain() as u64).sum()
    }

    /// Edge cost between two cells in centimetres (see [`edge_cost_cm`]).
    pub fn edge_cost(&self, a: Pos, b: Pos) -> u64 {
        edge_cost_cm(a, b, self.resolution)
    }

    /// Neighbours of a node with edge costs in centimetres.
    pub fn successors(&self, id: NodeId) -> impl Iterator<Item = (NodeId, u64)> + '_ {
        let a = self.nodes[id as usize].cell;
        self.nodes[id as usize]
            .neighbours()
            .map(move |m| (m, self.edge_cost(a, self.nodes[m as usize].cell)))
    }

    /// Marks the node at the robot's cell visited: utility 0, frontier set cleared (spec §5.3.7).
    pub fn visit(&mut self, robot: Pos) {
        if let Some(id) = self.node_at(robot) {
            let n = &mut self.nodes[id as usize];
            n.visited = true;
            n.utility = 0;
            n.residual = 0;
            n.observable.clear();
        }
    }

    /// Counts frontiers of `cands` observable from `cell` (strictly within range, line of sight).
    fn observe(&self, belief: &OccupancyGrid, cell: Pos, cands: &[Pos], into: &mut Vec<Pos>) {
        let r2 = self.params.utility_range * self.params.utility_range;
        for &f in cands {
            if (cell.dist2(f) as f64) < r2
                && !into.contains(&f)
                && line_of_sight(belief, cell, f, Blocking::OccupiedOrUnknown)
            {
                into.push(f);
            }
        }
    }

    /// Brings the whole-belief frontier cells up to date: only cells within one cell of what changed
    /// since the last update can change their frontier status, so only that rectangle is recomputed
    /// (the whole grid on the first call or when the shape changes).
    fn refresh_raw_frontiers(&mut self, belief: &OccupancyGrid) {
        let whole = Rect::of_grid(belief);
        let changed = match &self.raw_belief {
            Some(prev) if prev.width() == belief.width() && prev.height() == belief.height() => {
                prev.changed_rect(belief)
            }
            _ => {
                self.raw.clear();
                Some(whole)
            }
        };
        if let Some(r) = changed {
            let region = Rect {
                x0: (r.x0 - 1).max(0),
                y0: (r.y0 - 1).max(0),
                x1: (r.x1 + 1).min(whole.x1),
                y1: (r.y1 + 1).min(whole.y1),
            };
            let fresh = frontier_cells_in(belief, region, whole);
            let key = |c: &Pos| (c.y, c.x);
            let mut merged = Vec::with_capacity(self.raw.len() + fresh.len());
            let mut old = self
                .raw
                .iter()
                .copied()
                .filter(|c| !region.contains(*c))
                .peekable();
            let mut new = fresh.into_iter().peekable();
            loop {
                let next = match (old.peek(), new.peek()) {
                    (Some(a), Some(b)) if key(a) <= key(b) => old.next(),
                    (Some(_), Some(_)) | (None, Some(_)) => new.next(),
                    (Some(_), None) => old.next(),
                    (None, None) => break,
                };
                merged.extend(next);
            }
            self.raw = merged;
        }
        match &mut self.raw_belief {
            Some(prev) => prev.clone_from(belief),
            None => self.raw_belief = Some(belief.clone()),
        }
    }

    /// Updates the graph after a scan with the robot at `robot` (spec §5.3 steps 1-5).
    pub fn update(&mut self, belief: &OccupancyGrid, robot: Pos) {
        self.update_sensed(belief, None, robot);
    }

    /// [`BeliefGraph::update`] on a `belief` that is `sensed` with its obstacles grown by the
    /// robot's radius (`map::distance::inflate`). Cells that were occupied and are free again (a
    /// door that opened) are read from `sensed`: in the grown grid the robot's own way out from
    /// a wall it is near moves with it, and would count as a door opening at every step.
    pub fn update_sensed(
        &mut self,
        belief: &OccupancyGrid,
        sensed: Option<&OccupancyGrid>,
        robot: Pos,
    ) {
        // A sensed grid of another shape than the belief's cannot be the one it was grown from.
        let sensed =
            sensed.filter(|s| s.width() == belief.width() && s.height() == belief.height());
        let p = self.params;
        let anchor = self.lattice.anchor;
        let win = Rect::around(belief, robot, p.window_half);
        // 0. Edges through cells that are no longer known free are cut (a robot's map can lose
        //    free space; see `repair`).
        let mut reopened = None;
        if let Some(prev) = self
            .raw_belief
            .as_ref()
            .filter(|b| b.width() == belief.width() && b.height() == belief.height())
        {
            let change = repair::free_change(prev, belief);
            // Doors that opened, on the grids as sensed: the last belief was one when it came
            // without a sensed grid (no radius then).
            let now = sensed.unwrap_or(belief);
            reopened = match &self.prev_occupied {
                Some(bits) => repair::reopened_since(bits, now),
                None if sensed.is_some() => repair::free_change(prev, now).reopened,
                None => change.reopened,
            };
            self.repair(belief, change);
            if let Some(r) = reopened {
                self.revive(belief, r);
            }
        }
        match sensed {
            Some(now) => repair::occupied_bits(now, self.prev_occupied.get_or_insert_default()),
            None => self.prev_occupied = None,
        }
        // 1. Frontier cells of the whole belief, one pass; the window's cells follow from them:
        //    inside the window they are the same, except on its border ring, where neighbours
        //    outside the window count as not unknown (the reference cuts the window out first).
        self.refresh_raw_frontiers(belief);
        let raw = std::mem::take(&mut self.raw);
        let win_cells = window_cells_from(belief, &raw, win);
        let f_win = downsample(&win_cells, anchor);
        let nf2 = p.new_frontier_radius * p.new_frontier_radius;
        let new_frontiers: Vec<Pos> = f_win
            .iter()
            .copied()
            .filter(|&f| {
                self.first_update
                    || (!self.prev_win_mark[belief.index(f)] && (f.dist2(robot) as f64) <= nf2)
            })
            .collect();
        for &f in &self.prev_win {
            self.prev_win_mark[belief.index(f)] = false;
        }
        for &f in &f_win {
            self.prev_win_mark[belief.index(f)] = true;
        }
        self.prev_win.clone_from(&f_win);
        // 2. Whole-belief frontiers.
        for &f in &self.global {
            self.global_mark[belief.index(f)] = false;
        }
        self.global = downsample(&raw, anchor);
        self.raw = raw;
        for &f in &self.global {
            self.global_mark[belief.index(f)] = true;
        }
        // 3. Candidates: lattice points in the 8-connected free component of the window
        //    containing the robot.
        self.runs.rebuild(belief, win, Connectivity::Eight);
        let robot_label = self.runs.label_at(robot);
        // 4. Create or re-evaluate nodes.
        let (ri, rj) = self.lattice.range_in(win.x0, win.y0, win.x1, win.y1);
        let mut created = Vec::new();
        let nu2 = p.node_update_radius * p.node_update_radius;
        for j in rj.clone() {
            for i in ri.clone() {
                let cell = self.lattice.cell(i, j);
                if robot_label.is_none() || self.runs.label_at(cell) != robot_label {
                    continue;
                }
                let Some(d) = self.lattice.dense(i, j) else {
                    continue;
                };
                let id = self.by_lattice[d];
                if id == NO_NODE {
                    let mut obs = Vec::new();
                    self.observe(belief, cell, &f_win, &mut obs);
                    if obs.len() as u32 <= p.min_utility {
                        obs.clear();
                    }
                    let mut nbrs = [NO_NODE; K_SLOTS];
                    let nid = self.nodes.len() as NodeId;
                    nbrs[SELF_SLOT] = nid;
                    self.nodes.push(Node {
                        cell,
                        lat: (i, j),
                        utility: obs.len() as u32,
                        observable: obs,
                        visited: false,
                        residual: 0,
                        needs_update: true,
                        nbrs,
                    });
                    self.by_lattice[d] = nid;
                    created.push(nid);
                } else {
                    let n = &self.nodes[id as usize];
                    // Near cells that were occupied and are free now (a door opened) a node not
                    // yet visited may see again frontier points that are not new: it looks at
                    // all the window's.
                    let again = !n.visited
                        && reopened.is_some_and(|r| repair::near(cell, &r, p.utility_range));
                    if !again && (n.utility == 0 || (n.cell.dist2(robot) as f64) > nu2) {
                        continue;
                    }
                    let mut obs = std::mem::take(&mut self.nodes[id as usize].observable);
                    obs.retain(|f| self.global_mark[belief.index(*f)]);
                    let cands = if again { &f_win } else { &new_frontiers };
                    self.observe(belief, cell, cands, &mut obs);
                    if obs.len() as u32 <= p.min_utility {
                        obs.clear();
                    }
                    let n = &mut self.nodes[id as usize];
                    n.utility = obs.len() as u32;
                    n.observable = obs;
                }
            }
        }
        // 5. Edges.
        let er2 = p.edge_update_radius * p.edge_update_radius;
        let mut is_new = vec![false; 0];
        if !created.is_empty() {
            is_new = vec![false; self.nodes.len()];
            for &c in &created {
                is_new[c as usize] = true;
            }
        }
        for id in 0..self.nodes.len() {
            let (cell, lat, needs) = {
                let n = &self.nodes[id];
                (n.cell, n.lat, n.needs_update)
            };
            let fresh = is_new.get(id).copied().unwrap_or(false);
            if !(fresh || (needs && (cell.dist2(robot) as f64) <= er2)) {
                continue;
            }
            for s in 0..K_SLOTS {
                if s == SELF_SLOT || self.nodes[id].nbrs[s] != NO_NODE {
                    continue;
                }
                let (di, dj) = slot_offset(s);
                let Some(d) = self.lattice.dense(lat.0 + di, lat.1 + dj) else {
                    continue;
                };
                let m = self.by_lattice[d];
                if m == NO_NODE {
                    continue;
                }
                let mc = self.nodes[m as usize].cell;
                if line_of_sight(belief, cell, mc, Blocking::OccupiedOrUnknown) {
                    self.nodes[id].nbrs[s] = m;
                    self.nodes[m as usize].nbrs[offset_slot(-di, -dj)] = id as NodeId;
                }
            }
            if self.nodes[id].utility == 0 {
                self.nodes[id].needs_update = false;
            }
        }
        self.residual_pass(belief, robot);
        self.first_update = false;
    }

    /// Node ids reachable from the node at `robot` along graph edges (flags by id).
    fn reachable_from(&self, robot: Pos) -> Vec<bool> {
        self.reach(robot, &[])
    }

    /// [`BeliefGraph::reachable_from`] along graph edges and the edges `extra[id]` (by node id;
    /// shorter than the node list is fine).
    fn reach(&self, robot: Pos, extra: &[Vec<NodeId>]) -> Vec<bool> {
        let mut seen = vec![false; self.nodes.len()];
        let Some(r) = self.node_at(robot) else {
            return seen;
        };
        let mut stack = vec![r];
        seen[r as usize] = true;
        while let Some(u) = stack.pop() {
            let more = extra.get(u as usize).map_or(&[][..], |e| &e[..]);
            for v in self.nodes[u as usize]
                .neighbours()
                .chain(more.iter().copied())
            {
                if !seen[v as usize] {
                    seen[v as usize] = true;
                    stack.push(v);
                }
            }
        }
        seen
    }

    /// Step 6, residual utility (changed on purpose). The reference's rule (a node counts only if
    /// it sees more than 2 frontier points) declared exploration complete with whole rooms unseen:
    /// behind a door glimpsed at a grazing angle a node sees just one or two points. So when no
    /// node reachable from the robot has utility left but frontier points remain, each remaining
    /// point is given to its closest unvisited, reachable node that observes it (utility 1 per
    /// point). Once the robot has stood on that node and the point is still a frontier, the point is
    /// given up (it borders cells the sensor cannot see, such as wall interiors beyond 9 cells),
    /// so every point costs at most one detour and the episode still ends.
    fn residual_pass(&mut self, belief: &OccupancyGrid, robot: Pos) {
        let here = self.node_at(robot);
        for &(f, n) in &self.residual {
            if Some(n) == here && self.global_mark[belief.index(f)] {
                self.dead[belief.index(f)] = true;
            }
        }
        self.residual.clear();
        for n in &mut self.nodes {
            n.residual = 0;
        }
        let reach = self.reachable_from(robot);
        let live_utility = self
            .nodes
            .iter()
            .enumerate()
            .any(|(i, n)| n.utility > 0 && reach[i]);
        if live_utility {
            return;
        }
        let r2 = self.params.utility_range * self.params.utility_range;
        let span = (self.params.utility_range / self.params.spacing as f64).ceil() as i32 + 1;
        for gi in 0..self.global.len() {
            let f = self.global[gi];
            if self.dead[belief.index(f)] {
                continue;
            }
            // Lattice points around f, closest first by (distance, id).
            let rel = f - self.lattice.anchor;
            let (ci, cj) = (
                rel.x.div_euclid(self.params.spacing),
                rel.y.div_euclid(self.params.spacing),
            );
            let mut best: Option<(i64, NodeId)> = None;
            for j in cj - span..=cj + span + 1 {
                for i in ci - span..=ci + span + 1 {
                    let Some(d) = self.lattice.dense(i, j) else {
                        continue;
                    };
                    let id = self.by_lattice[d];
                    if id == NO_NODE || !reach[id as usize] || self.nodes[id as usize].visited {
                        continue;
                    }
                    let c = self.nodes[id as usize].cell;
                    let d2 = c.dist2(f);
                    if (d2 as f64) < r2
                        && best.is_none_or(|b| (d2, id) < b)
                        && line_of_sight(belief, c, f, Blocking::OccupiedOrUnknown)
                    {
                        best = Some((d2, id));
                    }
                }
            }
            match best {
                Some((_, id)) => {
                    self.nodes[id as usize].residual += 1;
                    self.residual.push((f, id));
                }
                None => self.dead[belief.index(f)] = true,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Cell;

    /// The incrementally kept frontier cells equal a full recomputation after every scan.
    #[test]
    fn incremental_frontier_cells_equal_a_full_pass() {
        use crate::sim::worlds::{WorldSpec, generate};
        use crate::sim::{LayoutKind, Lidar};
        for (k, kind) in LayoutKind::ALL.into_iter().enumerate() {
            let world = generate(&WorldSpec::new(kind, 40 + k as u64).with_size(120, 90)).unwrap();
            let mut belief = world.grid.like(Cell::Unknown);
            let mut g = BeliefGraph::new(&belief, world.start, GraphParams::for_resolution(0.4));
            let free: Vec<Pos> = world
                .grid
                .positions()
                .filter(|&p| world.grid.is_free(p))
                .collect();
            for i in 0..25 {
                let at = if i == 0 {
                    world.start
                } else {
                    free[(i * 7919) % free.len()]
                };
                Lidar::default().scan(&world.grid, &mut belief, at);
                g.update(&belief, world.start);
                let whole = Rect::of_grid(&belief);
                assert_eq!(
                    g.raw,
                    frontier_cells_in(&belief, whole, whole),
                    "{kind} scan {i}"
                );
            }
        }
    }
}
