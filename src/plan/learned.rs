//! The CogniPlan planner: the graph-attention policy (ONNX, [`crate::policy`]) on the
//! prediction-augmented graph observation, with |Z| layout predictions behind it.
//!
//! Each decision: predict |Z| layouts of the belief around the robot (none when |Z| = 0), build
//! the policy observation (spec §5.4, §6; navigation adds the goal, see [`crate::graph::goal`]),
//! and take the most likely valid slot (greedy, as at test time in the paper).
//!
//! **Oscillation guard** (spec §9.3, the reference's test-time "safe mode"): when the last four
//! positions form A-B-A-B, the planner copies the current guidepost path (the shortest path on
//! the prediction-augmented graph to the nearest node with utility; in navigation to the goal) and
//! follows it one node per step. It leaves safe mode when the path is used up or its next node is
//! not an action now (a predicted node, or not a belief neighbour): that step takes the policy's
//! action. An empty guidepost path (the reference crashes there) means no safe mode.
//! Beyond the paper: when safe mode starts and its guidepost path gives no action now (no path
//! on the prediction-augmented graph, or its next node is predicted), the task's classic planner
//! decides the next steps instead of the policy: the next 4 steps in navigation;
//! in exploration nearest frontier until a new cell is observed (at most 64 steps). Exploration
//! also hands over when safe mode has to leave a path that is not used up: leaving it to the
//! policy trapped the cloned policy in an A-B-A-B loop for 900 steps on generated outdoor
//! 1 000 011 (the guidepost led from A to B and then through predicted space, the policy took the
//! robot back to A, and safe mode started again from A). Navigation also enters safe mode
//! when the robot arrives at a cell it has been at before (a shortest route never comes back;
//! longer loops than A-B-A-B trapped the cloned navigation policy on some maps; on the 30
//! validation maps waiting for a third arrival cost 164.8 m on room 900 002), and exploration
//! when 8 decisions in a row observed no new cell (a stall: loops of any length).
//! **Confidence gate** (navigation, beyond the paper): when the policy's most likely slot has a
//! probability below [`NAV_MIN_CONFIDENCE`], the classic planner decides that step; the policy
//! decides where it is sure. On the 90 validation maps the gate cut the maps on which cogniplan's
//! route was longer than A*'s from 40 to 9 (exploration has no gate: `min_confidence` is 0).
//! With predictions (and so the trust region) the gate is [`NAV_TRUSTED_CONFIDENCE`] on the
//! probabilities renormalised over the region's slots.
//! **Trust region** (navigation with predictions, beyond the paper): the policy chooses only
//! among the slots whose best route costs at most `1 +` [`NAV_TRUST_SLACK`] times the classic
//! planner's best route, both priced on the classic planner's risk-weighted edge costs
//! ([`RiskAstar::trust_region`]), and the confidence gate reads its probabilities renormalised
//! over those slots ([`NAV_TRUSTED_CONFIDENCE`]). The cloned policy's sure steps on open maps
//! drift off the straight line a few decimetres at a time; the region leaves it the choice
//! among equally priced routes (which door, which of two equal corridors), where the classic
//! planner's own choice is an arbitrary tie-break. No slot in the region (the best route's first
//! vertex is not a slot) or none sure enough: the classic planner decides the step.
//! `cogniplan:S` sets the slack and `cogniplan:family` takes the route-family region instead
//! ([`RiskAstar::family`]: the first steps of the best routes at risk weights 0 to 4); both
//! measured on validation maps and not the default (models/MODEL_CARD.md).
//! **Navigation's classic planner** (the gate's, the trust region's and safe mode's) is
//! risk-weighted A* ([`RiskAstar`]) on the P(free) of the same |Z| predictions when |Z| > 0,
//! optimistic A* at |Z| = 0 (which has no trust region).
//! With risk-weighted A* behind it, navigation's safe mode does not follow the guidepost at all:
//! it hands the next 4 steps to risk-weighted A* at once. The guidepost is the optimistic shortest
//! path through predicted space, so after `risk+astar` had turned back (a second arrival) it led
//! the robot into the unknown it had just turned away from (validation room 900 017: +33.5 m
//! against `risk+astar` at every gate).

