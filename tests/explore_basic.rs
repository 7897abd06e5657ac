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

#[test]
fn a_run_cut_short_stops_after_its_decisions_and_resumes_to_the_same_end() {
    let mut whole = Episode::new(two_rooms(), EpisodeConfig::new(Task::Explore)).unwrap();
    let mut p = make_planner("nearest", Task::Explore).unwrap();
    let (full, _) = whole.run(p.as_mut()).unwrap();
    assert!(full.steps > 3, "{full:?}");

    let mut cut = Episode::new(two_rooms(), EpisodeConfig::new(Task::Explore)).unwrap();
    let (part, lat) = cut.run_for(p.as_mut(), Some(3)).unwrap();
    assert_eq!((part.steps, lat.len()), (3, 3));
    assert_eq!(part.status, Status::Moving);
    assert!(!cut.is_done());
    // `nearest` decides from the state alone, so going on ends where the whole run ended.
    let (rest, _) = cut.run_for(p.as_mut(), None).unwrap();
    assert_eq!((rest.status, rest.steps), (full.status, full.steps));
    assert!((rest.travel_m - full.travel_m).abs() < 1e-9);
    // A limit beyond the end changes nothing.
    let mut long = Episode::new(two_rooms(), EpisodeConfig::new(Task::Explore)).unwrap();
    let (same, _) = long.run_for(p.as_mut(), Some(full.steps + 10)).unwrap();
    assert_eq!((same.status, same.steps), (full.status, full.steps));
}
