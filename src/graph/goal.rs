//! Navigation additions to the graph observation. Our design (spec, "how to use this file"):
//! navigation runs on the exploration lattice and adds goal features to the exploration node
//! features, instead of the reference's separate 30x30 KNN graph (spec §5.7, §6.4).
//!
//! * **Goal node.** The goal is always a node of the observation. When it is not already one (it
//!   is off the lattice, or a lattice point that is neither a belief node nor free on the grid) it
//!   is appended after all other nodes, and joined to every node within two lattice spacings per
//!   axis whose straight line to it passes the collision rule on the graph's grid.
//! * **Features** ([`NAV_NODE_DIM`] = 9): the six exploration features, then the unit vector from
//!   the node to the goal ((0, 0) at the goal) and `min(distance, cap) / cap` with the cap at the
//!   updating-map size (`2 * window_half` cells: 78.4 m at 0.4 m cells).
//! * **Guidepost:** the shortest path from the robot to the goal node on the observation's graph
//!   (instead of the path to the nearest utility node), so it may cross predicted space.
//! * **Actions:** the robot's belief-graph neighbours, plus the goal whenever the robot could move
//!   there now (within two spacings per axis, straight line through known free cells, the rule of
//!   [`Episode::move_to`](crate::sim::Episode::move_to)). If that makes more than 25 entries, the
//!   neighbour farthest from the goal gives its slot up.

use crate::map::Pos;

/// Features per node of a navigation observation.
pub const NAV_NODE_DIM: usize = 9;
/// Column of the unit goal direction's x component.
pub const FEAT_GOAL_DX: usize = 6;
/// Column of the unit goal direction's y component.
pub const FEAT_GOAL_DY: usize = 7;
/// Column of the capped goal distance.
pub const FEAT_GOAL_DIST: usize = 8;
/// Names of the navigation feature columns, in order.
pub const NAV_FEATURE_NAMES: [&str; NAV_NODE_DIM] = [
    "dx",
    "dy",
    "utility",
    "p_free",
    "explored",
    "guidepost",
    "goal_dx",
    "goal_dy",
    "goal_dist",
];

/// The goal features of a node at `node`: unit direction to the goal and the capped distance
/// (`cap_cells` > 0).
pub fn goal_features(node: Pos, goal: Pos, cap_cells: f32) -> [f32; 3] {
    let d = goal - node;
    let len = node.dist(goal) as f32;
    let (ux, uy) = if len > 0.0 {
        (d.x as f32 / len, d.y as f32 / len)
    } else {
        (0.0, 0.0)
    };
    let cap = cap_cells.max(1.0);
    [ux, uy, len.min(cap) / cap]
}

/// Whether `b` is within two lattice spacings of `a` on both axes (and not `a` itself): the reach
/// of one move.
pub fn within_reach(a: Pos, b: Pos, spacing: i32) -> bool {
    let r = 2 * spacing;
    a != b && (a.x - b.x).abs() <= r && (a.y - b.y).abs() <= r
}

