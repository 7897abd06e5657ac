//! The privileged trust-region oracle (`region-oracle`, navigation, simulator only): how much
//! the choice `cogniplan` leaves its policy is worth when the ground truth is known.
//!
//! Each decision sees what `cogniplan` sees (|Z| layout predictions, the policy observation's
//! actions, the trust region of risk-weighted A* at a slack) and then, instead of asking the
//! policy, takes the region's action with the least step length plus true distance on to the
//! goal (8-connected on the ground truth). Ties and an empty region go to risk-weighted A*, as
//! in `cogniplan`; so do the next 4 decisions after the robot arrives at a cell a second time
//! (as `cogniplan`'s navigation safe mode). The choice is greedy, one step at a time, so it is
//! not a bound: at slack 0 it can be longer than risk-weighted A*. It reads the ground truth, so
//! it only runs in the simulator (`bench`, `explore`); it measures headroom, it is not a planner
//! to deploy. `region-oracle:S` sets the slack to `S` (default
//! [`crate::plan::learned::NAV_TRUST_SLACK`]; slack 0 is exactly the choice `cogniplan` has), as
//! `cogniplan:S` sets the policy's. `region-oracle:family` takes the route-family region
//! ([`RiskAstar::family`]: the first steps of the routes best at any of a few risk weights), as
//! `cogniplan:family` does for the policy.

use super::learned::NAV_TRUST_SLACK;
use super::predicted::{self, task_goal};
use super::risk::RiskAstar;
use super::{Decision, PlanContext, PlanError, Planner, StageTimes, Status, Task};
use crate::map::{Cell, OccupancyGrid, Pos};
use crate::predict::Generator;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashSet};
use std::sync::Arc;

/// Decisions handed to risk-weighted A* when the robot arrives at a cell a second time (a greedy
/// choice on the true distance inside a region that moves with the belief can cycle).
const LOOP_FALLBACK_STEPS: usize = 4;

/// The trust-region oracle (see the module docs).
pub struct RegionOracle {
    name: String,
    generator: Arc<Generator>,
    n_predictions: usize,
    slack: f64,
    risk: RiskAstar,
    /// Cells the robot has been at this episode, and the decisions left to risk-weighted A* after
    /// a second arrival at one (the loop guard, as `cogniplan`'s navigation safe mode).
    visited: HashSet<Pos>,
    fallback_left: usize,
    /// The true 8-connected distance (thousandths of a cell) to the goal, for the goal it was computed for.
    to_goal: Option<(Pos, Vec<u32>)>,
    times: StageTimes,
}

impl RegionOracle {
    /// `slack`: `None` for [`NAV_TRUST_SLACK`] (the registry checks that a named one is finite and
    /// at least 0).
    pub fn new(
        name: &str,
        generator: Arc<Generator>,
        n_predictions: usize,
        slack: Option<f64>,
    ) -> RegionOracle {
        let slack = slack.unwrap_or(NAV_TRUST_SLACK);
        let n_predictions = n_predictions.max(1);
        RegionOracle {
            name: name.to_string(),
            risk: RiskAstar::new(generator.clone(), n_predictions),
            generator,
            n_predictions,
            slack,
            visited: HashSet::new(),
            fallback_left: 0,
            to_goal: None,
            times: StageTimes::default(),
        }
    }

    /// Whether the trust region is the route family ([`RiskAstar::family`]; `region-oracle:family`).
    pub fn set_family(&mut self, family: bool) {
        self.risk.family = family;
    }
}

/// The 8-connected distance field to `goal` through the truth's free cells, in thousandths of a
/// cell (straight steps 1000, diagonal 1414; a diagonal step needs both side cells free);
/// `u32::MAX` where unreachable.
fn distance_field(truth: &OccupancyGrid, goal: Pos) -> Vec<u32> {
    let free = |p: Pos| truth.get(p) == Some(Cell::Free);
    let mut dist = vec![u32::MAX; truth.width() * truth.height()];
    if !free(goal) {
        return dist;
    }
    let mut heap = BinaryHeap::new();
    dist[truth.index(goal)] = 0;
    heap.push(Reverse((0u32, goal.x, goal.y)));
    while let Some(Reverse((d, x, y))) = heap.pop() {
        let p = Pos::new(x, y);
        if d > dist[truth.index(p)] {
            continue;
        }
        for dy in -1..=1 {
            for dx in -1..=1 {
                if dx == 0 && dy == 0 {
                    continue;
                }
                let n = Pos::new(x + dx, y + dy);
                let diagonal = dx != 0 && dy != 0;
                if !free(n)
                    || (diagonal && !(free(Pos::new(x + dx, y)) && free(Pos::new(x, y + dy))))
                {
                    continue;
                }
                let nd = d + if diagonal { 1414 } else { 1000 };
                let i = truth.index(n);
                if nd < dist[i] {
                    dist[i] = nd;
                    heap.push(Reverse((nd, n.x, n.y)));
                }
            }
        }
    }
    dist
}

