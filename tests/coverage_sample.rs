//! A small sample of the bench's coverage goal, as a behaviour check: nearest and utility explore
//! at least 99% of the free area without hitting the step limit, and both navigators reach the
//! goal, on generated maps of every kind (the full 50-per-kind runs are `cogniplan bench`, see
//! README).

use cogniplan::bench::run_one;
use cogniplan::plan::{Status, Task};
use cogniplan::sim::load::{expand_map_set, select_maps};

#[test]
fn classic_planners_cover_generated_maps() {
    let maps = expand_map_set("generated:all:3:2000").unwrap();
    for m in &maps {
        for p in ["nearest", "utility"] {
            let r = run_one(m, p, Task::Explore, None, 0, &Default::default()).unwrap();
            assert!(
                r.explored_rate >= 0.99,
                "{} {p}: explored {:.4} ({:?})",
                r.map,
                r.explored_rate,
                r.status
            );
            assert_ne!(r.status, Status::StepLimit, "{} {p}", r.map);
        }
        for p in ["astar", "dstar"] {
            let r = run_one(m, p, Task::Navigate, None, 0, &Default::default()).unwrap();
            assert_eq!(r.status, Status::GoalReached, "{} {p}", r.map);
        }
    }
}

/// The dungeon training maps, when present: a few of them.
#[test]
fn classic_planners_cover_dungeon_maps_when_present() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/dungeon/train");
    if !std::path::Path::new(dir).is_dir() {
        eprintln!("skipping: {dir} is absent");
        return;
    }
    for m in select_maps(dir, 0, Some(3)).unwrap() {
        for p in ["nearest", "utility"] {
            let r = run_one(&m, p, Task::Explore, None, 0, &Default::default()).unwrap();
            assert!(
                r.explored_rate >= 0.99,
                "{} {p}: {:.4}",
                r.map,
                r.explored_rate
            );
            assert_ne!(r.status, Status::StepLimit, "{} {p}", r.map);
        }
    }
}
