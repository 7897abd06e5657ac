//! Risk-weighted A* (`risk+astar`, navigation, beyond the paper): optimistic A* on the navigation
//! graph whose edges through unknown space cost more the less likely the layout predictions say
//! that space is free.
//!
//! The two paper baselines sit at the ends of one scale: optimistic A* treats every unknown cell
//! as free (weight 0), `inpaint+astar` trusts the binarised predictions completely (a predicted
//! wall blocks). Here an edge of length `l` costs `l * (1 + RISK_WEIGHT * r)`, where `r` is the
//! mean over the edge's cells of `1 - P(free)` for unknown cells and 0 for known free ones (P(free)
//! of spec §4.5 over |Z| predictions; 0.5 outside the predicted window): a detour is taken when it
//! is shorter than the route the predictions call blocked plus that route's penalty. Costs never
//! fall below the length, so the straight-line heuristic stays admissible. Edges touching the
//! robot's vertex stay collision-free in known space, as in optimistic A*, so the first move is
//! always safe.
//!
//! [`RiskAstar::trust_region`] prices the steps another planner may take on the same edge costs:
//! `cogniplan`'s trust region in navigation ([`crate::plan::learned`]).

use super::astar::{nav_graph, nav_precheck, search_between, search_with};
use super::{Decision, PlanContext, PlanError, Planner, StageTimes, Status, Task};
use crate::graph::belief::edge_cost_cm;
use crate::graph::nav::{NavGraph, VertexId};
use crate::map::los::walk_between;
use crate::map::{Cell, Pos};
use crate::predict::Generator;
use crate::predict::post::ProbabilityGrid;
use std::sync::Arc;
use std::time::Instant;

/// The weight of the predicted risk (see the module docs). Chosen on the 90 validation maps
/// (seeds 900 000–900 029, |Z| = 4): travel 104.6 m at 1 and 104.5 at 3, optimistic A* 108.4;
/// the smaller weight stays closer to optimistic A* where the predictions are wrong.
pub const RISK_WEIGHT: f64 = 1.0;

/// The risk weights of the route-family trust region ([`RiskAstar::family`]): optimistic A*
/// (0), this planner (1), and bolder and more cautious settings around it.
pub const FAMILY_WEIGHTS: [f64; 5] = [0.0, 0.5, 1.0, 2.0, 4.0];

/// The risk-weighted A* planner (see the module docs).
pub struct RiskAstar {
    generator: Arc<Generator>,
    n_predictions: usize,
    /// The weight of the predicted risk ([`RISK_WEIGHT`]; 0 is optimistic A*).
    pub weight: f64,
    /// The route-family trust region: [`RiskAstar::trust_region`] keeps a step when it is within
    /// the slack of the best route at `weight` or at any of [`FAMILY_WEIGHTS`] (the first steps
    /// of the routes that some risk setting calls best). Default false.
    pub family: bool,
    graph: Option<NavGraph>,
    times: StageTimes,
}

impl RiskAstar {
    pub fn new(generator: Arc<Generator>, n_predictions: usize) -> RiskAstar {
        RiskAstar {
            generator,
            n_predictions: n_predictions.max(1),
            weight: RISK_WEIGHT,
            family: false,
            graph: None,
            times: StageTimes::default(),
        }
    }
}

/// The cost of edge `a`-`b` (centimetres) under P(free) `p`; `None` when an occupied cell (or a
/// cell outside the grid) blocks it.
fn risk_cost(ctx: &PlanContext, p: &ProbabilityGrid, a: Pos, b: Pos, weight: f64) -> Option<u64> {
    let (mut risk, mut cells) = (0.0f64, 0usize);
    let clear = walk_between(a, b, |c| {
        cells += 1;
        match ctx.belief.get(c) {
            Some(Cell::Free) => true,
            Some(Cell::Unknown) => {
                risk += 1.0 - f64::from(p.get(c).unwrap_or(0.5));
                true
            }
            _ => false,
        }
    });
    if !clear {
        return None;
    }
    let len = edge_cost_cm(a, b, ctx.belief.resolution());
    let factor = 1.0 + weight * risk / cells.max(1) as f64;
    Some((len as f64 * factor).ceil() as u64)
}

/// Risk-weighted A* from the robot's vertex to the goal under P(free) `p`: the path (vertex ids)
/// and its cost (centimetres). With `weight` 0 this is optimistic A*.
pub fn search(
    g: &NavGraph,
    ctx: &PlanContext,
    robot: VertexId,
    p: &ProbabilityGrid,
    weight: f64,
) -> Option<(Vec<VertexId>, u64)> {
    search_with(g, robot, edge_costs(g, ctx, robot, p, weight))
}

