//! Exploration and navigation on small hand-made worlds.

use cogniplan::map::{Cell, OccupancyGrid, Pos};
use cogniplan::plan::{Status, Task, make_planner};
use cogniplan::sim::{Episode, EpisodeConfig, World};

/// Two rooms joined by a door, with an outer wall.
fn two_rooms() -> World {
    let (w, h) = (120, 60);
    let mut g = OccupancyGrid::filled(w, h, 0.4, [0.0, 0.0], Cell::Free).unwrap();
    for x in 0..w as i32 {
        g.set(Pos::new(x, 0), Cell::Occupied);
        g.set(Pos::new(x, h as i32 - 1), Cell::Occupied);
    }
    for y in 0..h as i32 {
        g.set(Pos::new(0, y), Cell::Occupied);
        g.set(Pos::new(w as i32 - 1, y), Cell::Occupied);
        if !(25..32).contains(&y) {
            g.set(Pos::new(60, y), Cell::Occupied);
            g.set(Pos::new(61, y), Cell::Occupied);
        }
    }
    World {
        name: "two_rooms".into(),
        kind: "room".into(),
        grid: g,
        start: Pos::new(10, 10),
        goal: Some(Pos::new(110, 50)),
    }
}

#[test]
fn classic_explorers_finish_two_rooms() {
    for name in ["nearest", "utility"] {
        let mut ep = Episode::new(two_rooms(), EpisodeConfig::new(Task::Explore)).unwrap();
        let mut p = make_planner(name, Task::Explore).unwrap();
        let (out, lat) = ep.run(p.as_mut()).unwrap();
        assert_eq!(out.status, Status::ExplorationComplete, "{name}: {out:?}");
        assert!(out.explored_rate > 0.99, "{name}: {out:?}");
        assert_eq!(lat.len(), out.steps);
        eprintln!("{name}: {out:?}");
    }
}

#[test]
fn classic_navigators_reach_the_goal() {
    for name in ["astar", "dstar"] {
        let mut ep = Episode::new(two_rooms(), EpisodeConfig::new(Task::Navigate)).unwrap();
        let mut p = make_planner(name, Task::Navigate).unwrap();
        let (out, _) = ep.run(p.as_mut()).unwrap();
        assert_eq!(out.status, Status::GoalReached, "{name}: {out:?}");
        eprintln!("{name}: {out:?}");
    }
}
