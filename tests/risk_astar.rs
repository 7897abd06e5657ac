//! Risk-weighted A* (`risk+astar`) with the committed generator through the real ONNX Runtime:
//! it reaches the goal on generated maps of every kind, and at weight 0 it drives optimistic A*'s
//! route exactly (the predictions then change nothing).

use cogniplan::plan::registry::{Models, build_planner};
use cogniplan::plan::risk::RiskAstar;
use cogniplan::plan::{Planner, Status, Task};
use cogniplan::sim::worlds::{WorldSpec, generate};
use cogniplan::sim::{Episode, EpisodeConfig, LayoutKind};
use std::path::PathBuf;

fn models() -> Models {
    let dir = std::env::var_os("COGNIPLAN_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models")));
    Models::load(&dir, 1)
}

#[test]
fn risk_weighted_astar_reaches_the_goal_and_is_optimistic_astar_at_weight_zero() {
    let models = models();
    for kind in LayoutKind::ALL {
        let spec = WorldSpec::new(kind, 41).with_size(120, 120);
        let world = generate(&spec).unwrap();
        let run = |p: &mut dyn Planner| {
            let mut ep = Episode::new(world.clone(), EpisodeConfig::new(Task::Navigate)).unwrap();
            let (out, _) = ep.run(p).unwrap();
            assert_eq!(
                out.status,
                Status::GoalReached,
                "{kind:?} {}: {out:?}",
                p.name()
            );
            out
        };
        let mut risk = build_planner("risk+astar-z1", Task::Navigate, &models).unwrap();
        let r = run(risk.as_mut());
        let decisions = risk.stage_times().map_or(0, |t| t.decisions);
        assert!(
            (r.steps..=r.steps + 1).contains(&decisions),
            "{decisions} decisions"
        );
        let mut astar = build_planner("astar", Task::Navigate, &models).unwrap();
        let a = run(astar.as_mut());
        let mut flat = RiskAstar::new(models.generator.clone().unwrap(), 1);
        flat.weight = 0.0;
        let f = run(&mut flat);
        assert_eq!((f.travel_m, f.steps), (a.travel_m, a.steps), "{kind:?}");
    }
}
