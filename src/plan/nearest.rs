//! Nearest-frontier exploration: move along the shortest belief-graph path to the nearest node
//! (by graph distance) with utility > 0; replanned every step. Ties: smaller node id.

use super::{Decision, PlanContext, PlanError, Planner, Status, Task, explore_inputs};
use crate::graph::guidepost::nearest_target;

/// The nearest-frontier planner.
#[derive(Debug, Default, Clone)]
pub struct Nearest;

impl Planner for Nearest {
    fn name(&self) -> &str {
        "nearest"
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
        match nearest_target(
            g.len(),
            robot,
            |u| g.successors(u),
            |v| g.node(v).gain() > 0,
        ) {
            Some((path, _)) => Ok(Decision::along(
                path.into_iter().map(|v| g.node(v).cell).collect(),
            )),
            None => Ok(Decision::stop(Status::NoReachableFrontier)),
        }
    }
}
