//! D* Lite (Koenig & Likhachev, 2002, the optimised version) on the optimistic navigation graph.
//! The search runs backwards from the goal; when the robot moves or cells get revealed, only the
//! edges whose cost changed are repaired. The planner diffs consecutive beliefs itself, so it works
//! the same whether it is driven by the simulator or by a robot sending whole grids.

use super::astar::{nav_graph, nav_precheck};
use super::{Decision, PlanContext, PlanError, Planner, Status, Task};
use crate::graph::nav::{NavGraph, VertexId};
use crate::map::{OccupancyGrid, Pos};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

const INF: u64 = u64::MAX;
type Key = (u64, u64);

/// Incremental D* Lite state for one (map, anchor, goal).
#[derive(Debug, Clone)]
pub struct DStarLite {
    pub graph: NavGraph,
    /// Current edge costs, aligned with `graph.neighbours(v)`.
    costs: Vec<Vec<u64>>,
    g: Vec<u64>,
    rhs: Vec<u64>,
    km: u64,
    open: BinaryHeap<Reverse<(Key, VertexId)>>,
    key_of: Vec<Option<Key>>,
    start: VertexId,
    last: VertexId,
    belief: OccupancyGrid,
    /// Vertices expanded so far (a measure of the incremental saving).
    pub expansions: u64,
}

impl DStarLite {
    /// Initialises the search for the robot at vertex `start` on `belief`.
    pub fn new(graph: NavGraph, belief: &OccupancyGrid, start: VertexId) -> DStarLite {
        let n = graph.len();
        let costs = (0..n as VertexId)
            .map(|u| {
                graph
                    .neighbours(u)
                    .iter()
                    .map(|&v| graph.cost(belief, start, u, v).unwrap_or(INF))
                    .collect()
            })
            .collect();
        let goal = graph.goal_id();
        let mut s = DStarLite {
            costs,
            g: vec![INF; n],
            rhs: vec![INF; n],
            km: 0,
            open: BinaryHeap::new(),
            key_of: vec![None; n],
            start,
            last: start,
            belief: belief.clone(),
            expansions: 0,
            graph,
        };
        s.rhs[goal as usize] = 0;
        let k = s.calc_key(goal);
        s.push(goal, k);
        s.compute_shortest_path();
        s
    }

    fn calc_key(&self, s: VertexId) -> Key {
        let m = self.g[s as usize].min(self.rhs[s as usize]);
        (
            m.saturating_add(self.graph.heuristic(self.start, s))
                .saturating_add(self.km),
            m,
        )
    }

    fn push(&mut self, s: VertexId, k: Key) {
        self.key_of[s as usize] = Some(k);
        self.open.push(Reverse((k, s)));
    }

    fn top(&mut self) -> Option<(Key, VertexId)> {
        while let Some(&Reverse((k, s))) = self.open.peek() {
            if self.key_of[s as usize] == Some(k) {
                return Some((k, s));
            }
            self.open.pop();
        }
        None
    }

    fn update_vertex(&mut self, u: VertexId) {
        if self.g[u as usize] != self.rhs[u as usize] {
            let k = self.calc_key(u);
            if self.key_of[u as usize] != Some(k) {
                self.push(u, k);
            }
        } else {
            self.key_of[u as usize] = None;
        }
    }

    fn best_rhs(&self, u: VertexId) -> u64 {
        self.graph
            .neighbours(u)
            .iter()
            .zip(&self.costs[u as usize])
            .map(|(&v, &c)| c.saturating_add(self.g[v as usize]))
            .min()
            .unwrap_or(INF)
    }

    fn compute_shortest_path(&mut self) {
        let goal = self.graph.goal_id();
        loop {
            let top = self.top();
            let start_key = self.calc_key(self.start);
            let s = self.start as usize;
            let Some((k_old, u)) = top else { break };
            if !(k_old < start_key || self.rhs[s] > self.g[s]) {
                break;
            }
            self.expansions += 1;
            let k_new = self.calc_key(u);
            let ui = u as usize;
            if k_old < k_new {
                self.push(u, k_new);
            } else if self.g[ui] > self.rhs[ui] {
                self.g[ui] = self.rhs[ui];
                self.key_of[ui] = None;
                for i in 0..self.graph.neighbours(u).len() {
                    let p = self.graph.neighbours(u)[i];
                    if p != goal {
                        let c = self.costs[u as usize][i];
                        let cand = c.saturating_add(self.g[ui]);
                        if cand < self.rhs[p as usize] {
                            self.rhs[p as usize] = cand;
                        }
                    }
                    self.update_vertex(p);
                }
            } else {
                let g_old = self.g[ui];
                self.g[ui] = INF;
                for i in 0..self.graph.neighbours(u).len() {
                    let p = self.graph.neighbours(u)[i];
                    let c = self.costs[u as usize][i];
                    if p != goal && self.rhs[p as usize] == c.saturating_add(g_old) {
                        self.rhs[p as usize] = self.best_rhs(p);
                    }
                    self.update_vertex(p);
                }
                if u != goal {
                    self.rhs[ui] = self.best_rhs(u);
                }
                self.update_vertex(u);
            }
        }
    }

