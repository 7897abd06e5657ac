//! D* Lite's incremental path costs equal A* replanned from scratch on the same sequence of maps.

use cogniplan::plan::astar::OptimisticAstar;
use cogniplan::plan::dstar_lite::DStarLitePlanner;
use cogniplan::plan::{Planner, Status, Task};
use cogniplan::sim::worlds::{WorldSpec, generate};
use cogniplan::sim::{Episode, EpisodeConfig, LayoutKind};

#[test]
fn dstar_lite_costs_equal_astar_replanning() {
    let mut compared = 0;
    for (i, kind) in LayoutKind::ALL.into_iter().enumerate() {
        for seed in 0..4u64 {
            let mut world = generate(&WorldSpec::new(kind, 500 + seed + 10 * i as u64)).unwrap();
            cogniplan::sim::load::ensure_reachable_goal(&mut world, seed);
            let mut ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).unwrap();
            let mut dstar = DStarLitePlanner::default();
            let mut astar = OptimisticAstar::default();
            while !ep.is_done() {
                let d = dstar.plan(&ep.context()).unwrap();
                let a = astar.solve(&ep.context()).unwrap();
                let dcost = dstar.state().and_then(|s| s.cost_to_goal());
                assert_eq!(
                    dcost,
                    a.as_ref().map(|(_, c)| *c),
                    "{kind} seed {seed} step {}",
                    ep.steps()
                );
                compared += 1;
                ep.apply(&d).unwrap();
            }
            assert_eq!(ep.status(), Some(Status::GoalReached), "{kind} seed {seed}");
        }
    }
    assert!(compared > 100, "only {compared} comparisons");
}
