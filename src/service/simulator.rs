//! Simulator sessions: one exploration or navigation episode per session, driven by slot,
//! waypoint or planner (built-in or model-backed) actions, with the spec §8 rewards and the spec §6 graph
//! observations (policy, and the privileged critic on request). Navigation observations are the
//! exploration ones plus the goal (`graph::goal`): 9 features per node, and the goal is an action
//! as soon as the robot can move there.
//!
//! Rewards: exploration `−5·d/78.4 + N_obs/62` (+20 on the step that ends the episode), with the
//! previous frontier set taken at reset (the reference's "first step never earns frontier reward"
//! quirk is not reproduced); navigation `−0.5 + (D(cur) − D(next))/64` (+20 at the goal), with `D`
//! the 4-connected geodesic distance to the goal on the ground truth, in cells.
//!
//! Navigation labels for training, on request: each slot's privileged cost-to-go, `cogniplan`'s
//! trust region, and rollout costs (the travel of a slot and then a planner to the goal, on copies
//! of the episode, so the session does not move).

use super::ServiceError;
use super::api::*;
use super::request::{self, RequestLimits};
use crate::graph::K_SLOTS;
use crate::graph::observe::{
    LatticeGraph, MAX_NODES, Observation, ObserveOptions, critic_observation, policy_observation,
};
use crate::graph::search::dijkstra_all;
use crate::map::morph::{Mask, bfs_distance};
use crate::map::{Cell, OccupancyGrid, Pos};
use crate::plan::learned::NAV_TRUST_SLACK;
use crate::plan::registry::{Models, build_planner, model_planner};
use crate::plan::risk::RiskAstar;
use crate::plan::{PlanContext, Planner, Status, Task};
use crate::predict::post::{Prediction, ProbabilityGrid};
use crate::sim::load::{LoadOptions, MapRef, pick_goal, pick_start, world_from_ref};
use crate::sim::worlds::WorldSpec;
use crate::sim::{Episode, EpisodeConfig, LayoutKind, World};
use std::collections::hash_map::Entry;
use std::collections::{HashMap, HashSet};

/// The most label planners one session keeps (a new name beyond them starts the set afresh).
const LABEL_PLANNERS_MAX: usize = 4;

/// One simulated episode.
pub struct SimSession {
    episode: Episode,
    n_predictions: usize,
    planner: Option<(String, Box<dyn Planner>)>,
    /// The planners behind Observe's `label`, by name, kept apart from the stepping planner's
    /// state; each keeps its own over the episode, so a label and an actor can both be asked for
    /// at every step.
    label_planners: HashMap<String, Box<dyn Planner>>,
    /// `risk+astar` as a label on the session's own prediction (see `risk_label`).
    label_risk: Option<RiskAstar>,
    reward: f64,
    frontiers: HashSet<Pos>,
    goal_dist: Option<Vec<u32>>,
    truth_graph: Option<LatticeGraph>,
    /// The prediction of the current step (step number, prediction).
    prediction: Option<(usize, Prediction)>,
    /// Node rows of the observation tensors.
    max_nodes: usize,
}

/// The largest observation a session may ask for (rows of a max_nodes² edge mask).
pub const MAX_NODES_LIMIT: u32 = 4096;

fn pos(c: CellIndex) -> Pos {
    Pos::new(c.x, c.y)
}

fn cell(p: Pos) -> CellIndex {
    CellIndex { x: p.x, y: p.y }
}

fn sim_err(field: &str, e: impl std::fmt::Display) -> ServiceError {
    ServiceError::invalid(field, e.to_string())
}