use super::predicted::{self, task_goal};
use super::risk::RiskAstar;
use super::{Decision, PlanContext, PlanError, Planner, StageTimes, Status, Task};
use crate::map::{Cell, Pos};
use crate::policy::PolicyModel;
use crate::predict::Generator;
use crate::predict::post::ProbabilityGrid;
use std::collections::{HashMap, VecDeque};
use std::sync::Arc;

/// The learned planner (see the module docs).
pub struct Learned {
    task: Task,
    policy: Arc<PolicyModel>,
    generator: Option<Arc<Generator>>,
    n_predictions: usize,
    /// Whether the oscillation guard is on (default true).
    pub guard: bool,
    /// The last four distinct positions (A-B-A-B).
    history: VecDeque<Pos>,
    /// Arrivals at each cell this episode (navigation's revisit rule).
    arrivals: HashMap<Pos, u32>,
    /// Unknown cells of the belief at the last `STALL_STEPS + 1` exploration decisions (the
    /// stall guard).
    unknown: VecDeque<usize>,
    safe_path: Vec<Pos>,
    /// The least probability of the policy's best slot for the policy to act; below it the
    /// task's classic planner (safe mode's fallback) decides this step. With a trust region the
    /// probabilities are renormalised over the slots in the region. [`NAV_TRUSTED_CONFIDENCE`]
    /// in navigation with predictions, [`NAV_MIN_CONFIDENCE`] without, 0 in exploration (the
    /// policy always acts).
    pub min_confidence: f32,
    /// Navigation: the trust region of the policy's steps. The policy chooses only among the
    /// slots whose best route costs at most `1 + slack` times risk-weighted A*'s best route
    /// (`None`: no trust region).
    pub trust_slack: Option<f64>,
    /// The classic planner of the task (nearest frontier, optimistic A*): the fallback of safe
    /// mode and of the confidence gate.
    fallback: Box<dyn Planner>,
    /// Navigation with predictions: risk-weighted A* ([`RiskAstar`]) replaces optimistic A* as
    /// the fallback.
    risk: Option<RiskAstar>,
    /// Decisions left to the fallback planner.
    fallback_left: usize,
    /// Exploration: the belief's unknown cells when the fallback took over (it hands back once
    /// fewer are unknown).
    fallback_unknown: Option<usize>,
    times: StageTimes,
}

/// Navigation: decisions handed to the classic planner when safe mode has no guidepost action.
const FALLBACK_STEPS: usize = 4;

/// Exploration: the most decisions handed to the classic planner at once (it hands back as soon
/// as a new cell is observed).
const EXPLORE_FALLBACK_MAX: usize = 64;

/// Navigation: the arrival at one cell that counts as a loop and starts safe mode (the second).
const NAV_ARRIVALS_LIMIT: u32 = 2;

/// Navigation: the confidence gate. When the policy's most likely slot has a probability below
/// this, the classic planner decides the step. Chosen with optimistic A* as that planner on 90
/// validation maps (seeds 900 000–900 029): travel 107.5 m at 0.8, 107.9 at 0.5 and 110.1 without
/// the gate (optimistic A* 108.4). With risk-weighted A* as the classic planner: 105.5 m at 0.8,
/// 105.4 at 0.9 and at 0.95 (`risk+astar` alone 104.6), so it stayed at 0.8.
pub const NAV_MIN_CONFIDENCE: f32 = 0.8;

/// Navigation: the trust region of the policy's steps (with predictions; see the module docs).
/// The policy chooses only among the slots whose best route costs at most `1 + NAV_TRUST_SLACK`
/// times risk-weighted A*'s best route, both priced with risk-weighted A*'s edge costs. At 0 it
/// only chooses among routes that risk-weighted A* prices as equally short. Chosen on 150
/// validation maps (seeds 900 000–900 049 per kind, navec1) when the region could only veto the
/// policy's own best step (taken when it was 0.8 sure, else risk-weighted A*'s): slack 0 was
/// shorter than `risk+astar` on both the 90 maps used before (104.36 against 104.64 m) and 60 fresh
/// ones (96.77 against 96.94); 0.01 and 0.02 were shorter on the first 90 (103.76, 103.96) only
/// through one map (room 900 002, −98.5 m) and longer on the fresh 60 (97.44, 97.75).
pub const NAV_TRUST_SLACK: f64 = 0.0;