/// The edge costs of the search: risk-weighted, except on edges touching the robot's vertex
/// (collision-free in known space).
fn edge_costs<'a>(
    g: &'a NavGraph,
    ctx: &'a PlanContext,
    robot: VertexId,
    p: &'a ProbabilityGrid,
    weight: f64,
) -> impl Fn(VertexId, VertexId) -> Option<u64> + Copy + 'a {
    move |u, v| {
        if u == robot || v == robot {
            g.cost(ctx.belief, robot, u, v)
        } else {
            risk_cost(ctx, p, g.cell(u), g.cell(v), weight)
        }
    }
}

/// The risk-weighted cost (centimetres) of the best route from `robot` that first goes to vertex
/// `via` and then on to the goal, on edge costs `cost`.
fn cost_through(
    g: &NavGraph,
    robot: VertexId,
    via: VertexId,
    cost: impl Fn(VertexId, VertexId) -> Option<u64> + Copy,
) -> Option<u64> {
    let to_via = search_between(g, robot, via, cost)?.1;
    let on = search_with(g, via, cost)?.1;
    Some(to_via.saturating_add(on))
}

/// Marks in `inside` each waypoint of `vias` that lies in the trust region at risk `weight` (see
/// [`RiskAstar::trust_region`]): every waypoint when there is no best route (nothing to hand a
/// step to), none off the graph or without a route on through it. A waypoint already marked is
/// not priced again, so the union of [`region_at_any`] costs no search for it.
#[allow(clippy::too_many_arguments)]
fn mark_region(
    g: &NavGraph,
    ctx: &PlanContext,
    robot: VertexId,
    vias: &[Pos],
    p: &ProbabilityGrid,
    weight: f64,
    slack: f64,
    inside: &mut [bool],
) {
    if inside.iter().all(|&a| a) {
        return;
    }
    let cost = edge_costs(g, ctx, robot, p, weight);
    let Some((_, best)) = search_with(g, robot, cost) else {
        inside.fill(true);
        return;
    };
    let bound = best as f64 * (1.0 + slack);
    for (a, &via) in inside.iter_mut().zip(vias) {
        *a = *a
            || g.vertex_at(via)
                .and_then(|v| cost_through(g, robot, v, cost))
                .is_some_and(|c| c as f64 <= bound);
    }
}

/// The trust region united over risk `weights`: a waypoint is inside when it is inside at one of
/// them.
fn region_at_any(
    g: &NavGraph,
    ctx: &PlanContext,
    robot: VertexId,
    vias: &[Pos],
    p: &ProbabilityGrid,
    weights: &[f64],
    slack: f64,
) -> Vec<bool> {
    let mut inside = vec![false; vias.len()];
    for &w in weights {
        mark_region(g, ctx, robot, vias, p, w, slack, &mut inside);
    }
    inside
}

impl Planner for RiskAstar {
    fn name(&self) -> &str {
        "risk+astar"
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
        let g = nav_graph(&mut self.graph, "risk+astar", ctx)?;
        let robot = match nav_precheck(g, ctx) {
            Ok(r) => r,
            Err(stop) => return Ok(stop),
        };
        let t = Instant::now();
        let prediction = self
            .generator
            .predict_any(ctx.sensed_belief(), ctx.robot, self.n_predictions)
            .map_err(|e| PlanError::Failed("risk+astar".into(), e.to_string()))?;
        self.times.predict_ms += t.elapsed().as_secs_f64() * 1e3;
        self.times.decisions += 1;
        Ok(route(
            g,
            ctx,
            robot,
            &prediction.p_free,
            self.weight,
            &mut self.times,
        ))
    }
}

impl RiskAstar {
    /// One decision on a given P(free) map (a prediction of the current belief).
    pub fn plan_on(
        &mut self,
        ctx: &PlanContext,
        p: &ProbabilityGrid,
    ) -> Result<Decision, PlanError> {
        let g = nav_graph(&mut self.graph, "risk+astar", ctx)?;
        Ok(match nav_precheck(g, ctx) {
            Ok(robot) => route(g, ctx, robot, p, self.weight, &mut self.times),
            Err(stop) => stop,
        })
    }
}

impl RiskAstar {
    /// The trust region of the steps another planner (the learned policy) may take: for each
    /// proposed waypoint of `vias`, whether the best route through it costs at most `1 + slack`
    /// times this planner's best route, both priced on this planner's risk-weighted edge costs
    /// (on P(free) `p`); with [`RiskAstar::family`], also a waypoint within the slack at one of
    /// [`FAMILY_WEIGHTS`]. `Err` with the stop decision when the robot cannot move.
    pub fn trust_region(
        &mut self,
        ctx: &PlanContext,
        p: &ProbabilityGrid,
        vias: &[Pos],
        slack: f64,
    ) -> Result<Result<Vec<bool>, Decision>, PlanError> {
        let g = nav_graph(&mut self.graph, "risk+astar", ctx)?;
        let robot = match nav_precheck(g, ctx) {
            Ok(r) => r,
            Err(stop) => return Ok(Err(stop)),
        };
        let t = Instant::now();
        let mut weights = vec![self.weight];
        if self.family {
            weights.extend(FAMILY_WEIGHTS.iter().filter(|&&w| w != self.weight));
        }
        let inside = region_at_any(g, ctx, robot, vias, p, &weights, slack);
        self.times.graph_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok(Ok(inside))
    }
}

