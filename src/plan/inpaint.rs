//! Prediction-aware classic baselines (the paper's ablations): follow the shortest path on the
//! prediction-augmented graph (spec §5.4), replanned every step.
//!
//! * `inpaint+nearest` (exploration): towards the nearest node with utility by distance on the
//!   prediction-augmented graph (the guidepost path of spec §6.1), so the path may cut through
//!   predicted free space.
//! * `inpaint+astar` (navigation): the shortest path to the goal on the prediction-augmented graph.
//!
//! The move is the path's next node when it is an action now (a belief neighbour, or the goal);
//! otherwise (the path starts through a predicted node) the plain planner (`nearest`, optimistic
//! A*) decides this step.

use super::predicted::{self, task_goal};
use super::{Decision, PlanContext, PlanError, Planner, StageTimes, Status, Task};
use crate::predict::Generator;
use std::sync::Arc;

/// A guidepost follower over |Z| layout predictions (see the module docs).
pub struct InpaintFollower {
    task: Task,
    generator: Arc<Generator>,
    n_predictions: usize,
    fallback: Box<dyn Planner>,
    /// Steps decided by the plain planner so far.
    pub fallback_steps: usize,
    times: StageTimes,
}

impl InpaintFollower {
    pub fn new(task: Task, generator: Arc<Generator>, n_predictions: usize) -> InpaintFollower {
        InpaintFollower {
            task,
            generator,
            n_predictions: n_predictions.max(1),
            fallback: predicted::classic(task),
            fallback_steps: 0,
            times: StageTimes::default(),
        }
    }
}

impl Planner for InpaintFollower {
    fn name(&self) -> &str {
        match self.task {
            Task::Explore => "inpaint+nearest",
            Task::Navigate => "inpaint+astar",
        }
    }
    fn task(&self) -> Task {
        self.task
    }
    fn reset(&mut self) {
        self.fallback.reset();
        self.fallback_steps = 0;
        self.times = StageTimes::default();
    }
    fn stage_times(&self) -> Option<StageTimes> {
        Some(self.times)
    }
    fn plan(&mut self, ctx: &PlanContext) -> Result<Decision, PlanError> {
        let name = self.name().to_string();
        let fail = |e: String| PlanError::Failed(name.clone(), e);
        let Some(g) = ctx.graph else {
            return self.fallback.plan(ctx);
        };
        let goal = task_goal(self.task, ctx, &name)?;
        if goal == Some(ctx.robot) {
            return Ok(Decision::stop(Status::GoalReached));
        }
        if g.node_at(ctx.robot).is_none() || (self.task == Task::Explore && !g.has_utility()) {
            return self.fallback.plan(ctx);
        }
        let (obs, _) = predicted::observe(
            g,
            ctx,
            Some(&self.generator),
            self.n_predictions,
            goal,
            &mut self.times,
        )
        .map_err(fail)?;
        let next = obs.guidepost_path.get(1).copied();
        let slot = obs
            .valid_slots()
            .find(|&s| Some(obs.current_edge[s]) == next);
        match slot.and_then(|s| obs.slot_cell(s)) {
            Some(w) => {
                let mut path = vec![ctx.robot, w];
                path.extend(obs.guidepost_path.iter().skip(2).map(|&k| obs.cells[k]));
                Ok(Decision::along(path))
            }
            None => {
                self.fallback_steps += 1;
                self.fallback.plan(ctx)
            }
        }
    }
}
