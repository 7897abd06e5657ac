//! The learned planner's policy through the real ONNX Runtime: the committed `models/explore.onnx`
//! gives the training code's log-probabilities on recorded observations, model errors are clear,
//! and an episode with the committed model completes.

use cogniplan::map::Pos;
use cogniplan::plan::learned::{
    Learned, NAV_MIN_CONFIDENCE, NAV_TRUST_SLACK, NAV_TRUSTED_CONFIDENCE,
};
use cogniplan::plan::registry::{Models, build_planner};
use cogniplan::plan::risk::RiskAstar;
use cogniplan::plan::{Planner, StageTimes, Status, Task};
use cogniplan::policy::{PolicyError, PolicyModel};
use cogniplan::sim::worlds::{WorldSpec, generate};
use cogniplan::sim::{Episode, EpisodeConfig, EpisodeOutcome, LayoutKind};
use std::path::PathBuf;

fn models() -> PathBuf {
    std::env::var_os("COGNIPLAN_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models")))
}

#[test]
fn corrupted_or_missing_policy_is_a_clear_error() {
    let e = PolicyModel::from_bytes(b"\x08\x07not ONNX", "broken.onnx", 1).unwrap_err();
    assert!(
        matches!(e, PolicyError::Model { .. }) && e.to_string().contains("broken.onnx"),
        "{e}"
    );
    let e =
        PolicyModel::from_file(std::path::Path::new("/nonexistent/explore.onnx"), 1).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/explore.onnx"), "{e}");
    // The generator model is an ONNX file but not a policy: named inputs are checked.
    let e = PolicyModel::from_file(&models().join("generator.onnx"), 1).unwrap_err();
    assert!(e.to_string().contains("no input 'node_inputs'"), "{e}");
}

/// Recorded observations (`NAME_golden.bin/.json`, written by export_policy.py with PyTorch's
/// log-probabilities): ONNX Runtime from Rust gives the same numbers and the same action.
fn rust_policy_equals_pytorch(name: &str) {
    let dir = models();
    let p = PolicyModel::from_file(&dir.join(format!("{name}.onnx")), 1).unwrap();
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join(format!("{name}_golden.json"))).unwrap())
            .unwrap();
    let blob = std::fs::read(dir.join(format!("{name}_golden.bin"))).unwrap();
    let samples = meta["samples"].as_array().unwrap();
    assert!(!samples.is_empty());
    for s in samples {
        let (n, f) = (
            s["n"].as_u64().unwrap() as usize,
            s["f"].as_u64().unwrap() as usize,
        );
        let mut at = s["offset"].as_u64().unwrap() as usize;
        let mut take = |len: usize| {
            let b = &blob[at..at + len];
            at += len;
            b
        };
        let f32s = |b: &[u8]| -> Vec<f32> {
            b.chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                .collect()
        };
        let i64s = |b: &[u8]| -> Vec<i64> {
            b.chunks_exact(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
                .collect()
        };
        let x = f32s(take(n * f * 4));
        let pad = take(n).to_vec();
        let edge = take(n * n).to_vec();
        let cur = i64s(take(8))[0];
        let slots = i64s(take(25 * 8));
        let epm = take(25).to_vec();
        let want = f32s(take(25 * 4));
        let got = p
            .run_raw(n, f, x, pad, edge, cur, slots, epm.clone())
            .unwrap();
        let valid: Vec<usize> = (0..25).filter(|&k| epm[k] == 0).collect();
        let worst = valid
            .iter()
            .map(|&k| (got[k] - want[k]).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "max abs diff {worst}");
        let argmax = |v: &[f32]| {
            valid
                .iter()
                .copied()
                .max_by(|&a, &b| v[a].total_cmp(&v[b]))
                .unwrap()
        };
        assert_eq!(argmax(&got), argmax(&want));
        assert_eq!(argmax(&got) as u64, s["argmax"].as_u64().unwrap());
    }
}

#[test]
fn rust_exploration_policy_equals_pytorch_on_recorded_observations() {
    rust_policy_equals_pytorch("explore");
}