/// Adds the goal's observation index to an action list (sorted observation indices, self
/// included) and trims it to `k_slots` entries by dropping the neighbours (never the robot's own
/// node or the goal) farthest from the goal; ties drop the larger index. Returns the sorted list.
pub fn with_goal_action(
    mut actions: Vec<usize>,
    goal_index: usize,
    current: usize,
    cells: &[Pos],
    k_slots: usize,
) -> Vec<usize> {
    if !actions.contains(&goal_index) {
        actions.push(goal_index);
    }
    let goal = cells[goal_index];
    while actions.len() > k_slots {
        let drop = actions
            .iter()
            .enumerate()
            .filter(|&(_, &v)| v != current && v != goal_index)
            .max_by_key(|&(_, &v)| (cells[v].dist2(goal), v))
            .map(|(k, _)| k);
        match drop {
            Some(k) => {
                actions.swap_remove(k);
            }
            None => break,
        }
    }
    actions.sort_unstable();
    actions
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goal_features_are_unit_and_capped() {
        let f = goal_features(Pos::new(0, 0), Pos::new(3, 4), 10.0);
        assert_eq!(f, [0.6, 0.8, 0.5]);
        let far = goal_features(Pos::new(0, 0), Pos::new(0, -400), 196.0);
        assert_eq!(far, [0.0, -1.0, 1.0]);
        assert_eq!(
            goal_features(Pos::new(5, 5), Pos::new(5, 5), 196.0),
            [0.0; 3]
        );
    }

    #[test]
    fn reach_is_two_spacings_per_axis() {
        let a = Pos::new(10, 10);
        assert!(within_reach(a, Pos::new(28, 28), 9));
        assert!(!within_reach(a, Pos::new(29, 10), 9));
        assert!(!within_reach(a, a, 9));
    }

    #[test]
    fn goal_action_is_added_and_the_farthest_neighbour_dropped() {
        // Cells: 0 robot, 1 near the goal, 2 far from it, 3 the goal.
        let cells = [
            Pos::new(0, 0),
            Pos::new(9, 0),
            Pos::new(-9, 0),
            Pos::new(12, 0),
        ];
        assert_eq!(
            with_goal_action(vec![0, 1, 2], 3, 0, &cells, 25),
            vec![0, 1, 2, 3]
        );
        assert_eq!(
            with_goal_action(vec![0, 1, 2], 3, 0, &cells, 3),
            vec![0, 1, 3]
        );
        // Already present: unchanged.
        assert_eq!(
            with_goal_action(vec![0, 1, 3], 3, 0, &cells, 3),
            vec![0, 1, 3]
        );
    }

    /// Checks a navigation observation: the goal node, the goal features, the guidepost to the
    /// goal and the action set (belief neighbours plus the goal when it can be reached now).
    fn check_navigation(
        o: &crate::graph::Observation,
        g: &crate::graph::BeliefGraph,
        belief: &crate::map::OccupancyGrid,
        robot: Pos,
        goal: Pos,
    ) {
        use crate::graph::observe::FEAT_GUIDEPOST;
        use crate::map::los::{Blocking, line_of_sight};
        assert_eq!(o.feature_dim, NAV_NODE_DIM);
        assert_eq!(o.node_inputs.len(), o.max_nodes * NAV_NODE_DIM);
        let gk = o.goal_index.expect("a goal node");
        assert_eq!(o.cells[gk], goal);
        assert_eq!(o.cells.iter().filter(|&&c| c == goal).count(), 1);
        let cap = (2 * g.params.window_half) as f32;
        for k in 0..o.n_nodes {
            let row = o.features(k).unwrap();
            assert_eq!(row[FEAT_GOAL_DX..], goal_features(o.cells[k], goal, cap));
            let norm = row[FEAT_GOAL_DX].hypot(row[FEAT_GOAL_DY]);
            if k == gk {
                assert_eq!(row[FEAT_GOAL_DX..], [0.0; 3]);
            } else {
                assert!((norm - 1.0).abs() < 1e-5, "unit direction at {k}");
            }
        }
        // The guidepost ends at the goal, along attended edges.
        if let Some(&last) = o.guidepost_path.last() {
            assert_eq!(last, gk);
            assert_eq!(o.guidepost_path[0], o.current_index);
            assert!(o.guidepost_path.windows(2).all(|w| o.attends(w[0], w[1])));
        }
        for k in 0..o.n_nodes {
            let on = o.guidepost_path.iter().skip(1).any(|&v| v == k);
            assert_eq!(
                o.features(k).unwrap()[FEAT_GUIDEPOST],
                f32::from(u8::from(on))
            );
        }
        // Actions.
        let cur = g.node_at(robot).unwrap();
        let mut want: Vec<Pos> = g.node(cur).neighbours().map(|v| g.node(v).cell).collect();
        let reachable = within_reach(robot, goal, g.lattice.spacing)
            && line_of_sight(belief, robot, goal, Blocking::OccupiedOrUnknown);
        if reachable && !want.contains(&goal) {
            want.push(goal);
        }
        let mut got: Vec<Pos> = o.valid_slots().filter_map(|s| o.slot_cell(s)).collect();
        want.sort();
        got.sort();
        if want.len() < 25 {
            assert_eq!(got, want);
        }
        assert_eq!(got.contains(&goal), reachable);
        for s in o.valid_slots() {
            assert!(
                o.attends(o.current_index, o.current_edge[s]),
                "action {s} attended"
            );
        }
    }

    /// Following the guidepost of the critic's (ground-truth) navigation observation, with an A*
    /// step where the guidepost's next node is not an action, reaches the goal; the goal becomes
    /// an action on the last step.
    #[test]
    fn guidepost_walks_reach_the_goal_on_generated_maps() {
        use crate::graph::observe::{LatticeGraph, ObserveOptions, critic_observation};
        use crate::graph::policy_observation;
        use crate::plan::{Status, Task, make_planner};
        use crate::sim::worlds::{WorldSpec, generate};
        use crate::sim::{Episode, EpisodeConfig, LayoutKind};
        for (i, kind) in LayoutKind::ALL.into_iter().enumerate() {
            let spec = WorldSpec::new(kind, 21 + i as u64).with_size(150, 150);
            let world = generate(&spec).unwrap();
            let goal = world.goal.unwrap();
            let mut ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).unwrap();
            let truth = LatticeGraph::for_graph(&ep.world().grid, ep.graph().unwrap()).unwrap();
            let mut astar = make_planner("astar", Task::Navigate).unwrap();
            let opts = ObserveOptions::navigate(4096, goal);
            let (mut by_slot, mut last_by_goal_slot) = (0, false);
            while !ep.is_done() {
                let (g, belief, robot) = (ep.graph().unwrap(), ep.belief(), ep.robot());
                let policy = policy_observation(g, robot, None, belief, opts).unwrap();
                let critic = critic_observation(g, robot, &truth, None, belief, opts).unwrap();
                check_navigation(&policy, g, belief, robot, goal);
                check_navigation(&critic, g, belief, robot, goal);
                assert!(
                    !critic.guidepost_path.is_empty(),
                    "{kind}: the goal is reachable"
                );
                let next = critic.guidepost_path.get(1).copied();
                let slot = critic
                    .valid_slots()
                    .find(|&s| Some(critic.current_edge[s]) == next);
                let to = match slot {
                    Some(s) => {
                        by_slot += 1;
                        last_by_goal_slot = critic.slot_cell(s) == Some(goal);
                        critic.slot_cell(s)
                    }
                    None => {
                        last_by_goal_slot = false;
                        astar.plan(&ep.context()).unwrap().waypoint
                    }
                };
                ep.move_to(to.expect("a waypoint")).unwrap();
            }
            assert_eq!(ep.status(), Some(Status::GoalReached), "{kind}");
            assert!(
                by_slot * 2 > ep.steps(),
                "{kind}: {by_slot} of {} by slot",
                ep.steps()
            );
            assert!(last_by_goal_slot || ep.goal().is_some_and(|g| g == ep.robot()));
        }
    }
}