impl Planner for RegionOracle {
    fn name(&self) -> &str {
        &self.name
    }
    fn task(&self) -> Task {
        Task::Navigate
    }
    fn needs_graph(&self) -> bool {
        true
    }
    fn reset(&mut self) {
        self.times = StageTimes::default();
        self.risk.reset();
        self.visited.clear();
        self.fallback_left = 0;
    }
    fn stage_times(&self) -> Option<StageTimes> {
        Some(self.times)
    }
    fn plan(&mut self, ctx: &PlanContext) -> Result<Decision, PlanError> {
        let name = self.name.clone();
        let fail = |e: String| PlanError::Failed(name.clone(), e);
        let truth = ctx.truth.ok_or_else(|| {
            PlanError::MissingInput(self.name.clone(), "the ground truth (simulator only)")
        })?;
        if truth.width() != ctx.belief.width() || truth.height() != ctx.belief.height() {
            return Err(PlanError::MissingInput(
                self.name.clone(),
                "a ground truth of the belief's size",
            ));
        }
        let g = ctx
            .graph
            .ok_or_else(|| PlanError::MissingInput(self.name.clone(), "a belief graph"))?;
        let Some(goal) = task_goal(Task::Navigate, ctx, &self.name)? else {
            return Err(PlanError::MissingInput(self.name.clone(), "a goal"));
        };
        if goal == ctx.robot {
            return Ok(Decision::stop(Status::GoalReached));
        }
        if g.node_at(ctx.robot).is_none() {
            return Ok(Decision::stop(Status::RobotInObstacle));
        }
        if self.to_goal.as_ref().map(|(p, _)| *p) != Some(goal) {
            self.to_goal = Some((goal, distance_field(truth, goal)));
        }
        if !self.visited.insert(ctx.robot) && self.fallback_left == 0 {
            self.fallback_left = LOOP_FALLBACK_STEPS;
        }
        let (obs, prediction) = predicted::observe(
            g,
            ctx,
            Some(&self.generator),
            self.n_predictions,
            Some(goal),
            &mut self.times,
        )
        .map_err(fail)?;
        let prediction = prediction.ok_or_else(|| fail("no prediction".into()))?;
        if self.fallback_left > 0 {
            self.fallback_left -= 1;
            self.times.safe_steps += 1;
            return self.risk.plan_on(ctx, &prediction.p_free);
        }
        let cells: Vec<Pos> = obs.actions().map(|(_, c)| c).collect();
        if cells.is_empty() {
            return Ok(Decision::stop(Status::GoalUnreachable));
        }
        let inside = match self
            .risk
            .trust_region(ctx, &prediction.p_free, &cells, self.slack)?
        {
            Ok(inside) => inside,
            Err(stop) => return Ok(stop),
        };
        let field = self.to_goal.as_ref().map(|(_, f)| f);
        let res = truth.resolution();
        let true_cost = |c: Pos| -> Option<f64> {
            let d = *field?.get(truth.index(c))?;
            (d != u32::MAX).then(|| (ctx.robot.dist(c) + f64::from(d) / 1000.0) * res)
        };
        let priced: Vec<(Pos, f64)> = cells
            .iter()
            .zip(&inside)
            .filter(|&(_, &ok)| ok)
            .filter_map(|(&c, _)| true_cost(c).map(|v| (c, v)))
            .collect();
        let best = priced.iter().map(|&(_, v)| v).fold(f64::INFINITY, f64::min);
        let winners: Vec<Pos> = priced
            .iter()
            .filter(|&&(_, v)| v <= best + 1e-9)
            .map(|&(c, _)| c)
            .collect();
        // Risk-weighted A*'s own step, when it is one of the best (or there is none).
        let classic = self.risk.plan_on(ctx, &prediction.p_free)?;
        let take = match (classic.waypoint, winners.first()) {
            (Some(w), Some(_)) if winners.contains(&w) => None,
            (_, None) => None,
            (_, Some(&t)) => Some(t),
        };
        let Some(take) = take else {
            self.times.deferred_steps += 1;
            return Ok(classic);
        };
        self.times.policy_steps += 1;
        Ok(Decision::along(vec![ctx.robot, take]))
    }
}
