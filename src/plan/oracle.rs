//! The privileged exploration expert ("oracle"): it sees the ground truth, which no deployable
//! planner does, and exists to teach the learned planner (behaviour cloning / DAgger labels) and as
//! a reference row in benchmarks.
//!
//! Each step, replanned from scratch:
//! 1. **Viewpoints.** Every lattice point that is free in the truth is a candidate; what it would
//!    observe is the set of truly free cells the LiDAR reveals from it on the true map (computed
//!    once per episode).
//! 2. **Set cover.** Greedy: repeatedly take the candidate that observes the most truly free cells
//!    still unknown in the belief, until no candidate adds at least [`Oracle::min_gain`] cells.
//! 3. **Tour.** An open tour from the robot through the chosen viewpoints: nearest neighbour, then
//!    2-opt and or-opt (move one stop), with costs = shortest paths on the ground-truth lattice graph (centimetres).
//! 4. **Move.** Towards the tour's first viewpoint: the belief-graph neighbour of the robot that
//!    minimises edge length + true graph distance to it (the move itself stays in known free
//!    space, like every planner's).
//!
//! `oracle` keeps driving to the viewpoint it chose while that still adds enough (so it does not
//! dither between tours of equal length). `oracle-fresh` ([`Oracle::fresh`]) chooses again at
//! every step: its decision is a function of the state alone, which is what DAgger relabelling of
//! states another policy drove to needs (the committed target is not in the observation).
//!
//! When no viewpoint adds enough (the rest is hidden from every lattice point) but the belief
//! graph still has utility, it falls back to the nearest-frontier rule, so its episodes end the way
//! the others' do.

use super::nearest::Nearest;
use super::{Decision, PlanContext, PlanError, Planner, Status, Task, explore_inputs};
use crate::graph::observe::LatticeGraph;
use crate::graph::search::dijkstra_all;
use crate::graph::{BeliefGraph, NodeId};
use crate::map::{Cell, OccupancyGrid, Pos};
use crate::sim::lidar::Lidar;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Per-episode data: the truth's lattice graph and what each of its nodes observes.
struct TruthView {
    anchor: Pos,
    spacing: i32,
    size: (usize, usize),
    graph: LatticeGraph,
    /// Node id -> indices of the truly free cells its scan reveals.
    sees: Vec<Vec<u32>>,
}

/// The oracle planner (see the module docs).
pub struct Oracle {
    /// Smallest number of newly observed free cells that makes a viewpoint worth visiting.
    pub min_gain: usize,
    /// Passes of 2-opt over the tour (each pass is O(k²)).
    pub two_opt_passes: usize,
    lidar: Lidar,
    view: Option<TruthView>,
    /// Whether to keep driving to the chosen viewpoint (`oracle`) or choose again every step
    /// (`oracle-fresh`).
    pub commit: bool,
    /// The viewpoint being driven to (truth-graph id): kept while it still adds `min_gain` cells,
    /// so the expert does not dither between tours of equal length.
    committed: Option<NodeId>,
}

impl Oracle {
    /// The stateless variant `oracle-fresh`: no commitment to a viewpoint between steps.
    pub fn fresh() -> Oracle {
        Oracle {
            commit: false,
            ..Oracle::default()
        }
    }
}

impl Default for Oracle {
    fn default() -> Self {
        Oracle {
            min_gain: 8,
            two_opt_passes: 8,
            lidar: Lidar::default(),
            view: None,
            commit: true,
            committed: None,
        }
    }
}

impl std::fmt::Debug for Oracle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Oracle")
            .field("min_gain", &self.min_gain)
            .field("two_opt_passes", &self.two_opt_passes)
            .field("commit", &self.commit)
            .finish_non_exhaustive()
    }
}

fn cost_cm(a: Pos, b: Pos, res: f64) -> u64 {
    (a.dist(b) * res * 100.0).round() as u64
}

