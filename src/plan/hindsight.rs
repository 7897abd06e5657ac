//! Hindsight A* over the layouts (`hindsight+astar`, navigation, beyond the paper): the first step
//! that is best on average over the |Z| predicted layouts, each layout routed on its own.
//!
//! `risk+astar` ([`crate::plan::risk`]) prices one route on the mean risk of the layouts, so it
//! looks for the route that is good on average. Here each layout `z` is a possible world: an
//! edge costs `l * (1 + RISK_WEIGHT * r_z)`, where `r_z` is the share of the edge's unknown
//! cells that layout `z` calls occupied (0.5 for unknown cells outside the predicted window),
//! and a Dijkstra from the goal gives the cost to go `D_z(v)` in that world. The step is the
//! robot's neighbour `v` (reachable in known free space) with the least
//! `c(robot, v) + mean_z D_z(v)`: the step after which, in the mean over the layouts, the best
//! route would be shortest if the robot then learnt which layout is true (hindsight
//! optimisation). When the layouts disagree about which door is open, it prefers the step that
//! keeps the good routes of most layouts close. Ties go to the smaller vertex id.

use super::astar::{nav_graph, nav_precheck};
use super::risk::RISK_WEIGHT;
use super::{Decision, PlanContext, PlanError, Planner, StageTimes, Status, Task};
use crate::graph::belief::edge_cost_cm;
use crate::graph::nav::{NavGraph, VertexId};
use crate::map::los::walk_between;
use crate::map::{Cell, OccupancyGrid};
use crate::predict::Generator;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::Arc;
use std::time::Instant;

/// The hindsight planner (see the module docs).
pub struct HindsightAstar {
    generator: Arc<Generator>,
    n_predictions: usize,
    graph: Option<NavGraph>,
    times: StageTimes,
}

impl HindsightAstar {
    pub fn new(generator: Arc<Generator>, n_predictions: usize) -> HindsightAstar {
        HindsightAstar {
            generator,
            n_predictions: n_predictions.max(1),
            graph: None,
            times: StageTimes::default(),
        }
    }
}

/// The cost (centimetres) of edge `a`-`b` in the world of `layout`; `None` when a cell the belief
/// knows to be occupied (or a cell outside the grid) blocks it.
fn layout_cost(
    belief: &OccupancyGrid,
    layout: &OccupancyGrid,
    g: &NavGraph,
    u: VertexId,
    v: VertexId,
) -> Option<u64> {
    let (a, b) = (g.cell(u), g.cell(v));
    let (mut risk, mut cells) = (0.0f64, 0usize);
    let clear = walk_between(a, b, |c| {
        cells += 1;
        match belief.get(c) {
            Some(Cell::Free) => true,
            Some(Cell::Unknown) => {
                risk += match layout.get(c) {
                    Some(Cell::Free) => 0.0,
                    Some(Cell::Occupied) => 1.0,
                    _ => 0.5,
                };
                true
            }
            _ => false,
        }
    });
    if !clear {
        return None;
    }
    let len = edge_cost_cm(a, b, belief.resolution());
    Some((len as f64 * (1.0 + RISK_WEIGHT * risk / cells.max(1) as f64)).ceil() as u64)
}

/// Dijkstra from the goal: the cost to go of every vertex in the world of `layout` (`u64::MAX`:
/// no route).
fn cost_to_go(g: &NavGraph, belief: &OccupancyGrid, layout: &OccupancyGrid) -> Vec<u64> {
    let mut dist = vec![u64::MAX; g.len()];
    let goal = g.goal_id();
    dist[goal as usize] = 0;
    let mut heap = BinaryHeap::new();
    heap.push(Reverse((0u64, goal)));
    while let Some(Reverse((d, u))) = heap.pop() {
        if d > dist[u as usize] {
            continue;
        }
        for &v in g.neighbours(u) {
            if let Some(c) = layout_cost(belief, layout, g, u, v) {
                let nd = d.saturating_add(c);
                if nd < dist[v as usize] {
                    dist[v as usize] = nd;
                    heap.push(Reverse((nd, v)));
                }
            }
        }
    }
    dist
}

/// The mean cost to go over the layouts at each vertex (`f64::INFINITY` where some layout has
/// no route).
fn mean_cost_to_go(g: &NavGraph, belief: &OccupancyGrid, layouts: &[OccupancyGrid]) -> Vec<f64> {
    let mut mean = vec![0.0f64; g.len()];
    for layout in layouts {
        for (m, d) in mean.iter_mut().zip(cost_to_go(g, belief, layout)) {
            *m += if d == u64::MAX {
                f64::INFINITY
            } else {
                d as f64
            };
        }
    }
    let n = layouts.len().max(1) as f64;
    mean.iter_mut().for_each(|m| *m /= n);
    mean
}

/// The step from `robot` with the least step cost + mean cost to go, then the same greedy
/// descent on to the goal (the path shown with the decision).
fn descend(
    g: &NavGraph,
    belief: &OccupancyGrid,
    robot: VertexId,
    mean: &[f64],
) -> Option<Vec<VertexId>> {
    let best_step = |u: VertexId, first: bool| {
        g.neighbours(u)
            .iter()
            .filter_map(|&v| {
                let c = if first {
                    g.cost(belief, robot, u, v)
                } else {
                    g.cost(belief, u32::MAX, u, v)
                }?;
                let score = c as f64 + mean[v as usize];
                score.is_finite().then_some((score, v))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
    };
    let (_, first) = best_step(robot, true)?;
    let mut path = vec![robot, first];
    let mut here = first;
    while here != g.goal_id() && path.len() <= g.len() {
        match best_step(here, false) {
            Some((_, v)) if mean[v as usize] < mean[here as usize] => {
                path.push(v);
                here = v;
            }
            _ => break,
        }
    }
    Some(path)
}

impl Planner for HindsightAstar {
    fn name(&self) -> &str {
        "hindsight+astar"
    }
    fn task(&self) -> Task {
        Task::Navigate
    }
    fn reset(&mut self) {
        self.times = StageTimes::default();
    }
    fn stage_times(&self) -> Option<StageTimes> {
        Some(self.times)
    }
    fn plan(&mut self, ctx: &PlanContext) -> Result<Decision, PlanError> {
        let g = nav_graph(&mut self.graph, "hindsight+astar", ctx)?;
        let robot = match nav_precheck(g, ctx) {
            Ok(r) => r,
            Err(stop) => return Ok(stop),
        };
        let t = Instant::now();
        let prediction = self
            .generator
            .predict_any(ctx.belief, ctx.robot, self.n_predictions)
            .map_err(|e| PlanError::Failed("hindsight+astar".into(), e.to_string()))?;
        self.times.predict_ms += t.elapsed().as_secs_f64() * 1e3;
        self.times.decisions += 1;
        let t = Instant::now();
        let g = nav_graph(&mut self.graph, "hindsight+astar", ctx)?;
        let mean = mean_cost_to_go(g, ctx.belief, &prediction.layouts);
        let path = descend(g, ctx.belief, robot, &mean);
        self.times.graph_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok(match path {
            Some(path) => Decision::along(path.into_iter().map(|v| g.cell(v)).collect()),
            None => Decision::stop(Status::GoalUnreachable),
        })
    }
}