/// Navigation with the trust region: the confidence gate on the policy's probabilities
/// renormalised over the slots in the region. The policy takes its most likely slot there when
/// that slot holds at least this share of the region's probability mass; otherwise
/// risk-weighted A* decides the step. Chosen on the same 150 validation maps as
/// [`NAV_TRUST_SLACK`] (slack 0, navec1): 104.14 m on the 90 maps and 96.78 on the 60 fresh ones
/// at 0.5 (and at 0: the same episodes, the gate changed no step there), 104.28 and 96.77 at
/// 0.8; `risk+astar` 104.64 and 96.94, and the earlier rule (the policy's own best slot, taken
/// when it was 0.8 sure and in the region) 104.36 and 96.77. Renormalising lets the policy break
/// the ties among equally priced routes that risk-weighted A* breaks arbitrarily.
pub const NAV_TRUSTED_CONFIDENCE: f32 = 0.5;

/// Exploration decisions in a row that saw no new cell before the stall guard starts safe mode.
const STALL_STEPS: usize = 8;

impl Learned {
    /// A planner for `task` with `n_predictions` = |Z| layouts per decision (0 = none: P_max is
    /// the belief, unknown treated as occupied). |Z| > 0 needs the generator.
    pub fn new(
        task: Task,
        policy: Arc<PolicyModel>,
        generator: Option<Arc<Generator>>,
        n_predictions: usize,
    ) -> Result<Learned, PlanError> {
        if n_predictions > 0 && generator.is_none() {
            return Err(PlanError::MissingInput(
                "cogniplan".into(),
                "the generator model (for |Z| > 0)",
            ));
        }
        let risk = match (&generator, task) {
            (Some(g), Task::Navigate) => Some(RiskAstar::new(g.clone(), n_predictions)),
            _ => None,
        };
        Ok(Learned {
            task,
            policy,
            generator,
            n_predictions,
            guard: true,
            history: VecDeque::with_capacity(4),
            arrivals: HashMap::new(),
            unknown: VecDeque::with_capacity(STALL_STEPS + 1),
            safe_path: Vec::new(),
            min_confidence: match task {
                Task::Explore => 0.0,
                Task::Navigate if risk.is_some() => NAV_TRUSTED_CONFIDENCE,
                Task::Navigate => NAV_MIN_CONFIDENCE,
            },
            trust_slack: match task {
                Task::Explore => None,
                Task::Navigate => Some(NAV_TRUST_SLACK),
            },
            fallback: predicted::classic(task),
            risk,
            fallback_left: 0,
            fallback_unknown: None,
            times: StageTimes::default(),
        })
    }

    /// Navigation with predictions: whether the trust region is the route family
    /// ([`RiskAstar::family`]; `cogniplan:family`). Without predictions there is no region.
    pub fn set_trust_family(&mut self, family: bool) {
        if let Some(r) = &mut self.risk {
            r.family = family;
        }
    }

    /// No new cell observed over the last [`STALL_STEPS`] exploration decisions.
    fn stalled(&self) -> bool {
        let u = &self.unknown;
        u.len() > STALL_STEPS && u.back() >= u.front()
    }

    /// A-B-A-B over the last four positions; in navigation also a second arrival at the same cell
    /// (a longer loop: a shortest route never comes back).
    fn oscillating(&self) -> bool {
        let h = &self.history;
        if self.task == Task::Navigate
            && let Some(here) = h.back()
            && self.arrivals.get(here).copied().unwrap_or(0) >= NAV_ARRIVALS_LIMIT
        {
            return true;
        }
        h.len() == 4 && h[0] == h[2] && h[1] == h[3] && h[0] != h[1]
    }