/// The episode's [`TruthView`], rebuilt when the truth or the lattice changed.
fn ensure_view<'a>(
    slot: &'a mut Option<TruthView>,
    lidar: &Lidar,
    truth: &OccupancyGrid,
    g: &BeliefGraph,
) -> &'a TruthView {
    {
        let (anchor, spacing) = (g.lattice.anchor, g.lattice.spacing);
        let size = (truth.width(), truth.height());
        let stale = slot
            .as_ref()
            .is_none_or(|v| v.anchor != anchor || v.spacing != spacing || v.size != size);
        if stale {
            let graph = LatticeGraph::new(truth, anchor, spacing);
            let mut blank = truth.like(Cell::Unknown);
            let w = truth.width();
            let sees = graph
                .cells()
                .iter()
                .map(|&c| {
                    let seen = lidar.scan(truth, &mut blank, c);
                    let free: Vec<u32> = seen
                        .iter()
                        .filter(|&&p| truth.at(p) == Cell::Free)
                        .map(|p| (p.y as usize * w + p.x as usize) as u32)
                        .collect();
                    for p in seen {
                        blank.set(p, Cell::Unknown);
                    }
                    free
                })
                .collect();
            *slot = Some(TruthView {
                anchor,
                spacing,
                size,
                graph,
                sees,
            });
        }
    }
    slot.as_ref().expect("just built")
}

/// True graph distances (cm) from `from` to every node, and each node's parent towards `from`.
fn shortest_tree(view: &TruthView, from: NodeId, res: f64) -> (Vec<u64>, Vec<u32>) {
    let g = &view.graph;
    dijkstra_all(g.len(), from, |u| {
        let a = g.cells()[u as usize];
        g.neighbours(u)
            .map(move |v| (v, cost_cm(a, g.cells()[v as usize], res)))
            .collect::<Vec<_>>()
    })
}

/// True graph distances (cm) from `from` to every node.
fn distances(view: &TruthView, from: NodeId, res: f64) -> Vec<u64> {
    shortest_tree(view, from, res).0
}

/// Greedy set cover of the unknown free cells (lazy gains); returns the chosen node ids.
fn unknown_free(belief: &OccupancyGrid, truth: &OccupancyGrid) -> Vec<bool> {
    belief
        .cells()
        .iter()
        .zip(truth.cells())
        .map(|(&b, &t)| b == Cell::Unknown && t == Cell::Free)
        .collect()
}

fn gain(view: &TruthView, open: &[bool], v: usize) -> usize {
    view.sees[v].iter().filter(|&&i| open[i as usize]).count()
}

fn cover(view: &TruthView, mut open: Vec<bool>, min_gain: usize) -> Vec<NodeId> {
    let gain = |open: &[bool], v: usize| gain(view, open, v);
    let mut heap: BinaryHeap<(usize, Reverse<NodeId>)> = (0..view.graph.len())
        .map(|v| (gain(&open, v), Reverse(v as NodeId)))
        .filter(|&(g, _)| g >= min_gain)
        .collect();
    let mut chosen = Vec::new();
    while let Some((g, Reverse(v))) = heap.pop() {
        let now = gain(&open, v as usize);
        if now < min_gain {
            continue;
        }
        if now < g {
            heap.push((now, Reverse(v)));
            continue;
        }
        for &i in &view.sees[v as usize] {
            open[i as usize] = false;
        }
        chosen.push(v);
    }
    chosen
}