/// The committed model explores a generated map to completion (|Z| = 1 to keep the test short;
/// the oscillation guard is on, as in every run).
#[test]
fn an_episode_with_the_committed_model_completes() {
    let models = Models::load(&models(), 1);
    let spec = WorldSpec::new(LayoutKind::Tunnel, 1_000_001)
        .with_size(120, 120)
        .without_goal();
    let mut ep = Episode::new(generate(&spec).unwrap(), EpisodeConfig::new(Task::Explore)).unwrap();
    let mut p = build_planner("cogniplan-z1", Task::Explore, &models).unwrap();
    let (out, _) = ep.run(p.as_mut()).unwrap();
    assert_eq!(out.status, Status::ExplorationComplete, "{out:?}");
    assert!(out.explored_rate > 0.95, "{out:?}");
}

/// With the committed models an unknown planner's message lists the model-backed planners too.
#[test]
fn an_unknown_planner_is_answered_with_every_available_one() {
    let models = Models::load(&models(), 1);
    let e = build_planner("bogus", Task::Navigate, &models)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert_eq!(
        e,
        "unknown planner 'bogus' (available: astar, dstar, inpaint+astar, risk+astar, cogniplan; \
         a model-backed one takes -zN for |Z| = N layouts)"
    );
}

/// Regression: on generated outdoor 1 000 011 (250x250) the model committed then (bc3 alone)
/// looped A-B-A-B for 900 steps at 99.97% explored: safe mode followed its guidepost one node,
/// then left the path (its next node was predicted) to the policy, which went back. Safe mode
/// now hands a path it cannot follow to nearest frontier, and the episode completes (the
/// committed bc3 + bc5 ensemble keeps the check on that map).
#[test]
fn safe_mode_breaks_the_loop_on_outdoor_1000011() {
    let models = Models::load(&models(), 1);
    let spec = WorldSpec::new(LayoutKind::Outdoor, 1_000_011).without_goal();
    let mut ep = Episode::new(generate(&spec).unwrap(), EpisodeConfig::new(Task::Explore)).unwrap();
    let mut p = build_planner("cogniplan-z1", Task::Explore, &models).unwrap();
    let (out, _) = ep.run(p.as_mut()).unwrap();
    assert_eq!(out.status, Status::ExplorationComplete, "{out:?}");
    assert!(out.steps < 400, "{out:?}");
}

#[test]
fn rust_navigation_policy_equals_pytorch_on_recorded_observations() {
    rust_policy_equals_pytorch("navigate");
}

/// The committed navigation model reaches the goal on generated maps of every kind (|Z| = 1).
#[test]
fn a_navigation_episode_with_the_committed_model_reaches_the_goal() {
    let models = Models::load(&models(), 1);
    for kind in [LayoutKind::Room, LayoutKind::Tunnel, LayoutKind::Outdoor] {
        let spec = WorldSpec::new(kind, 1_000_002).with_size(120, 120);
        let mut ep =
            Episode::new(generate(&spec).unwrap(), EpisodeConfig::new(Task::Navigate)).unwrap();
        let mut p = build_planner("cogniplan-z1", Task::Navigate, &models).unwrap();
        let (out, _) = ep.run(p.as_mut()).unwrap();
        assert_eq!(out.status, Status::GoalReached, "{kind:?}: {out:?}");
    }
}

/// Regression: on generated room 900 002 (a validation map, 250x250) the navigation policy came
/// back to cells it had left and took 676.7 m at |Z| = 1 (optimistic A*: 377.4 m) while safe mode
/// waited for a third arrival. Safe mode now starts on the second arrival at a cell: 471.5 m.
#[test]
fn navigation_safe_mode_starts_when_the_robot_comes_back() {
    let models = Models::load(&models(), 1);
    let world = generate(&WorldSpec::new(LayoutKind::Room, 900_002)).unwrap();
    let astar = build_planner("astar", Task::Navigate, &models).unwrap();
    // The confidence gate off: the revisit rule alone.
    let cogniplan = navigation_planner(&models, 0.0);
    let mut travel = Vec::new();
    for mut p in [astar, Box::new(cogniplan) as Box<dyn Planner>] {
        let mut ep = Episode::new(world.clone(), EpisodeConfig::new(Task::Navigate)).unwrap();
        let (out, _) = ep.run(p.as_mut()).unwrap();
        assert_eq!(out.status, Status::GoalReached, "{}: {out:?}", p.name());
        travel.push(out.travel_m);
    }
    assert!(
        travel[1] < 1.5 * travel[0],
        "cogniplan-z1 {:.1} m against astar {:.1} m",
        travel[1],
        travel[0]
    );
}