    /// Safe mode without a guidepost action: the classic planner decides this step and the next
    /// ones (see the module docs). `unknown_now` is the belief's unknown-cell count (exploration
    /// only): the fallback hands back once it drops.
    fn hand_to_fallback(
        &mut self,
        ctx: &PlanContext,
        unknown_now: Option<usize>,
        p_free: Option<&ProbabilityGrid>,
    ) -> Result<Decision, PlanError> {
        self.fallback_left = match self.task {
            Task::Explore => EXPLORE_FALLBACK_MAX,
            Task::Navigate => FALLBACK_STEPS,
        } - 1;
        self.fallback_unknown = unknown_now;
        self.times.safe_steps += 1;
        self.classic(ctx, p_free)
    }

    /// The fallback's decision: risk-weighted A* on `p_free` (predicting itself when `None`)
    /// where it is the fallback, else the classic planner.
    fn classic(
        &mut self,
        ctx: &PlanContext,
        p_free: Option<&ProbabilityGrid>,
    ) -> Result<Decision, PlanError> {
        match (&mut self.risk, p_free) {
            (Some(r), Some(p)) => r.plan_on(ctx, p),
            (Some(r), None) => r.plan(ctx),
            (None, _) => self.fallback.plan(ctx),
        }
    }
}

fn fail(e: impl std::fmt::Display) -> PlanError {
    PlanError::Failed("cogniplan".into(), e.to_string())
}