/// Open tour from `start` through `stops`: nearest neighbour, then 2-opt and or-opt passes. `d(a, b)` is the cost
/// between two entries of `[start] ++ stops` (index 0 = start). Returns stop indices (1-based).
fn tour(k: usize, d: impl Fn(usize, usize) -> u64, passes: usize) -> Vec<usize> {
    let mut left: Vec<usize> = (1..=k).collect();
    let mut order = Vec::with_capacity(k);
    let mut at = 0;
    while !left.is_empty() {
        let (j, _) = left
            .iter()
            .enumerate()
            .min_by_key(|&(_, &s)| (d(at, s), s))
            .expect("non-empty");
        at = left.swap_remove(j);
        order.push(at);
    }
    // 2-opt on the open path 0 -> order[0] -> ... -> order[k-1] (no return).
    let node = |order: &[usize], i: usize| if i == 0 { 0 } else { order[i - 1] };
    for _ in 0..passes {
        let mut improved = false;
        for i in 1..k {
            for j in i + 1..=k {
                // Reverse order[i-1..j]: edges (i-1, i) and (j, j+1) become (i-1, j) and (i, j+1).
                let a = node(&order, i - 1);
                let b = node(&order, i);
                let c = node(&order, j);
                let before =
                    d(a, b).saturating_add(if j < k { d(c, node(&order, j + 1)) } else { 0 });
                let after =
                    d(a, c).saturating_add(if j < k { d(b, node(&order, j + 1)) } else { 0 });
                if after < before {
                    order[i - 1..j].reverse();
                    improved = true;
                }
            }
        }
        // Or-opt: move one stop to its best other position.
        let length = |o: &[usize]| {
            let mut at = 0;
            o.iter()
                .map(|&s| std::mem::replace(&mut at, s))
                .zip(o.iter())
                .map(|(a, &b)| d(a, b))
                .fold(0u64, u64::saturating_add)
        };
        for i in 0..k {
            let before = length(&order);
            let s = order.remove(i);
            let (best, j) = (0..k)
                .map(|j| {
                    let mut o = order.clone();
                    o.insert(j, s);
                    (length(&o), j)
                })
                .min()
                .expect("k > 0");
            order.insert(if best < before { j } else { i }, s);
            improved |= best < before;
        }
        if !improved {
            break;
        }
    }
    order
}

