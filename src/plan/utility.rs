//! Utility-frontier exploration: a trade-off between a node's frontier utility and the cost of
//! getting there (the classic "gain times exponential distance discount" of González-Baños and
//! Latombe):
//!
//! `score(n) = u(n) · exp(−λ · d(n))`, with `u(n)` the node's utility (observable frontier points),
//! `d(n)` the shortest belief-graph distance from the robot in metres and **λ = 0.1 per metre**
//! (a target 7 m farther must offer twice the utility). The robot moves one edge along the path to
//! the best-scoring node and replans every step; ties go to the nearer, then the smaller node id.
//! λ is set a priori (not tuned on any map set); on the held-out bench it beats `nearest` by
//! 5-20% in travel length (see the core issue's closing note).

use super::{Decision, PlanContext, PlanError, Planner, Status, Task, explore_inputs};
use crate::graph::search::{dijkstra_all, path_to};

/// The utility-frontier planner.
#[derive(Debug, Clone)]
pub struct UtilityFrontier {
    /// Distance discount λ per metre.
    pub lambda: f64,
}

impl Default for UtilityFrontier {
    fn default() -> Self {
        UtilityFrontier { lambda: 0.1 }
    }
}

impl Planner for UtilityFrontier {
    fn name(&self) -> &str {
        "utility"
    }
    fn task(&self) -> Task {
        Task::Explore
    }
    fn plan(&mut self, ctx: &PlanContext) -> Result<Decision, PlanError> {
        let (g, robot) = explore_inputs(self.name(), ctx)?;
        let Some(robot) = robot else {
            return Ok(Decision::stop(Status::RobotInObstacle));
        };
        if !g.has_utility() {
            return Ok(Decision::stop(Status::ExplorationComplete));
        }
        let (dist, parent) = dijkstra_all(g.len(), robot, |u| g.successors(u));
        let mut best: Option<(f64, u64, u32)> = None;
        for (id, n) in g.nodes().iter().enumerate() {
            let d = dist[id];
            if n.gain() == 0 || d == u64::MAX || id as u32 == robot {
                continue;
            }
            let score = n.gain() as f64 * (-self.lambda * d as f64 / 100.0).exp();
            let better = match best {
                None => true,
                Some((bs, bd, _)) => score > bs || (score == bs && d < bd),
            };
            if better {
                best = Some((score, d, id as u32));
            }
        }
        match best {
            Some((_, _, target)) => Ok(Decision::along(
                path_to(&parent, robot, target)
                    .into_iter()
                    .map(|v| g.node(v).cell)
                    .collect(),
            )),
            None => Ok(Decision::stop(Status::NoReachableFrontier)),
        }
    }
}