    /// Recomputes the costs of all edges of `verts`; returns the directed changes `(u, idx, old)`.
    fn refresh(&mut self, verts: &[VertexId], out: &mut Vec<(VertexId, usize, u64)>) {
        for &u in verts {
            for i in 0..self.graph.neighbours(u).len() {
                let v = self.graph.neighbours(u)[i];
                let new = self
                    .graph
                    .cost(&self.belief, self.start, u, v)
                    .unwrap_or(INF);
                let old = self.costs[u as usize][i];
                if new != old {
                    self.costs[u as usize][i] = new;
                    out.push((u, i, old));
                    if let Some(j) = self.graph.neighbours(v).iter().position(|&w| w == u) {
                        self.costs[v as usize][j] = new;
                        out.push((v, j, old));
                    }
                }
            }
        }
    }

    /// Moves the robot to `robot` on the new `belief` and repairs the search.
    pub fn update(&mut self, belief: &OccupancyGrid, robot: VertexId) {
        let bbox = self.belief.changed_rect(belief);
        self.belief.clone_from(belief);
        let old_robot = self.start;
        if robot != self.start {
            self.km = self
                .km
                .saturating_add(self.graph.heuristic(self.last, robot));
            self.last = robot;
            self.start = robot;
        }
        let mut verts: Vec<VertexId> = Vec::new();
        if let Some(r) = bbox {
            let m = self.graph.max_edge_cells();
            let (x0, y0, x1, y1) = (r.x0 - m, r.y0 - m, r.x1 + m, r.y1 + m);
            for v in 0..self.graph.len() as VertexId {
                let c = self.graph.cell(v);
                if c.x >= x0 && c.x < x1 && c.y >= y0 && c.y < y1 {
                    verts.push(v);
                }
            }
        }
        if old_robot != robot {
            verts.push(old_robot);
            verts.push(robot);
        }
        let mut changes = Vec::new();
        self.refresh(&verts, &mut changes);
        let goal = self.graph.goal_id();
        for (u, i, c_old) in changes {
            let v = self.graph.neighbours(u)[i];
            let c_new = self.costs[u as usize][i];
            let ui = u as usize;
            if u != goal {
                if c_old > c_new {
                    let cand = c_new.saturating_add(self.g[v as usize]);
                    if cand < self.rhs[ui] {
                        self.rhs[ui] = cand;
                    }
                } else if self.rhs[ui] == c_old.saturating_add(self.g[v as usize]) {
                    self.rhs[ui] = self.best_rhs(u);
                }
            }
            self.update_vertex(u);
        }
        self.compute_shortest_path();
    }

    /// Cost of the optimal path from the robot to the goal (`None` if unreachable).
    pub fn cost_to_goal(&self) -> Option<u64> {
        let c = self.rhs[self.start as usize];
        (c != INF).then_some(c)
    }

    /// The best next vertex: argmin over neighbours of edge cost + g (ties: smaller id).
    pub fn next(&self, u: VertexId) -> Option<VertexId> {
        self.graph
            .neighbours(u)
            .iter()
            .zip(&self.costs[u as usize])
            .filter(|&(_, &c)| c != INF)
            .map(|(&v, &c)| (c.saturating_add(self.g[v as usize]), v))
            .filter(|&(t, _)| t != INF)
            .min()
            .map(|(_, v)| v)
    }

    /// The current optimal path (cells) from the robot to the goal.
    pub fn path(&self) -> Vec<Pos> {
        let goal = self.graph.goal_id();
        let mut out = vec![self.graph.cell(self.start)];
        let mut u = self.start;
        for _ in 0..self.graph.len() {
            if u == goal {
                break;
            }
            match self.next(u) {
                Some(v) => {
                    out.push(self.graph.cell(v));
                    u = v;
                }
                None => break,
            }
        }
        out
    }
}

/// The D* Lite planner.
#[derive(Debug, Default, Clone)]
pub struct DStarLitePlanner {
    graph: Option<NavGraph>,
    state: Option<DStarLite>,
}

impl DStarLitePlanner {
    /// The current state (for tests and measurements).
    pub fn state(&self) -> Option<&DStarLite> {
        self.state.as_ref()
    }
}

impl Planner for DStarLitePlanner {
    fn name(&self) -> &str {
        "dstar"
    }
    fn task(&self) -> Task {
        Task::Navigate
    }
    fn reset(&mut self) {
        self.state = None;
    }
    fn plan(&mut self, ctx: &PlanContext) -> Result<Decision, PlanError> {
        let g = nav_graph(&mut self.graph, "dstar", ctx)?;
        let robot = match nav_precheck(g, ctx) {
            Ok(r) => r,
            Err(stop) => return Ok(stop),
        };
        let reuse = self
            .state
            .as_ref()
            .is_some_and(|s| s.graph.matches(ctx.belief, ctx.anchor, g.goal));
        if reuse {
            if let Some(s) = self.state.as_mut() {
                s.update(ctx.belief, robot);
            }
        } else {
            self.state = Some(DStarLite::new(g.clone(), ctx.belief, robot));
        }
        let Some(s) = self.state.as_ref() else {
            return Ok(Decision::stop(Status::GoalUnreachable));
        };
        if s.cost_to_goal().is_none() {
            return Ok(Decision::stop(Status::GoalUnreachable));
        }
        let path = s.path();
        if path.len() < 2 {
            return Ok(Decision::stop(Status::GoalUnreachable));
        }
        Ok(Decision::along(path))
    }
}