impl Planner for Learned {
    fn name(&self) -> &str {
        "cogniplan"
    }
    fn task(&self) -> Task {
        self.task
    }
    fn needs_graph(&self) -> bool {
        true
    }
    fn reset(&mut self) {
        self.history.clear();
        self.arrivals.clear();
        self.unknown.clear();
        self.safe_path.clear();
        self.fallback.reset();
        if let Some(r) = &mut self.risk {
            r.reset();
        }
        self.fallback_left = 0;
        self.fallback_unknown = None;
        self.times = StageTimes::default();
    }
    fn stage_times(&self) -> Option<StageTimes> {
        let mut t = self.times;
        if let Some(r) = self.risk.as_ref().and_then(|r| r.stage_times()) {
            // The fallback's searches, and the decisions on which it predicted itself (safe
            // mode's fallback steps; on the gate's steps it reuses this planner's prediction).
            t.decisions += r.decisions;
            t.predict_ms += r.predict_ms;
            t.graph_ms += r.graph_ms;
        }
        Some(t)
    }
    fn plan(&mut self, ctx: &PlanContext) -> Result<Decision, PlanError> {
        let g = ctx
            .graph
            .ok_or_else(|| PlanError::MissingInput("cogniplan".into(), "a belief graph"))?;
        let goal = task_goal(self.task, ctx, "cogniplan")?;
        if goal == Some(ctx.robot) {
            return Ok(Decision::stop(Status::GoalReached));
        }
        if g.node_at(ctx.robot).is_none() {
            return Ok(Decision::stop(Status::RobotInObstacle));
        }
        if self.task == Task::Explore && !g.has_utility() {
            return Ok(Decision::stop(Status::ExplorationComplete));
        }
        // As the classic planners do when every node with utility is behind edges the belief's
        // lost free space cut, as behind a door that shut: the policy would only wander until
        // its stall detector handed over. (A belief that only grows, as in simulation, may
        // hold utility that edges reach only once more is seen: there the policy drives on.)
        if self.task == Task::Explore && g.utility_cut_off(ctx.robot) {
            return Ok(Decision::stop(Status::NoReachableFrontier));
        }
        if self.history.back() != Some(&ctx.robot) {
            if self.history.len() == 4 {
                self.history.pop_front();
            }
            self.history.push_back(ctx.robot);
            *self.arrivals.entry(ctx.robot).or_insert(0) += 1;
        }
        let unknown_now =
            (self.task == Task::Explore).then(|| ctx.sensed_belief().count(Cell::Unknown));
        if let Some(u) = unknown_now {
            if self.unknown.len() == STALL_STEPS + 1 {
                self.unknown.pop_front();
            }
            self.unknown.push_back(u);
        }
        if self.fallback_left > 0 {
            let progressed =
                matches!((self.fallback_unknown, unknown_now), (Some(was), Some(now)) if now < was);
            if !progressed {
                self.fallback_left -= 1;
                self.times.safe_steps += 1;
                return self.classic(ctx, None);
            }
            self.fallback_left = 0;
            self.fallback_unknown = None;
        }
        let (obs, prediction) = predicted::observe(
            g,
            ctx,
            self.generator.as_deref(),
            self.n_predictions,
            goal,
            &mut self.times,
        )
        .map_err(fail)?;
        if obs.valid_slots().next().is_none() {
            return Ok(Decision::stop(match self.task {
                Task::Explore => Status::NoReachableFrontier,
                Task::Navigate => Status::GoalUnreachable,
            }));
        }
        // Safe mode: enter on A-B-A-B, follow the copied guidepost path while it is actionable;
        // when it gives no action at once, the classic planner decides the next few steps.
        let triggered =
            self.guard && self.safe_path.is_empty() && (self.oscillating() || self.stalled());
        if triggered {
            self.unknown.clear(); // a stall counts again from here
        }
        // Navigation with risk-weighted A* behind it skips the guidepost (an optimistic shortest
        // path through predicted space): safe mode hands straight to the classic planner.
        if triggered && !(self.task == Task::Navigate && self.risk.is_some()) {
            self.safe_path = obs
                .guidepost_path
                .iter()
                .skip(1)
                .map(|&k| obs.cells[k])
                .collect();
            self.safe_path.reverse(); // pop() gives the next node
        }
        let actions: Vec<(usize, Pos)> = obs.actions().collect();
        let mut waypoint = None;
        let mut left_path = false;
        if let Some(&next) = self.safe_path.last() {
            if actions.iter().any(|&(_, c)| c == next) {
                self.safe_path.pop();
                self.times.safe_steps += 1;
                waypoint = Some(next);
            } else {
                self.safe_path.clear();
                left_path = true;
            }
        }
        if (triggered || (left_path && self.task == Task::Explore)) && waypoint.is_none() {
            let p = prediction.as_ref().map(|p| &p.p_free);
            return self.hand_to_fallback(ctx, unknown_now, p);
        }
        let waypoint = match waypoint {
            Some(w) => w,
            None => {
                let t = std::time::Instant::now();
                let logp = self.policy.log_probs(&obs).map_err(fail)?;
                self.times.policy_ms += t.elapsed().as_secs_f64() * 1e3;
                self.times.policy_runs += 1;
                let p_free = prediction.as_ref().map(|p| &p.p_free);
                // The slots the policy may take: every action, or those in the trust region.
                let allowed = match (&mut self.risk, p_free, self.trust_slack) {
                    (Some(r), Some(p), Some(slack)) => {
                        let cells: Vec<Pos> = actions.iter().map(|&(_, c)| c).collect();
                        match r.trust_region(ctx, p, &cells, slack)? {
                            Ok(inside) => inside,
                            Err(stop) => return Ok(stop),
                        }
                    }
                    _ => vec![true; actions.len()],
                };
                let choice = actions
                    .iter()
                    .zip(&allowed)
                    .filter(|&(_, &ok)| ok)
                    .map(|(&a, _)| a);
                let mass: f32 = choice.clone().map(|(s, _)| logp[s].exp()).sum();
                // The most likely allowed slot (ties: the smaller slot).
                let best =
                    choice.max_by(|&(a, _), &(b, _)| logp[a].total_cmp(&logp[b]).then(b.cmp(&a)));
                let Some((slot, cell)) = best else {
                    self.times.vetoed_steps += 1;
                    return self.classic(ctx, p_free);
                };
                if logp[slot].exp() < self.min_confidence * mass {
                    self.times.deferred_steps += 1;
                    return self.classic(ctx, p_free);
                }
                self.times.policy_steps += 1;
                cell
            }
        };
        let mut path = vec![ctx.robot, waypoint];
        path.extend(self.safe_path.iter().rev().copied());
        Ok(Decision::along(path))
    }
}