/// Regression: on validation room 900 017 `risk+astar` turns back at step 9 (a second arrival at
/// a cell, so `cogniplan` enters safe mode). Safe mode used to follow the guidepost, the
/// optimistic shortest path through predicted space, back into the unknown `risk+astar` had just
/// turned away from: 170.0 m against `risk+astar`'s 136.5 at |Z| = 4. With risk-weighted A* behind
/// it, navigation's safe mode hands the steps to it at once.
#[test]
fn navigation_safe_mode_hands_to_risk_weighted_astar() {
    let models = Models::load(&models(), 1);
    let world = generate(&WorldSpec::new(LayoutKind::Room, 900_017)).unwrap();
    let mut risk = build_planner("risk+astar", Task::Navigate, &models).unwrap();
    let mut ep = Episode::new(world.clone(), EpisodeConfig::new(Task::Navigate)).unwrap();
    let (alone, _) = ep.run(risk.as_mut()).unwrap();
    let mut cogniplan = Learned::new(
        Task::Navigate,
        models.navigate.clone().unwrap(),
        models.generator.clone(),
        4,
    )
    .unwrap();
    let mut ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).unwrap();
    let (out, _) = ep.run(&mut cogniplan).unwrap();
    assert_eq!(out.status, Status::GoalReached, "{out:?}");
    assert!(counts(&cogniplan).safe_steps > 0, "safe mode ran");
    assert!(
        out.travel_m <= alone.travel_m + 1.0,
        "cogniplan {:.1} m against risk+astar {:.1} m",
        out.travel_m,
        alone.travel_m
    );
}

/// Who decided a learned planner's steps this episode (its stage-time counts).
fn counts(p: &Learned) -> StageTimes {
    p.stage_times()
        .expect("the learned planner reports stage times")
}

/// The committed navigation policy at |Z| = 1 with the confidence gate at `min_confidence`.
fn navigation_planner(models: &Models, min_confidence: f32) -> Learned {
    let mut p = Learned::new(
        Task::Navigate,
        models.navigate.clone().unwrap(),
        models.generator.clone(),
        1,
    )
    .unwrap();
    p.min_confidence = min_confidence;
    p
}

/// A planner for `task` with the committed navigation policy at |Z| = 1 and the task's defaults.
fn default_planner(models: &Models, task: Task) -> Learned {
    Learned::new(
        task,
        models.navigate.clone().unwrap(),
        models.generator.clone(),
        1,
    )
    .unwrap()
}

/// A navigation episode on a small validation room (900 003, 120x120) that reaches the goal.
fn run_small_room(p: &mut dyn Planner) -> EpisodeOutcome {
    let world = generate(&WorldSpec::new(LayoutKind::Room, 900_003).with_size(120, 120)).unwrap();
    let mut ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).unwrap();
    let (out, _) = ep.run(p).unwrap();
    assert_eq!(out.status, Status::GoalReached, "{}: {out:?}", p.name());
    out
}

/// The confidence gate: navigation with predictions starts at [`NAV_TRUSTED_CONFIDENCE`] (without
/// predictions at [`NAV_MIN_CONFIDENCE`], exploration at 0); a gate no probability reaches hands
/// every decision to the classic planner, risk-weighted A* on the same predictions, and drives
/// its route exactly; a gate of 0 hands none. (With the trust region the probability is the
/// policy's renormalised over the slots in the region, so a lone slot there has probability 1.)
#[test]
fn the_confidence_gate_hands_unsure_navigation_steps_to_risk_weighted_astar() {
    let models = Models::load(&models(), 1);
    let default = |task| default_planner(&models, task).min_confidence;
    assert_eq!(default(Task::Navigate), NAV_TRUSTED_CONFIDENCE);
    assert_eq!(default(Task::Explore), 0.0);
    let blind = Learned::new(Task::Navigate, models.navigate.clone().unwrap(), None, 0).unwrap();
    assert_eq!(blind.min_confidence, NAV_MIN_CONFIDENCE);
    let risk = run_small_room(
        build_planner("risk+astar-z1", Task::Navigate, &models)
            .unwrap()
            .as_mut(),
    );
    let mut always = navigation_planner(&models, 1.5);
    let deferred = run_small_room(&mut always);
    assert_eq!(deferred.travel_m, risk.travel_m);
    assert_eq!(deferred.steps, risk.steps);
    assert_eq!(counts(&always).deferred_steps, risk.steps);
    let mut never = navigation_planner(&models, 0.0);
    run_small_room(&mut never);
    assert_eq!(counts(&never).deferred_steps, 0);
}