/// The decision along the risk-weighted route from `robot` (the search timed into `times`).
fn route(
    g: &NavGraph,
    ctx: &PlanContext,
    robot: VertexId,
    p: &ProbabilityGrid,
    weight: f64,
    times: &mut StageTimes,
) -> Decision {
    let t = Instant::now();
    let found = search(g, ctx, robot, p, weight);
    times.graph_ms += t.elapsed().as_secs_f64() * 1e3;
    match found {
        Some((path, _)) => Decision::along(path.into_iter().map(|v| g.cell(v)).collect()),
        None => Decision::stop(Status::GoalUnreachable),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::astar::OptimisticAstar;

    fn probabilities(grid: &crate::map::OccupancyGrid, f: impl Fn(Pos) -> f32) -> ProbabilityGrid {
        ProbabilityGrid {
            width: grid.width(),
            height: grid.height(),
            resolution: grid.resolution(),
            origin: grid.origin(),
            data: grid.positions().map(f).collect(),
        }
    }

    /// A navigation context on `belief` from `robot` to `goal` (no belief graph, no truth).
    fn nav_context(belief: &crate::map::OccupancyGrid, robot: Pos, goal: Pos) -> PlanContext<'_> {
        PlanContext {
            task: Task::Navigate,
            belief,
            robot,
            anchor: robot,
            graph: None,
            goal: Some(goal),
            truth: None,
            sensed: None,
        }
    }

    fn solve(ctx: &PlanContext, p: &ProbabilityGrid, weight: f64) -> Option<(Vec<Pos>, u64)> {
        let mut slot = None;
        let g = nav_graph(&mut slot, "risk+astar", ctx).ok()?;
        let robot = nav_precheck(g, ctx).ok()?;
        search(g, ctx, robot, p, weight)
            .map(|(path, c)| (path.iter().map(|&v| g.cell(v)).collect(), c))
    }

    #[test]
    fn weight_zero_or_certain_free_space_is_optimistic_astar() {
        use crate::sim::worlds::{WorldSpec, generate};
        use crate::sim::{Episode, EpisodeConfig, LayoutKind};
        let mut compared = 0;
        for (i, kind) in LayoutKind::ALL.into_iter().enumerate() {
            let mut world = generate(&WorldSpec::new(kind, 700 + i as u64)).unwrap();
            crate::sim::load::ensure_reachable_goal(&mut world, 3);
            let mut ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).unwrap();
            let mut astar = OptimisticAstar::default();
            while !ep.is_done() && ep.steps() < 40 {
                let ctx = ep.context();
                let want = astar.solve(&ctx).unwrap().map(|(_, c)| c);
                // Whatever P(free) says, weight 0 ignores it; P(free) = 1 adds no risk.
                let wall = probabilities(ctx.belief, |_| 0.0);
                let free = probabilities(ctx.belief, |_| 1.0);
                assert_eq!(solve(&ctx, &wall, 0.0).map(|(_, c)| c), want);
                assert_eq!(solve(&ctx, &free, 3.0).map(|(_, c)| c), want);
                // Risk only adds cost.
                if let (Some((_, c)), Some(w)) = (solve(&ctx, &wall, 1.0), want) {
                    assert!(c >= w, "{c} < {w}");
                }
                compared += 1;
                let d = astar.plan(&ctx).unwrap();
                ep.apply(&d).unwrap();
            }
        }
        assert!(compared > 20, "only {compared} comparisons");
    }

    #[test]
    fn the_trust_region_keeps_near_best_steps_and_refuses_detours() {
        use crate::map::{Cell, OccupancyGrid};
        // Open known space, the goal straight ahead: a step along the straight route is inside
        // any slack, a step backwards (a detour of twice its length) only inside a wide one.
        let belief = OccupancyGrid::filled(64, 40, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        let (robot, goal) = (Pos::new(20, 16), Pos::new(60, 16));
        let ctx = nav_context(&belief, robot, goal);
        let p = probabilities(&belief, |_| 1.0);
        let mut slot = None;
        let g = nav_graph(&mut slot, "risk+astar", &ctx).unwrap();
        let r = nav_precheck(g, &ctx).unwrap();
        let cells: Vec<Pos> = g.neighbours(r).iter().map(|&v| g.cell(v)).collect();
        let ahead = *cells
            .iter()
            .max_by_key(|c| (c.x, -(c.y - robot.y).abs()))
            .unwrap();
        let back = *cells
            .iter()
            .min_by_key(|c| (c.x, (c.y - robot.y).abs()))
            .unwrap();
        assert!(ahead.x > robot.x && back.x < robot.x, "{cells:?}");
        let cost = edge_costs(g, &ctx, r, &p, 1.0);
        let best = search(g, &ctx, r, &p, 1.0).unwrap().1 as f64;
        let through = |c: Pos| cost_through(g, r, g.vertex_at(c).unwrap(), cost).unwrap() as f64;
        assert_eq!(through(ahead), best);
        let detour = through(back);
        assert!(detour > best * 1.1, "{detour} against {best}");
        // A cell that is no graph vertex is outside the region, whatever the slack.
        let off = Pos::new(robot.x + 1, robot.y + 1);
        assert!(g.vertex_at(off).is_none());
        let inside = |slack| region_at_any(g, &ctx, r, &[ahead, back, off], &p, &[1.0], slack);
        for slack in [0.0, 0.05] {
            assert_eq!(inside(slack), [true, false, false]);
        }
        assert_eq!(inside(detour / best - 1.0 + 1e-9), [true, true, false]);
        assert_eq!(inside(10.0), [true, true, false]);
        // A negative slack holds no route.
        assert_eq!(inside(-0.01), [false, false, false]);
    }

    #[test]
    fn a_predicted_wall_in_unknown_space_is_bypassed_through_known_free_space() {
        use crate::map::{Cell, OccupancyGrid};
        // Known free everywhere except an unknown block across the straight route, with a known
        // free gap below it; the predictions say the block is a wall.
        let mut belief = OccupancyGrid::filled(64, 40, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        let block = |p: Pos| (20..44).contains(&p.x) && p.y < 32;
        for p in belief.positions().collect::<Vec<_>>() {
            if block(p) {
                belief.set(p, Cell::Unknown);
            }
        }
        let (robot, goal) = (Pos::new(4, 16), Pos::new(60, 16));
        let ctx = nav_context(&belief, robot, goal);
        let wall = probabilities(&belief, |p| if block(p) { 0.0 } else { 1.0 });
        let through = |path: &[Pos]| path.iter().any(|&p| block(p));
        let (optimistic, c0) = solve(&ctx, &wall, 0.0).unwrap();
        assert!(
            through(&optimistic),
            "optimistic A* drives through unknown space"
        );
        let (risky, c1) = solve(&ctx, &wall, 1.0).unwrap();
        assert!(!through(&risky), "risk-weighted A* goes round: {risky:?}");
        assert!(c1 > c0);
        // The route family holds both first steps; the region at weight 1 only the detour's.
        let mut slot = None;
        let g = nav_graph(&mut slot, "risk+astar", &ctx).unwrap();
        let r = nav_precheck(g, &ctx).unwrap();
        let (bold, safe) = (optimistic[1], risky[1]);
        assert_ne!(bold, safe);
        let vias = [bold, safe];
        assert_eq!(
            region_at_any(g, &ctx, r, &vias, &wall, &[1.0], 0.0),
            [false, true]
        );
        assert_eq!(
            region_at_any(g, &ctx, r, &vias, &wall, &[0.0], 0.0),
            [true, false]
        );
        let family = region_at_any(g, &ctx, r, &vias, &wall, &FAMILY_WEIGHTS, 0.0);
        assert_eq!(family, [true, true]);
        // The union skips waypoints already inside, and still equals each weight's region united.
        // Waypoints on the two routes (each inside at its own weight) and every lattice vertex
        // next to the robot (the policy's slots: some off every best route).
        let near = g.neighbours(r).iter().map(|&v| g.cell(v));
        let many: Vec<Pos> = optimistic
            .iter()
            .chain(&risky)
            .step_by(3)
            .copied()
            .chain(near)
            .collect();
        let mut united = vec![false; many.len()];
        for &w in &FAMILY_WEIGHTS {
            let one = region_at_any(g, &ctx, r, &many, &wall, &[w], 0.0);
            united.iter_mut().zip(one).for_each(|(a, b)| *a |= b);
        }
        assert!(united.contains(&false) && united.contains(&true));
        assert_eq!(
            region_at_any(g, &ctx, r, &many, &wall, &FAMILY_WEIGHTS, 0.0),
            united
        );
        // Where the predictions say free, the straight route stays.
        let open = probabilities(&belief, |_| 1.0);
        assert_eq!(solve(&ctx, &open, 1.0).map(|(_, c)| c), Some(c0));
    }
}
