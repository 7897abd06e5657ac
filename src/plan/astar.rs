//! Optimistic A* navigation: A* on the navigation graph with unknown space treated as free
//! (occupied cells block), replanned from scratch every step. The robot moves one edge along the
//! path; that edge is always collision-free in known space (see [`crate::graph::nav`]).

use super::{Decision, PlanContext, PlanError, Planner, Status, Task};
use crate::graph::nav::NavGraph;
use crate::graph::search::astar;
use crate::map::{Cell, Pos};

/// The optimistic A* planner (keeps only the static graph topology between calls).
#[derive(Debug, Default, Clone)]
pub struct OptimisticAstar {
    graph: Option<NavGraph>,
}

/// Builds (or reuses) the navigation graph for a context; errors when the goal is missing.
pub(crate) fn nav_graph<'g>(
    slot: &'g mut Option<NavGraph>,
    name: &str,
    ctx: &PlanContext,
) -> Result<&'g NavGraph, PlanError> {
    let goal = ctx
        .goal
        .ok_or_else(|| PlanError::MissingInput(name.to_string(), "a goal"))?;
    let spacing = crate::graph::GraphParams::for_resolution(ctx.belief.resolution()).spacing;
    if !slot
        .as_ref()
        .is_some_and(|g| g.matches(ctx.belief, ctx.anchor, goal))
    {
        *slot = Some(NavGraph::new(ctx.belief, ctx.anchor, spacing, goal));
    }
    slot.as_ref()
        .ok_or_else(|| PlanError::MissingInput(name.to_string(), "a navigation graph"))
}

/// The stop decision for the robot's situation, if it cannot move: at the goal, or not on a free
/// graph vertex.
pub(crate) fn nav_precheck(g: &NavGraph, ctx: &PlanContext) -> Result<u32, Decision> {
    if ctx.goal == Some(ctx.robot) {
        return Err(Decision::stop(Status::GoalReached));
    }
    if ctx.belief.get(ctx.robot) != Some(Cell::Free) {
        return Err(Decision::stop(Status::RobotInObstacle));
    }
    if ctx
        .goal
        .is_some_and(|goal| ctx.belief.get(goal) == Some(Cell::Occupied))
    {
        return Err(Decision::stop(Status::GoalUnreachable));
    }
    g.vertex_at(ctx.robot)
        .ok_or_else(|| Decision::stop(Status::RobotInObstacle))
}

/// A* from `robot` to the goal on `g` with edge costs `cost(u, v)` (`None`: blocked; never below
/// the edge's length, so the straight-line heuristic stays admissible): the path (vertex ids) and
/// its cost.
pub(crate) fn search_with(
    g: &NavGraph,
    robot: u32,
    cost: impl Fn(u32, u32) -> Option<u64>,
) -> Option<(Vec<u32>, u64)> {
    search_between(g, robot, g.goal_id(), cost)
}

/// A* from vertex `from` to vertex `goal` on `g` with edge costs `cost(u, v)` (as
/// [`search_with`]).
pub(crate) fn search_between(
    g: &NavGraph,
    from: u32,
    goal: u32,
    cost: impl Fn(u32, u32) -> Option<u64>,
) -> Option<(Vec<u32>, u64)> {
    astar(
        from,
        |u| {
            g.neighbours(u)
                .iter()
                .filter_map(|&v| cost(u, v).map(|c| (v, c)))
                .collect::<Vec<_>>()
        },
        |v| g.heuristic(v, goal),
        |v| v == goal,
    )
}

/// A* from the robot's vertex to the goal on the current belief: the path (vertex ids) and cost.
fn search(g: &NavGraph, ctx: &PlanContext, robot: u32) -> Option<(Vec<u32>, u64)> {
    search_with(g, robot, |u, v| g.cost(ctx.belief, robot, u, v))
}

impl OptimisticAstar {
    /// The optimal path (vertex ids) and its cost from the robot to the goal, if any.
    pub fn solve(&mut self, ctx: &PlanContext) -> Result<Option<(Vec<u32>, u64)>, PlanError> {
        let g = nav_graph(&mut self.graph, "astar", ctx)?;
        Ok(nav_precheck(g, ctx)
            .ok()
            .and_then(|robot| search(g, ctx, robot)))
    }
}

/// The length (metres) of the shortest route from `start` to `goal` on the navigation graph of the
/// fully known map `truth`: the same lattice, anchored at `start`, that the planners move on. It is
/// the shortest path of SPL (success weighted by path length). `None` when no route reaches the
/// goal.
pub fn shortest_route_m(truth: &crate::map::OccupancyGrid, start: Pos, goal: Pos) -> Option<f64> {
    if start == goal {
        return Some(0.0);
    }
    let ctx = PlanContext {
        task: Task::Navigate,
        belief: truth,
        robot: start,
        anchor: start,
        graph: None,
        goal: Some(goal),
        truth: None,
        sensed: None,
    };
    let mut planner = OptimisticAstar::default();
    let (path, _) = planner.solve(&ctx).ok()??;
    let g = planner.graph.as_ref()?;
    let cells: f64 = path
        .windows(2)
        .map(|w| g.cell(w[0]).dist(g.cell(w[1])))
        .sum();
    Some(cells * truth.resolution())
}

impl Planner for OptimisticAstar {
    fn name(&self) -> &str {
        "astar"
    }
    fn task(&self) -> Task {
        Task::Navigate
    }
    fn plan(&mut self, ctx: &PlanContext) -> Result<Decision, PlanError> {
        let g = nav_graph(&mut self.graph, "astar", ctx)?;
        let robot = match nav_precheck(g, ctx) {
            Ok(r) => r,
            Err(stop) => return Ok(stop),
        };
        Ok(match search(g, ctx, robot) {
            Some((path, _)) => Decision::along(path.into_iter().map(|v| g.cell(v)).collect()),
            None => Decision::stop(Status::GoalUnreachable),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::OccupancyGrid;

    /// A walled 40 x 40 room of 0.4 m cells, with a wall at x = 15 from the top down to `gap_y`.
    fn room(gap_y: i32) -> OccupancyGrid {
        let mut g = OccupancyGrid::filled(40, 40, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        for i in 0..40 {
            for p in [
                Pos::new(i, 0),
                Pos::new(i, 39),
                Pos::new(0, i),
                Pos::new(39, i),
            ] {
                g.set(p, Cell::Occupied);
            }
        }
        for y in 0..gap_y {
            g.set(Pos::new(15, y), Cell::Occupied);
        }
        g
    }

    #[test]
    fn the_shortest_route_is_straight_in_the_open_and_bends_round_a_wall() {
        let (start, goal) = (Pos::new(5, 5), Pos::new(25, 5));
        let open = shortest_route_m(&room(0), start, goal).unwrap();
        assert!((open - 8.0).abs() < 1e-9, "{open}");
        // A wall down to y = 30: the route goes below it, at least the two legs to (15, 30).
        let bent = shortest_route_m(&room(30), start, goal).unwrap();
        let legs = 2.0 * start.dist(Pos::new(15, 30)) * 0.4;
        assert!(bent >= legs && bent < legs * 1.2, "{bent} vs {legs}");
        // Closed off: no route.
        assert_eq!(shortest_route_m(&room(39), start, goal), None);
        assert_eq!(shortest_route_m(&room(0), start, start), Some(0.0));
    }
}