impl SimSession {
    /// Starts an episode.
    pub fn reset(req: &ResetRequest, limits: &RequestLimits) -> Result<SimSession, ServiceError> {
        let task = Task::from(req.task);
        if task == Task::Explore && req.goal.is_some() {
            return Err(ServiceError::invalid(
                "goal",
                "an exploration episode takes no goal: reset with task navigate to drive to it",
            ));
        }
        let n_predictions = request::n_predictions(req.n_predictions, limits)?;
        let max_nodes = match req.max_nodes {
            0 => MAX_NODES,
            n if n > MAX_NODES_LIMIT => {
                return Err(ServiceError::invalid(
                    "max_nodes",
                    format!("{n} is more than {MAX_NODES_LIMIT}"),
                ));
            }
            n => n as usize,
        };
        let world = match (&req.map, req.map_kind.trim()) {
            (Some(_), k) if !k.is_empty() => {
                return Err(ServiceError::invalid(
                    "map_kind",
                    "give either map_kind or map, not both",
                ));
            }
            (Some(g), _) => uploaded_world(g, req, task, limits)?,
            (None, "") => {
                return Err(ServiceError::invalid(
                    "map_kind",
                    "give a generated map kind (room, tunnel, outdoor) or upload a map",
                ));
            }
            (None, k) => {
                let kind = LayoutKind::parse(k).ok_or_else(|| {
                    ServiceError::invalid(
                        "map_kind",
                        format!("'{k}' is not room, tunnel or outdoor"),
                    )
                })?;
                let mut spec = WorldSpec::new(kind, req.seed);
                if task == Task::Explore {
                    spec = spec.without_goal();
                }
                let opts = LoadOptions {
                    start: req.start.map(pos),
                    goal: req.goal.map(pos),
                    seed: req.seed,
                    need_goal: task == Task::Navigate,
                    ..LoadOptions::default()
                };
                world_from_ref(&MapRef::Generated(spec), &opts)
                    .map_err(|e| sim_err("map_kind", e))?
            }
        };
        let mut cfg = EpisodeConfig::new(task);
        if req.max_steps > 0 {
            cfg.max_steps = Some(req.max_steps as usize);
        }
        let goal_dist = match (task, world.goal) {
            (Task::Navigate, Some(g)) => {
                let free = Mask::from_fn(world.grid.width(), world.grid.height(), |p| {
                    world.grid.at(p) == Cell::Free
                });
                Some(bfs_distance(&free, g))
            }
            _ => None,
        };
        if let (Some(d), Some(g)) = (&goal_dist, world.goal) {
            let s = world.start;
            if world.grid.contains(s) && d[world.grid.index(s)] == u32::MAX {
                return Err(ServiceError::invalid(
                    "goal",
                    format!(
                        "goal ({}, {}) cannot be reached from the start ({}, {}) through free cells",
                        g.x, g.y, s.x, s.y
                    ),
                ));
            }
        }
        let episode = Episode::new(world, cfg).map_err(|e| {
            let field = if e.to_string().contains("goal") {
                "goal"
            } else {
                "start"
            };
            sim_err(field, e)
        })?;
        let frontiers = episode
            .graph()
            .map(|g| g.global_frontiers().iter().copied().collect())
            .unwrap_or_default();
        Ok(SimSession {
            episode,
            n_predictions,
            planner: None,
            label_planners: HashMap::new(),
            label_risk: None,
            reward: 0.0,
            frontiers,
            goal_dist,
            truth_graph: None,
            prediction: None,
            max_nodes,
        })
    }

    /// Node rows of this session's observations.
    pub fn max_nodes(&self) -> usize {
        self.max_nodes
    }

    /// The start and goal cells.
    pub fn start_goal(&self) -> (CellIndex, Option<CellIndex>) {
        (
            cell(self.episode.world().start),
            self.episode.goal().map(cell),
        )
    }

    /// Width, height and resolution of the map.
    pub fn dims(&self) -> (u32, u32, f64) {
        let g = &self.episode.world().grid;
        (g.width() as u32, g.height() as u32, g.resolution())
    }

    /// Where the episode stands.
    pub fn state(&self, session: &str) -> EpisodeState {
        let e = &self.episode;
        EpisodeState {
            session: session.to_string(),
            status: e.status().unwrap_or(Status::Moving).name().to_string(),
            done: e.is_done(),
            steps: e.steps() as u32,
            max_steps: e.max_steps() as u32,
            travel_m: e.travel_m(),
            explored_rate: e.explored_rate(),
            robot: cell(e.robot()),
            reward: self.reward,
        }
    }

    fn current_prediction<F>(&mut self, predict: &F) -> Result<Option<&Prediction>, ServiceError>
    where
        F: Fn(&OccupancyGrid, Pos, usize) -> Result<Prediction, ServiceError>,
    {
        if self.n_predictions == 0 {
            return Ok(None);
        }
        let step = self.episode.steps();
        if self.prediction.as_ref().is_none_or(|(s, _)| *s != step) {
            let p = predict(
                self.episode.belief(),
                self.episode.robot(),
                self.n_predictions,
            )?;
            self.prediction = Some((step, p));
        }
        Ok(self.prediction.as_ref().map(|(_, p)| p))
    }