impl Planner for Oracle {
    fn name(&self) -> &str {
        if self.commit {
            "oracle"
        } else {
            "oracle-fresh"
        }
    }
    fn task(&self) -> Task {
        Task::Explore
    }
    fn reset(&mut self) {
        self.committed = None;
    }
    fn plan(&mut self, ctx: &PlanContext) -> Result<Decision, PlanError> {
        let (g, robot) = explore_inputs("oracle", ctx)?;
        let truth = ctx.truth.ok_or_else(|| {
            PlanError::MissingInput("oracle".into(), "the ground truth (simulator only)")
        })?;
        let Some(robot_id) = robot else {
            return Ok(Decision::stop(Status::RobotInObstacle));
        };
        if !g.has_utility() {
            return Ok(Decision::stop(Status::ExplorationComplete));
        }
        if truth.width() != ctx.belief.width() || truth.height() != ctx.belief.height() {
            return Err(PlanError::MissingInput(
                "oracle".into(),
                "a ground truth of the belief's size",
            ));
        }
        let res = ctx.belief.resolution();
        let min_gain = self.min_gain;
        let passes = self.two_opt_passes;
        let committed = self.committed.filter(|_| self.commit);
        let view = ensure_view(&mut self.view, &self.lidar, truth, g);
        let here = g.node(robot_id).cell;
        let Some(start) = view.graph.node_at(here) else {
            return Ok(Decision::stop(Status::RobotInObstacle));
        };
        let open = unknown_free(ctx.belief, truth);
        let keep = committed.filter(|&t| t != start && gain(view, &open, t as usize) >= min_gain);
        let target = match keep {
            Some(t) => t,
            None => {
                let stops = cover(view, open, min_gain);
                if stops.is_empty() {
                    self.committed = None;
                    return Nearest.plan(ctx);
                }
                let from_start = distances(view, start, res);
                let from_stop: Vec<Vec<u64>> =
                    stops.iter().map(|&s| distances(view, s, res)).collect();
                let id = |i: usize| if i == 0 { start } else { stops[i - 1] };
                let d = |a: usize, b: usize| {
                    let row = if a == 0 {
                        &from_start
                    } else {
                        &from_stop[a - 1]
                    };
                    row[id(b) as usize]
                };
                let order = tour(stops.len(), d, passes);
                stops[order[0] - 1]
            }
        };
        self.committed = Some(target);
        let (to_target, parent) = shortest_tree(view, target, res);
        // The move: the belief neighbour with the least edge + true distance to the target.
        let best = g
            .node(robot_id)
            .neighbours()
            .filter_map(|m| {
                let c = g.node(m).cell;
                let v = view.graph.node_at(c)?;
                let rest = to_target[v as usize];
                (rest != u64::MAX).then(|| (cost_cm(here, c, res).saturating_add(rest), m))
            })
            .min();
        let Some((_, next)) = best else {
            return Nearest.plan(ctx);
        };
        // The planned path: robot, the move, then the true shortest path on to the target.
        let mut path = vec![here, g.node(next).cell];
        if let Some(mut v) = view.graph.node_at(g.node(next).cell) {
            for _ in 0..view.graph.len() {
                if v == target || parent[v as usize] == u32::MAX {
                    break;
                }
                v = parent[v as usize];
                path.push(view.graph.cells()[v as usize]);
            }
        }
        Ok(Decision::along(path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_search_improves_the_nearest_neighbour_tour() {
        // Points on a line: start 0 at x=0, stops at x = 3, 1, 2 (indices 1, 2, 3).
        let x = [0i64, 3, 1, 2];
        let d = |a: usize, b: usize| (x[a] - x[b]).unsigned_abs();
        assert_eq!(tour(3, d, 8), vec![2, 3, 1]);
        // Nearest neighbour alone can be worse; 2-opt never is.
        let y = [0i64, 2, -3, 5];
        let dy = |a: usize, b: usize| (y[a] - y[b]).unsigned_abs();
        let t = tour(3, dy, 8);
        let len = |t: &[usize]| {
            let mut at = 0;
            t.iter()
                .map(|&s| {
                    let c = dy(at, s);
                    at = s;
                    c
                })
                .sum::<u64>()
        };
        assert!(len(&t) <= len(&tour(3, dy, 0)));
        // 2-opt alone is stuck at 13 here; moving the stop at -3 to the front gives the optimum.
        assert_eq!(
            (len(&tour(3, dy, 0)), len(&t)),
            (13, 11),
            "-3, 2, 5 is optimal"
        );
    }

    #[test]
    fn completes_explorations_and_needs_the_truth() {
        use crate::plan::make_planner;
        use crate::sim::worlds::{WorldSpec, generate};
        use crate::sim::{Episode, EpisodeConfig, LayoutKind};
        for (i, kind) in LayoutKind::ALL.into_iter().enumerate() {
            let spec = WorldSpec::new(kind, 31 + i as u64)
                .with_size(120, 120)
                .without_goal();
            let mut ep =
                Episode::new(generate(&spec).unwrap(), EpisodeConfig::new(Task::Explore)).unwrap();
            let mut oracle = make_planner("oracle", Task::Explore).unwrap();
            let (out, _) = ep.run(oracle.as_mut()).unwrap();
            assert_eq!(ep.status(), Some(Status::ExplorationComplete), "{kind}");
            assert!(out.explored_rate > 0.99, "{kind}: {}", out.explored_rate);
            // Without the ground truth (a Plan request) it says what it needs.
            let mut ctx = ep.context();
            ctx.truth = None;
            let mut fresh = Oracle::default();
            let e = fresh.plan(&ctx).unwrap_err().to_string();
            assert!(e.contains("ground truth"), "{e}");
        }
    }

    #[test]
    fn the_fresh_oracle_decides_from_the_state_alone() {
        use crate::plan::make_planner;
        use crate::sim::worlds::{WorldSpec, generate};
        use crate::sim::{Episode, EpisodeConfig, LayoutKind};
        let spec = WorldSpec::new(LayoutKind::Room, 7)
            .with_size(120, 120)
            .without_goal();
        let mut ep =
            Episode::new(generate(&spec).unwrap(), EpisodeConfig::new(Task::Explore)).unwrap();
        let mut walker = make_planner("oracle-fresh", Task::Explore).unwrap();
        assert_eq!(walker.name(), "oracle-fresh");
        for step in 0..25 {
            if ep.status().is_some() {
                break;
            }
            let d = walker.plan(&ep.context()).unwrap();
            // A new instance, with no history, takes the same decision in this state.
            let again = Oracle::fresh().plan(&ep.context()).unwrap();
            assert_eq!(d.waypoint, again.waypoint, "step {step}");
            ep.apply(&d).unwrap();
        }
        assert!(ep.steps() > 5, "the walk moved: {} steps", ep.steps());
    }
}
