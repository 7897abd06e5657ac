//! What the prediction-aware planners (`cogniplan`, `inpaint+…`) share: the task's goal and
//! the observation on the prediction-augmented graph behind |Z| fresh layout predictions, timed
//! per stage.

use super::astar::OptimisticAstar;
use super::nearest::Nearest;
use super::{PlanContext, PlanError, Planner, StageTimes, Task};
use crate::graph::BeliefGraph;
use crate::graph::observe::{Observation, ObserveOptions, policy_observation};
use crate::map::{Cell, Pos};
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
        Some(gen_) if n > 0 => {
            let mut p = gen_
                .predict_any(ctx.sensed_belief(), ctx.robot, n)
                .map_err(|e| e.to_string())?;
            if ctx.sensed.is_some() {
                grow_known(&mut p, ctx.belief);
            }
            Some(p)
        }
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

/// Lays the known obstacles of `grown` (the belief grown by the robot's radius) over a
/// prediction of the belief as sensed: the layouts, P_max and P(free) copy the sensed belief's
/// known cells, so without this the prediction-augmented graph would cross the gaps in known
/// space the robot does not fit through. Predicted walls are not grown.
fn grow_known(p: &mut Prediction, grown: &crate::map::OccupancyGrid) {
    let walls = grown.cells();
    for g in p.layouts.iter_mut().chain(std::iter::once(&mut p.max)) {
        if g.cells().len() == walls.len() {
            for (c, &w) in g.cells_mut().iter_mut().zip(walls) {
                if w == Cell::Occupied {
                    *c = Cell::Occupied;
                }
            }
        }
    }
    if p.p_free.data.len() == walls.len() {
        for (v, &w) in p.p_free.data.iter_mut().zip(walls) {
            if w == Cell::Occupied {
                *v = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::OccupancyGrid;
    use crate::map::distance::inflate;
    use crate::map::frontier::Rect;
    use crate::predict::post::ProbabilityGrid;

    /// The grown belief's walls are laid over every layout, P_max and P(free); the other cells
    /// keep the prediction's values.
    #[test]
    fn grown_known_walls_reach_the_prediction() {
        let (w, h) = (12, 8);
        let mut sensed = OccupancyGrid::filled(w, h, 0.4, [0.0, 0.0], Cell::Unknown).unwrap();
        for y in 0..h as i32 {
            sensed.set(Pos::new(3, y), Cell::Occupied);
            sensed.set(Pos::new(2, y), Cell::Free);
        }
        let grown = inflate(&sensed, 1.5, &[]);
        let free = sensed.like(Cell::Free);
        let mut p = Prediction {
            layouts: vec![free.clone(), free.clone()],
            p_free: ProbabilityGrid {
                width: w,
                height: h,
                resolution: 0.4,
                origin: [0.0, 0.0],
                data: vec![0.75; w * h],
            },
            max: free,
            window: Rect {
                x0: 0,
                y0: 0,
                x1: w as i32,
                y1: h as i32,
            },
        };
        grow_known(&mut p, &grown);
        for (i, &c) in grown.cells().iter().enumerate() {
            let wall = c == Cell::Occupied;
            for g in p.layouts.iter().chain([&p.max]) {
                let want = if wall { Cell::Occupied } else { Cell::Free };
                assert_eq!(g.cells()[i], want, "cell {i}");
            }
            assert_eq!(p.p_free.data[i], if wall { 0.0 } else { 0.75 }, "cell {i}");
        }
        // The growth covered the sensed free column and the unknown one beyond the wall.
        assert_eq!(p.max.at(Pos::new(2, 0)), Cell::Occupied);
        assert_eq!(p.max.at(Pos::new(4, 0)), Cell::Occupied);
        assert_eq!(p.max.at(Pos::new(5, 0)), Cell::Free);
    }
}