    /// Node padding and goal of this session's observations.
    fn observe_options(&self) -> ObserveOptions {
        ObserveOptions {
            max_nodes: self.max_nodes,
            goal: self.episode.goal(),
        }
    }

    fn policy_obs<F>(&mut self, predict: &F) -> Result<Observation, ServiceError>
    where
        F: Fn(&OccupancyGrid, Pos, usize) -> Result<Prediction, ServiceError>,
    {
        self.current_prediction(predict)?;
        let opts = self.observe_options();
        let e = &self.episode;
        let graph = e
            .graph()
            .ok_or_else(|| ServiceError::Internal("episode without a belief graph".into()))?;
        let pred = self.prediction.as_ref().map(|(_, p)| p);
        policy_observation(graph, e.robot(), pred, e.belief(), opts).map_err(observe_err)
    }

    /// Applies one action. `planner` names any planner of `models` too (`cogniplan`, ...).
    pub fn step<F>(
        &mut self,
        req: &StepRequest,
        models: &Models,
        predict: F,
    ) -> Result<(), ServiceError>
    where
        F: Fn(&OccupancyGrid, Pos, usize) -> Result<Prediction, ServiceError>,
    {
        if let Some(st) = self.episode.status() {
            return Err(ServiceError::invalid(
                "session",
                format!(
                    "the episode has ended ({}); call Reset for a new one",
                    st.name()
                ),
            ));
        }
        let given = [
            req.slot.is_some(),
            req.waypoint.is_some(),
            req.planner.is_some(),
        ];
        if given.iter().filter(|&&b| b).count() != 1 {
            return Err(ServiceError::invalid(
                "action",
                "give exactly one of slot, waypoint, planner",
            ));
        }
        let before_travel = self.episode.travel_m();
        let before = self.episode.robot();
        if let Some(slot) = req.slot {
            let obs = self.policy_obs(&predict)?;
            let to = obs.slot_cell(slot as usize).ok_or_else(|| {
                ServiceError::invalid(
                    "slot",
                    format!("slot {slot} is not a valid action (0..25, not padding, not the robot's own node)"),
                )
            })?;
            self.episode.move_to(to).map_err(|e| sim_err("slot", e))?;
        } else if let Some(w) = req.waypoint {
            let to = pos(w);
            // The goal is a legal waypoint whenever the move itself is (checked by `move_to`).
            let to_goal = self.episode.goal() == Some(to);
            if let Some(g) = self.episode.graph().filter(|_| !to_goal) {
                let here = g.node_at(before);
                let there = g.node_at(to);
                let adjacent = match (here, there) {
                    (Some(a), Some(b)) => g.node(a).neighbours().any(|m| m == b) && a != b,
                    _ => false,
                };
                if !adjacent {
                    return Err(ServiceError::invalid(
                        "waypoint",
                        format!(
                            "({}, {}) is not a belief-graph neighbour of the robot at ({}, {})",
                            to.x, to.y, before.x, before.y
                        ),
                    ));
                }
            }
            self.episode
                .move_to(to)
                .map_err(|e| sim_err("waypoint", e))?;
        } else if let Some(name) = &req.planner {
            let task = self.episode.task();
            let name = super::core::planner_name_or_default(name, task);
            if self.planner.as_ref().is_none_or(|(n, _)| *n != name) {
                let p = build_planner(&name, task, models).map_err(|e| sim_err("planner", e))?;
                self.planner = Some((name, p));
            }
            let Some((_, p)) = self.planner.as_mut() else {
                return Err(ServiceError::Internal("planner missing".into()));
            };
            let d = p
                .plan(&self.episode.context())
                .map_err(|e| sim_err("planner", e))?;
            self.episode.apply(&d).map_err(|e| sim_err("planner", e))?;
        }
        self.reward = self.reward_after(before, before_travel);
        Ok(())
    }

    /// The true geodesic distance (cells) from `p` to the goal; `None` off the map, where the
    /// goal is unreachable, or when not navigating.
    fn geodesic(&self, p: Pos) -> Option<f64> {
        geodesic(&self.episode, self.goal_dist.as_deref(), p)
    }

