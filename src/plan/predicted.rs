//! What the prediction-aware planners (`cogniplan`, `inpaint+…`) share: the task's goal and
//! the observation on the prediction-augmented graph behind |Z| fresh layout predictions, timed
//! per stage.

use super::astar::OptimisticAstar;
use super::nearest::Nearest;
use super::{PlanContext, PlanError, Planner, StageTimes, Task};
use crate::graph::BeliefGraph;
use crate::graph::observe::{Observation, ObserveOptions, policy_observation};
use crate::map::Pos;
use crate::predict::Generator;
use crate::predict::post::Prediction;
use std::time::Instant;

/// The task's classic planner (nearest frontier; optimistic A*): the fallback of the
/// prediction-aware planners when the prediction-augmented graph gives no action now.
pub(super) fn classic(task: Task) -> Box<dyn Planner> {
    match task {
        Task::Explore => Box::new(Nearest),
        Task::Navigate => Box::new(OptimisticAstar::default()),
    }
}

/// The goal of a navigation context (an error naming `planner` when it has none); `None` in
/// exploration.
pub(super) fn task_goal(
    task: Task,
    ctx: &PlanContext,
    planner: &str,
) -> Result<Option<Pos>, PlanError> {
    match task {
        Task::Explore => Ok(None),
        Task::Navigate => ctx
            .goal
            .map(Some)
            .ok_or_else(|| PlanError::MissingInput(planner.into(), "a goal")),
    }
}

/// Predicts `n` layouts of the belief around the robot (none when `n` is 0 or there is no
/// generator) and builds the unpadded policy observation on the prediction-augmented graph; adds
/// the time of each stage to `times`. Returns the prediction too (the navigation fallback reads
/// its P(free)).
pub(super) fn observe(
    g: &BeliefGraph,
    ctx: &PlanContext,
    generator: Option<&Generator>,
    n: usize,
    goal: Option<Pos>,
    times: &mut StageTimes,
) -> Result<(Observation, Option<Prediction>), String> {
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let prediction = match generator {
        Some(gen_) if n > 0 => Some(
            gen_.predict_any(ctx.sensed_belief(), ctx.robot, n)
                .map_err(|e| e.to_string())?,
        ),
        _ => None,
    };
    times.predict_ms += ms(t);
    let t = Instant::now();
    let opts = ObserveOptions { max_nodes: 0, goal };
    let obs = policy_observation(g, ctx.robot, prediction.as_ref(), ctx.belief, opts)
        .map_err(|e| e.to_string())?;
    times.graph_ms += ms(t);
    times.decisions += 1;
    Ok((obs, prediction))
}