/// The trust region: navigation starts at [`NAV_TRUST_SLACK`] (exploration has none). With the
/// gate open (the policy sure of every step), a region that holds no route (slack −1) hands every
/// step to risk-weighted A* and drives its route exactly; with no region nothing is replaced, and
/// a region that holds every route gives the same episode as none.
#[test]
fn the_trust_region_replaces_policy_steps_off_the_near_best_routes() {
    let models = Models::load(&models(), 1);
    let default = |task| default_planner(&models, task).trust_slack;
    assert_eq!(default(Task::Navigate), Some(NAV_TRUST_SLACK));
    assert_eq!(default(Task::Explore), None);
    let risk = run_small_room(
        build_planner("risk+astar-z1", Task::Navigate, &models)
            .unwrap()
            .as_mut(),
    );
    let mut closed = navigation_planner(&models, 0.0);
    closed.trust_slack = Some(-1.0);
    let vetoed = run_small_room(&mut closed);
    assert_eq!(vetoed.travel_m, risk.travel_m);
    assert_eq!(vetoed.steps, risk.steps);
    assert_eq!(
        counts(&closed).vetoed_steps + counts(&closed).safe_steps,
        risk.steps
    );
    assert!(counts(&closed).vetoed_steps > 0);
    // The bench's counts of who decided: every step is counted once.
    let counted =
        |t: &StageTimes| t.policy_steps + t.deferred_steps + t.vetoed_steps + t.safe_steps;
    let t = closed.stage_times().unwrap();
    assert_eq!(t.policy_steps, 0);
    assert_eq!(counted(&t), risk.steps);
    assert!(t.policy_runs >= t.vetoed_steps);
    let mut open = navigation_planner(&models, 0.0);
    open.trust_slack = None;
    let free = run_small_room(&mut open);
    assert_eq!(counts(&open).vetoed_steps, 0);
    let t = open.stage_times().unwrap();
    assert!(t.policy_steps > 0);
    assert_eq!(counted(&t), free.steps);
    // A region wide enough to hold every route changes no choice.
    let mut wide = navigation_planner(&models, 0.0);
    wide.trust_slack = Some(1e9);
    let all = run_small_room(&mut wide);
    assert_eq!((all.travel_m, all.steps), (free.travel_m, free.steps));
    assert_eq!(counts(&wide).vetoed_steps, 0);
    // At slack 0 the open gate still leaves the policy only the slots on equally priced routes.
    let mut tight = navigation_planner(&models, 0.0);
    let tied = run_small_room(&mut tight);
    let t = tight.stage_times().unwrap();
    assert_eq!(t.deferred_steps, 0);
    assert_eq!(counted(&t), tied.steps);
    assert!(t.policy_steps > 0);
}