    fn reward_after(&mut self, before: Pos, before_travel: f64) -> f64 {
        let e = &self.episode;
        let done_bonus = match e.status() {
            Some(Status::ExplorationComplete | Status::GoalReached) => 20.0,
            _ => 0.0,
        };
        match e.task() {
            Task::Explore => {
                let d = e.travel_m() - before_travel;
                let now: HashSet<Pos> = e
                    .graph()
                    .map(|g| g.global_frontiers().iter().copied().collect())
                    .unwrap_or_default();
                let observed = if now.is_empty() {
                    self.frontiers.len()
                } else {
                    self.frontiers.difference(&now).count()
                };
                self.frontiers = now;
                -5.0 * d / 78.4 + observed as f64 / 62.0 + done_bonus
            }
            Task::Navigate => {
                let dist = |p: Pos| self.geodesic(p).unwrap_or(1e5);
                -0.5 + (dist(before) - dist(e.robot())) / 64.0 + done_bonus
            }
        }
    }

    /// The observation tensors.
    pub fn observe<F>(
        &mut self,
        req: &ObserveRequest,
        models: &Models,
        predict: F,
    ) -> Result<ObserveResponse, ServiceError>
    where
        F: Fn(&OccupancyGrid, Pos, usize) -> Result<Prediction, ServiceError>,
    {
        let navigating = self.episode.task() == Task::Navigate;
        if req.costs && !navigating {
            return Err(no_costs());
        }
        if req.trust_region && !navigating {
            return Err(no_region("the trust region needs a navigation session"));
        }
        let rollout = req.rollout.trim();
        if rollout.is_empty() && !req.rollout_slots.is_empty() {
            return Err(ServiceError::invalid(
                "rollout",
                "rollout_slots need a rollout planner",
            ));
        }
        if !rollout.is_empty() && !navigating {
            return Err(ServiceError::invalid(
                "rollout",
                "rollouts need a navigation session (their cost is the travel to the goal)",
            ));
        }
        if req.trust_region && self.n_predictions == 0 {
            return Err(no_region(
                "the trust region needs predictions (n_predictions >= 1)",
            ));
        }
        let policy = self.policy_obs(&predict)?;
        let label = req.label.trim();
        let critic = if req.critic || req.costs || (navigating && label == "oracle") {
            Some(self.critic_obs()?)
        } else {
            None
        };
        let label_slot = if label.is_empty() {
            None
        } else {
            self.label_slot(label, &policy, critic.as_ref(), models)?
        };
        let trust_region = if req.trust_region {
            self.trust_region(&policy, models)?
        } else {
            Vec::new()
        };
        let slot_costs = if req.costs {
            slot_costs(
                &policy,
                critic.as_ref(),
                self.episode.world().grid.resolution(),
            )?
        } else {
            Vec::new()
        };
        let rollout_costs = if rollout.is_empty() {
            Vec::new()
        } else {
            let steps = req.rollout_steps as usize;
            self.rollout_costs(rollout, &req.rollout_slots, steps, &policy, models)?
        };
        Ok(ObserveResponse {
            state: self.state(&req.session),
            policy: Some(observation_out(&policy)),
            critic: critic.as_ref().filter(|_| req.critic).map(observation_out),
            belief: req
                .belief
                .then(|| super::core::grid_out(self.episode.belief())),
            label_slot,
            slot_costs,
            trust_region,
            rollout_costs,
        })
    }

