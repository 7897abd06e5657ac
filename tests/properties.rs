//! Property tests: sensor wall penetration, line-of-sight symmetry, collision-free graph edges,
//! planners driving only through known free cells.

use cogniplan::graph::{BeliefGraph, GraphParams};
use cogniplan::map::los::{Blocking, line_of_sight, walk_line};
use cogniplan::map::{Cell, OccupancyGrid, Pos};
use cogniplan::plan::{Status, Task, make_planner};
use cogniplan::sim::worlds::{WorldSpec, generate};
use cogniplan::sim::{Episode, EpisodeConfig, LayoutKind, Lidar};
use proptest::prelude::*;

/// A random grid: each cell occupied with probability `p_occ` (from a seed).
fn random_grid(w: usize, h: usize, seed: u64, p_occ: f64) -> OccupancyGrid {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let cells = (0..w * h)
        .map(|_| {
            if rng.r#gen::<f64>() < p_occ {
                Cell::Occupied
            } else {
                Cell::Free
            }
        })
        .collect();
    OccupancyGrid::from_cells(w, h, 0.4, [0.0, 0.0], cells).unwrap()
}

fn kind_of(i: u8) -> LayoutKind {
    LayoutKind::ALL[i as usize % 3]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Along every ray, nothing is revealed behind the first wall beyond its first 9 cells: a
    /// revealed cell has at most 9 occupied cells before it on its ray, and no free cell after an
    /// occupied one.
    #[test]
    fn sensor_never_reveals_behind_nine_wall_cells(seed in 0u64..10_000, p in 0.02f64..0.5, x in 0i32..60, y in 0i32..60) {
        let truth = random_grid(60, 60, seed, p);
        let origin = Pos::new(x, y);
        prop_assume!(truth.at(origin) == Cell::Free);
        let lidar = Lidar::default();
        let mut belief = truth.like(Cell::Unknown);
        lidar.scan(&truth, &mut belief, origin);
        // Every revealed cell must be explained by some ray that reaches it legally.
        let mut legal = truth.like(Cell::Unknown);
        for end in lidar.endpoints(origin) {
            let mut walls = 0;
            let mut seen_wall = false;
            walk_line(origin, end, |p| {
                if !truth.contains(p) || p == end { return false; }
                let c = truth.at(p);
                if c == Cell::Occupied { walls += 1; seen_wall = true; if walls > 9 { return false; } }
                else if seen_wall { return false; }
                legal.set(p, c);
                true
            });
        }
        for p in truth.positions() {
            let b = belief.at(p);
            if b != Cell::Unknown {
                prop_assert_eq!(b, truth.at(p), "revealed value differs from truth at {:?}", p);
                prop_assert!(legal.at(p) != Cell::Unknown, "cell {:?} revealed behind a wall", p);
            }
        }
    }

    /// Line of sight is symmetric, on grids mixing all three cell states.
    #[test]
    fn line_of_sight_is_symmetric(seed in 0u64..10_000, ax in 0i32..40, ay in 0i32..40, bx in 0i32..40, by in 0i32..40) {
        let mut g = random_grid(40, 40, seed, 0.15);
        let u = random_grid(40, 40, seed ^ 77, 0.2);
        for p in u.positions() { if u.at(p) == Cell::Occupied { g.set(p, Cell::Unknown); } }
        let (a, b) = (Pos::new(ax, ay), Pos::new(bx, by));
        for mode in [Blocking::OccupiedOrUnknown, Blocking::Occupied] {
            prop_assert_eq!(line_of_sight(&g, a, b, mode), line_of_sight(&g, b, a, mode));
        }
    }

    /// Every belief-graph edge is collision-free in the belief, at every step of an episode, and the
    /// planners only move along straight lines of known free cells.
    #[test]
    fn edges_and_moves_stay_in_known_free_space(seed in 0u64..5_000, k in 0u8..3, utility in any::<bool>()) {
        let world = generate(&WorldSpec::new(kind_of(k), seed).with_size(120, 120)).unwrap();
        let mut ep = Episode::new(world, EpisodeConfig::new(Task::Explore)).unwrap();
        let mut planner = make_planner(if utility { "utility" } else { "nearest" }, Task::Explore).unwrap();
        let mut steps = 0;
        while !ep.is_done() && steps < 60 {
            let g = ep.graph().unwrap();
            for n in g.nodes() {
                prop_assert_eq!(ep.belief().at(n.cell), Cell::Free);
                for m in n.neighbours() {
                    prop_assert!(line_of_sight(ep.belief(), n.cell, g.node(m).cell, Blocking::OccupiedOrUnknown));
                }
            }
            let d = planner.plan(&ep.context()).unwrap();
            if let Some(w) = d.waypoint {
                prop_assert!(line_of_sight(ep.belief(), ep.robot(), w, Blocking::OccupiedOrUnknown));
            }
            ep.apply(&d).unwrap();
            steps += 1;
        }
    }

    /// Navigation planners only drive through known free cells, although they plan through unknown.
    #[test]
    fn navigators_drive_only_through_known_free_cells(seed in 0u64..5_000, k in 0u8..3, dstar in any::<bool>()) {
        let mut world = generate(&WorldSpec::new(kind_of(k), seed).with_size(120, 120)).unwrap();
        cogniplan::sim::load::ensure_reachable_goal(&mut world, seed);
        prop_assume!(world.goal.is_some());
        let mut ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).unwrap();
        let mut planner = make_planner(if dstar { "dstar" } else { "astar" }, Task::Navigate).unwrap();
        while !ep.is_done() {
            let d = planner.plan(&ep.context()).unwrap();
            if let Some(w) = d.waypoint {
                prop_assert!(line_of_sight(ep.belief(), ep.robot(), w, Blocking::OccupiedOrUnknown));
            }
            ep.apply(&d).unwrap();
        }
        prop_assert_eq!(ep.status(), Some(Status::GoalReached));
    }
}

#[test]
fn belief_graph_builds_from_a_scan() {
    let world = generate(&WorldSpec::new(LayoutKind::Outdoor, 3)).unwrap();
    let mut belief = world.grid.like(Cell::Unknown);
    Lidar::default().scan(&world.grid, &mut belief, world.start);
    let mut g = BeliefGraph::new(&belief, world.start, GraphParams::for_resolution(0.4));
    g.update(&belief, world.start);
    assert!(g.len() > 5);
    assert!(g.node_at(world.start).is_some());
    assert!(g.has_utility());
    // Utilities are 0 or above the minimum.
    assert!(g.nodes().iter().all(|n| n.utility == 0 || n.utility > 2));
}