/// The privileged trust-region oracle (`region-oracle`, the headroom of the policy's choice):
/// it needs the ground truth and a slack that is a number >= 0 (so does `cogniplan:S`, in
/// navigation with predictions only); it counts every step once (its
/// own choice or risk-weighted A*'s); with a region that holds every route it follows the true
/// shortest route, so it is no longer than risk-weighted A* and optimistic A*, which do not see
/// the truth.
#[test]
fn the_region_oracle_reads_the_truth_and_bounds_the_policys_choice() {
    let models = Models::load(&models(), 1);
    for bad in [
        "region-oracle-z1:-0.1",
        "region-oracle-z1:wide",
        "region-oracle:NaN",
        "cogniplan:inf",
        "cogniplan-z0:0.1",
        "region-oracle-z1:famly",
    ] {
        let e = build_planner(bad, Task::Navigate, &models)
            .err()
            .map(|e| e.to_string());
        assert!(e.is_some_and(|e| e.contains("slack")), "{bad}");
    }
    assert!(build_planner("region-oracle", Task::Explore, &models).is_err());
    assert!(build_planner("cogniplan-z1:0.1", Task::Explore, &models).is_err());
    assert!(build_planner("cogniplan-z1:family", Task::Explore, &models).is_err());
    let world = generate(&WorldSpec::new(LayoutKind::Room, 900_003).with_size(120, 120)).unwrap();
    let ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).unwrap();
    let mut ctx = ep.context();
    ctx.truth = None;
    let mut p = build_planner("region-oracle-z1", Task::Navigate, &models).unwrap();
    let e = p
        .plan(&ctx)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("ground truth"), "{e}");

    let run = |name: &str| {
        let mut p = build_planner(name, Task::Navigate, &models).unwrap();
        let out = run_small_room(p.as_mut());
        (out, p.stage_times().unwrap_or_default())
    };
    let (tight, t) = run("region-oracle-z1");
    assert_eq!(
        t.policy_steps + t.deferred_steps + t.safe_steps,
        tight.steps
    );
    // `cogniplan:S` sets the policy's trust region: `:0` is the default slack.
    let (named, _) = run("cogniplan-z1:0");
    let (default, _) = run("cogniplan-z1");
    assert_eq!(
        (named.travel_m, named.steps),
        (default.travel_m, default.steps)
    );
    let (wide, t) = run("region-oracle-z1:1e9");
    assert!(t.policy_steps > 0);
    let (risk, _) = run("risk+astar-z1");
    let (astar, _) = run("astar");
    assert!(wide.travel_m <= risk.travel_m, "{wide:?} {risk:?}");
    assert!(wide.travel_m <= astar.travel_m, "{wide:?} {astar:?}");
}

/// The route-family trust region (`cogniplan:family`, `region-oracle:family`): at every state of
/// a risk-weighted A* episode it holds every step of the region at weight 1 (slack 0), and on
/// some states more; both names drive the small room episode to the goal, every step counted once.
#[test]
fn the_route_family_region_holds_the_risk_region_and_more() {
    let models = Models::load(&models(), 1);
    let generator = models.generator.clone().unwrap();
    let world = generate(&WorldSpec::new(LayoutKind::Room, 900_003).with_size(120, 120)).unwrap();
    let mut ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).unwrap();
    let mut one = RiskAstar::new(generator.clone(), 1);
    let mut family = RiskAstar::new(generator.clone(), 1);
    family.family = true;
    let (mut states, mut wider) = (0, 0);
    while !ep.is_done() {
        let ctx = ep.context();
        let g = ctx.graph.unwrap();
        let here = g.node(g.node_at(ctx.robot).unwrap());
        let vias: Vec<Pos> = here.neighbours().map(|n| g.node(n).cell).collect();
        let p = generator
            .predict_any(ctx.belief, ctx.robot, 1)
            .unwrap()
            .p_free;
        let narrow = one.trust_region(&ctx, &p, &vias, 0.0).unwrap().unwrap();
        let wide = family.trust_region(&ctx, &p, &vias, 0.0).unwrap().unwrap();
        assert!(
            narrow.iter().zip(&wide).all(|(&a, &b)| !a || b),
            "{narrow:?} {wide:?}"
        );
        let count = |r: &[bool]| r.iter().filter(|&&x| x).count();
        wider += usize::from(count(&wide) > count(&narrow));
        states += 1;
        let d = one.plan_on(&ctx, &p).unwrap();
        ep.apply(&d).unwrap();
    }
    assert!(states > 5 && wider > 0, "{wider} of {states} states wider");
    for name in ["cogniplan-z1:family", "region-oracle-z1:family"] {
        let mut p = build_planner(name, Task::Navigate, &models).unwrap();
        let out = run_small_room(p.as_mut());
        let t = p.stage_times().unwrap_or_default();
        let counted = t.policy_steps + t.deferred_steps + t.vetoed_steps + t.safe_steps;
        assert_eq!(counted, out.steps, "{name}");
    }
}