    /// Navigation: per policy slot, the travel (m) of taking the slot and then following planner
    /// `name` (built afresh from `models`) to the end (for at most `steps` steps unless `steps` is
    /// 0), on a copy of the episode; a rollout that ends without reaching the goal also counts
    /// the true distance left to it. Only `slots` (all valid slots when empty) are rolled out, as
    /// many at once as there are CPUs; the others are `-1`.
    fn rollout_costs(
        &self,
        name: &str,
        slots: &[u32],
        steps: usize,
        policy: &Observation,
        models: &Models,
    ) -> Result<Vec<f32>, ServiceError> {
        let task = self.episode.task();
        build_planner(name, task, models).map_err(|e| sim_err("rollout", e))?;
        let mut chosen: Vec<(usize, Pos)> = if slots.is_empty() {
            policy.actions().collect()
        } else {
            let mut v = Vec::with_capacity(slots.len());
            for &s in slots {
                let c = policy.slot_cell(s as usize).ok_or_else(|| {
                    ServiceError::invalid(
                        "rollout_slots",
                        format!("slot {s} is not a valid action of this observation"),
                    )
                })?;
                v.push((s as usize, c));
            }
            v
        };
        chosen.sort_unstable();
        chosen.dedup();
        let episode = &self.episode;
        let goal_dist = self.goal_dist.as_deref();
        let res = episode.world().grid.resolution();
        let start = episode.travel_m();
        let one = |to: Pos| -> Result<f32, ServiceError> {
            let mut planner =
                build_planner(name, task, models).map_err(|e| sim_err("rollout", e))?;
            let mut e = episode.clone();
            e.move_to(to).map_err(|e| sim_err("rollout_slots", e))?;
            e.run_for(planner.as_mut(), (steps > 0).then_some(steps))
                .map_err(|e| sim_err("rollout", e))?;
            let left = match e.status() {
                Some(Status::GoalReached) => 0.0,
                _ => geodesic(&e, goal_dist, e.robot()).unwrap_or(0.0) * res,
            };
            Ok((e.travel_m() - start + left) as f32)
        };
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut out = vec![-1.0; K_SLOTS];
        for group in chosen.chunks(threads) {
            let costs: Vec<Result<f32, ServiceError>> = std::thread::scope(|scope| {
                let handles: Vec<_> = group
                    .iter()
                    .map(|&(_, to)| scope.spawn(move || one(to)))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| {
                        h.join().unwrap_or_else(|_| {
                            Err(ServiceError::Internal("a rollout thread panicked".into()))
                        })
                    })
                    .collect()
            });
            for (&(s, _), c) in group.iter().zip(costs) {
                out[s] = c?;
            }
        }
        Ok(out)
    }

    /// Navigation with predictions: for each of the 25 policy slots, whether it lies in the trust
    /// region of `cogniplan`'s steps ([`RiskAstar::trust_region`] at [`NAV_TRUST_SLACK`], on this
    /// observation's prediction); `false` for invalid slots. Empty when the robot cannot move.
    fn trust_region(
        &mut self,
        policy: &Observation,
        models: &Models,
    ) -> Result<Vec<bool>, ServiceError> {
        let Some((planner, p_free, ctx)) = self.risk_on_prediction(models) else {
            return Err(ServiceError::Internal(
                "no prediction or generator for this observation".into(),
            ));
        };
        let slots: Vec<(usize, Pos)> = policy.actions().collect();
        let cells: Vec<Pos> = slots.iter().map(|&(_, c)| c).collect();
        let inside = planner
            .trust_region(&ctx, p_free, &cells, NAV_TRUST_SLACK)
            .map_err(|e| sim_err("trust_region", e))?;
        let Ok(inside) = inside else {
            return Ok(Vec::new());
        };
        let mut out = vec![false; K_SLOTS];
        for (&(s, _), ok) in slots.iter().zip(inside) {
            out[s] = ok;
        }
        Ok(out)
    }

    /// The privileged critic's observation (the ground-truth graph is built on first use).
    fn critic_obs(&mut self) -> Result<Observation, ServiceError> {
        if self.truth_graph.is_none() {
            let e = &self.episode;
            let anchor = e.world().start;
            let params = crate::graph::GraphParams::for_resolution(e.world().grid.resolution());
            self.truth_graph = Some(LatticeGraph::new(&e.world().grid, anchor, params.spacing));
        }
        let opts = self.observe_options();
        let e = &self.episode;
        let graph = e
            .graph()
            .ok_or_else(|| ServiceError::Internal("episode without a belief graph".into()))?;
        let truth = self
            .truth_graph
            .as_ref()
            .ok_or_else(|| ServiceError::Internal("no ground-truth graph".into()))?;
        let pred = self.prediction.as_ref().map(|(_, p)| p);
        critic_observation(graph, e.robot(), truth, pred, e.belief(), opts).map_err(observe_err)
    }

    /// The slot of planner `name`'s decision now, without moving: `None` when it stops or its
    /// waypoint is not an action of `policy`. Navigation's `oracle` follows the critic's guidepost
    /// (the true shortest path to the goal) where its next node is an action, else takes the action
    /// with the least step length + true geodesic distance to the goal.
    fn label_slot(
        &mut self,
        name: &str,
        policy: &Observation,
        critic: Option<&Observation>,
        models: &Models,
    ) -> Result<Option<u32>, ServiceError> {
        if self.episode.status().is_some() {
            return Ok(None);
        }
        let waypoint = if self.episode.task() == Task::Navigate && name == "oracle" {
            let c = critic.ok_or_else(|| ServiceError::Internal("no critic observation".into()))?;
            let next = c.guidepost_path.get(1).copied();
            let on_path = c
                .valid_slots()
                .find(|&s| Some(c.current_edge[s]) == next)
                .and_then(|s| c.slot_cell(s));
            let robot = self.episode.robot();
            let geodesic = |p: Pos| self.geodesic(p).unwrap_or(f64::INFINITY);
            on_path.or_else(|| {
                policy
                    .valid_slots()
                    .filter_map(|s| policy.slot_cell(s))
                    .map(|p| (robot.dist(p) + geodesic(p), p))
                    .filter(|(d, _)| d.is_finite())
                    .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
                    .map(|(_, p)| p)
            })
        } else if let Some(d) = self.risk_label(name, models) {
            d.map_err(|e| sim_err("label", e))?.waypoint
        } else {
            let task = self.episode.task();
            if self.label_planners.len() >= LABEL_PLANNERS_MAX
                && !self.label_planners.contains_key(name)
            {
                self.label_planners.clear(); // names are a client's: keep their number bounded
            }
            let p = match self.label_planners.entry(name.to_string()) {
                Entry::Occupied(o) => o.into_mut(),
                Entry::Vacant(v) => {
                    v.insert(build_planner(name, task, models).map_err(|e| sim_err("label", e))?)
                }
            };
            p.plan(&self.episode.context())
                .map_err(|e| sim_err("label", e))?
                .waypoint
        };
        Ok(waypoint.and_then(|w| {
            policy
                .valid_slots()
                .find(|&s| policy.slot_cell(s) == Some(w))
                .map(|s| s as u32)
        }))
    }

    /// `risk+astar` at the session's |Z| as a label: planned on the prediction this observation
    /// already made (the same belief, robot and |Z|, so the same P(free)) instead of predicting a
    /// second time. `None` for other labels, or when there is no such prediction.
    fn risk_label(
        &mut self,
        name: &str,
        models: &Models,
    ) -> Option<Result<crate::plan::Decision, crate::plan::PlanError>> {
        let z = self.n_predictions;
        if self.episode.task() != Task::Navigate || model_planner(name) != Some(("risk+astar", z)) {
            return None;
        }
        let (planner, p_free, ctx) = self.risk_on_prediction(models)?;
        Some(planner.plan_on(&ctx, p_free))
    }

    /// `risk+astar` at the session's |Z| (built on first use), this step's P(free) and the
    /// episode's context: the labels and the trust region reuse the observation's prediction.
    /// `None` when this step has no prediction or there is no generator.
    fn risk_on_prediction(
        &mut self,
        models: &Models,
    ) -> Option<(&mut RiskAstar, &ProbabilityGrid, PlanContext<'_>)> {
        let step = self.episode.steps();
        let (_, pred) = self.prediction.as_ref().filter(|(s, _)| *s == step)?;
        let generator = models.generator.clone()?;
        let z = self.n_predictions;
        let planner = self
            .label_risk
            .get_or_insert_with(|| RiskAstar::new(generator, z));
        Some((planner, &pred.p_free, self.episode.context()))
    }
}

/// `p`'s entry of the true distance field to the goal (cells), if any (see `SimSession::geodesic`).
fn geodesic(episode: &Episode, goal_dist: Option<&[u32]>, p: Pos) -> Option<f64> {
    let g = &episode.world().grid;
    goal_dist
        .and_then(|v| g.contains(p).then(|| v[g.index(p)]))
        .filter(|&d| d != u32::MAX)
        .map(f64::from)
}

fn no_region(why: &str) -> ServiceError {
    ServiceError::invalid("trust_region", why)
}

fn no_costs() -> ServiceError {
    ServiceError::invalid(
        "costs",
        "slot costs need a navigation session (they are distances to the goal)",
    )
}

/// Navigation only: for each of the 25 policy slots, the step's length plus the true distance on
/// from the slot's node to the goal, in metres: the privileged cost-to-go of taking that action and
/// then the shortest route on the ground truth. The route is the critic's graph (the ground-truth
/// lattice, the goal node included), the one whose shortest path is the guidepost the navigation
/// `oracle` follows. `-1` for invalid slots and where the goal is unreachable.
fn slot_costs(
    policy: &Observation,
    critic: Option<&Observation>,
    resolution: f64,
) -> Result<Vec<f32>, ServiceError> {
    let (c, goal) = match critic.map(|c| (c, c.goal_index)) {
        Some((c, Some(goal))) => (c, goal),
        _ => return Err(no_costs()),
    };
    let n = c.n_nodes;
    // Edge costs in thousandths of a cell keep Dijkstra in integers.
    let milli = |a: usize, b: usize| (c.cells[a].dist(c.cells[b]) * 1000.0).round() as u64;
    let adjacency: Vec<Vec<u32>> = (0..n)
        .map(|u| {
            (0..n)
                .filter(|&v| v != u && c.attends(u, v))
                .map(|v| v as u32)
                .collect()
        })
        .collect();
    let (to_goal, _) = dijkstra_all(n, goal as u32, |u| {
        adjacency[u as usize]
            .iter()
            .map(move |&v| (v, milli(u as usize, v as usize)))
    });
    let robot = policy.robot_cell();
    Ok((0..K_SLOTS)
        .map(|s| {
            let (Some(p), Some(r)) = (policy.slot_cell(s), robot) else {
                return -1.0;
            };
            match c.index_of(p).map(|i| to_goal[i]) {
                Some(d) if d != u64::MAX => ((r.dist(p) + d as f64 / 1000.0) * resolution) as f32,
                _ => -1.0,
            }
        })
        .collect())
}

fn observe_err(e: crate::graph::ObserveError) -> ServiceError {
    match e {
        crate::graph::ObserveError::TooManyNodes { .. } => ServiceError::invalid(
            "max_nodes",
            format!(
                "{e}; start the episode with a larger max_nodes (Reset), up to {MAX_NODES_LIMIT}"
            ),
        ),
        other => ServiceError::Internal(other.to_string()),
    }
}

fn observation_out(o: &Observation) -> GraphObservation {
    GraphObservation {
        n_nodes: o.n_nodes as u32,
        max_nodes: o.max_nodes as u32,
        feature_dim: o.feature_dim as u32,
        node_inputs: o.node_inputs.clone(),
        node_padding_mask: o.node_padding_mask.iter().map(|&v| v as u32).collect(),
        edge_mask: o.edge_mask.to_vec(),
        current_index: o.current_index as u32,
        current_edge: o.current_edge.iter().map(|&v| v as u32).collect(),
        edge_padding_mask: o.edge_padding_mask.iter().map(|&v| v as u32).collect(),
        cells: o.cells.iter().map(|&p| cell(p)).collect(),
    }
}

fn uploaded_world(
    g: &GridIn,
    req: &ResetRequest,
    task: Task,
    limits: &RequestLimits,
) -> Result<World, ServiceError> {
    let mut grid = request::grid(g, "map", limits)?;
    for c in grid.cells_mut() {
        if *c == Cell::Unknown {
            *c = Cell::Occupied;
        }
    }
    if grid.count(Cell::Free) == 0 {
        return Err(ServiceError::invalid("map", "the map has no free cell"));
    }
    let start = match req.start {
        Some(s) => pos(s),
        None => pick_start(&grid, req.seed)
            .ok_or_else(|| ServiceError::invalid("map", "no start cell found"))?,
    };
    let goal =
        match (task, req.goal) {
            (Task::Navigate, Some(gl)) => Some(pos(gl)),
            (Task::Navigate, None) => Some(pick_goal(&grid, start, req.seed).ok_or_else(|| {
                ServiceError::invalid("goal", "no reachable goal found; give one")
            })?),
            (Task::Explore, _) => None,
        };
    Ok(World {
        name: "uploaded".into(),
        kind: "uploaded".into(),
        grid,
        start,
        goal,
    })
}
