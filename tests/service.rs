//! Integration tests of the planning service: real gRPC (tonic) and HTTP (axum) servers on
//! 127.0.0.1 ephemeral ports, driven by a tonic client and an HTTP client.

use cogniplan::service::CoreConfig;
use cogniplan::service::api;
use cogniplan::service::proto as pb;
use cogniplan::service::sample::{exploration_request, to_proto};
use cogniplan::service::server::{RunningServer, start};
use pb::planner_client::PlannerClient;
use pb::simulator_client::SimulatorClient;
use tokio::net::TcpListener;
use tonic::Code;
use tonic::transport::Channel;

async fn server(cfg: CoreConfig) -> RunningServer {
    let g = TcpListener::bind("127.0.0.1:0").await.expect("bind grpc");
    let h = TcpListener::bind("127.0.0.1:0").await.expect("bind http");
    start(cfg, Some(g), Some(h)).await.expect("server starts")
}

fn quick() -> CoreConfig {
    CoreConfig {
        no_models: true,
        ..CoreConfig::default()
    }
}

async fn grpc(s: &RunningServer) -> Channel {
    let addr = s.grpc_addr.expect("grpc address");
    Channel::from_shared(format!("http://{addr}"))
        .expect("uri")
        .connect()
        .await
        .expect("connect")
}

fn http(s: &RunningServer, path: &str) -> String {
    format!("http://{}{}", s.http_addr.expect("http address"), path)
}

/// POSTs `body` as JSON and decodes a 200 answer.
async fn post_json<B: serde::Serialize, R: serde::de::DeserializeOwned>(
    c: &reqwest::Client,
    url: String,
    body: &B,
) -> R {
    c.post(url)
        .json(body)
        .send()
        .await
        .expect("send")
        .error_for_status()
        .expect("200")
        .json()
        .await
        .expect("json")
}

/// The HTTP status of a GET.
async fn get_status(c: &reqwest::Client, url: String) -> u16 {
    c.get(url).send().await.expect("GET").status().as_u16()
}

fn request() -> api::PlanRequest {
    exploration_request("generated:room:1000000", 5, "nearest").expect("sample request")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_and_http_plan_on_a_generated_map() {
    let s = server(quick()).await;
    let req = request();
    let mut client = PlannerClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let mut msg = to_proto(&req);
    msg.extras = Some(pb::Extras {
        graph: true,
        ..Default::default()
    });
    let r = client.plan(msg).await.expect("plan").into_inner();
    assert_eq!(r.status, pb::Status::Moving as i32);
    let wp = r.waypoint.expect("a waypoint");
    let g = r.graph.expect("graph asked for");
    assert!(g.nodes.len() > 3, "graph has {} nodes", g.nodes.len());
    let robot = &g.nodes[g.robot_node as usize];
    let cell = r.waypoint_cell.expect("waypoint cell");
    let neighbour = robot.neighbours.iter().any(|&n| {
        let c = g.nodes[n as usize].cell.expect("cell");
        (c.x, c.y) == (cell.x, cell.y)
    });
    assert!(neighbour, "the waypoint is a graph neighbour of the robot");
    assert!(r.path.len() >= 2);
    let t = r.timings.expect("timings");
    assert!(t.total_ms > 0.0 && t.graph_ms > 0.0);

    // The same request over HTTP/JSON gives the same waypoint.
    let hr: api::PlanResponse =
        post_json(&reqwest::Client::new(), http(&s, "/v1/plan"), &req).await;
    assert_eq!(hr.status, "MOVING");
    let hw = hr.waypoint.expect("waypoint");
    assert!((hw.x - wp.x).abs() < 1e-9 && (hw.y - wp.y).abs() < 1e-9);
    s.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_whole_exploration_episode_through_the_simulator() {
    let s = server(quick()).await;
    let mut sim = SimulatorClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let reset = sim
        .reset(pb::ResetRequest {
            map_kind: "tunnel".into(),
            seed: 1_000_003,
            task: pb::Task::Explore as i32,
            ..Default::default()
        })
        .await
        .expect("reset")
        .into_inner();
    let st = reset.state.expect("state");
    let session = st.session.clone();
    assert!(!st.done);
    // Slot costs are distances to a goal: an exploration session has none.
    let e = sim
        .observe(pb::ObserveRequest {
            session: session.clone(),
            costs: true,
            ..Default::default()
        })
        .await
        .expect_err("no goal");
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().contains("costs"), "{}", e.message());
    // A few steps by observation slot (what a policy does), then the nearest planner to the end.
    let mut steps = 0;
    let mut total_reward = 0.0;
    for _ in 0..3 {
        let obs = sim
            .observe(pb::ObserveRequest {
                session: session.clone(),
                critic: true,
                belief: false,
                label: "oracle".into(),
                costs: false,
                ..Default::default()
            })
            .await
            .expect("observe")
            .into_inner();
        assert!(obs.slot_costs.is_empty(), "no costs unless asked");
        let label = obs.label_slot.expect("the oracle's label") as usize;
        let p = obs.policy.expect("policy observation");
        assert_eq!(p.edge_padding_mask[label], 0, "the label is a valid slot");
        let c = obs.critic.expect("critic observation");
        assert_eq!(p.node_inputs.len() as u32, p.max_nodes * p.feature_dim);
        assert_eq!(p.edge_mask.len() as u32, p.max_nodes * p.max_nodes);
        assert_eq!(p.current_edge.len(), 25);
        assert!(c.n_nodes >= p.n_nodes.min(1));
        let slot = (0..25)
            .find(|&k| p.edge_padding_mask[k] == 0)
            .expect("a valid slot");
        let r = sim
            .step(pb::StepRequest {
                session: session.clone(),
                action: Some(pb::step_request::Action::Slot(slot as u32)),
            })
            .await
            .expect("slot step")
            .into_inner()
            .state
            .expect("state");
        steps += 1;
        total_reward += r.reward;
        assert_eq!(r.steps, steps);
        if r.done {
            break;
        }
    }
    let mut last = None;
    for _ in 0..2000 {
        let r = sim
            .step(pb::StepRequest {
                session: session.clone(),
                action: Some(pb::step_request::Action::Planner("nearest".into())),
            })
            .await
            .expect("planner step")
            .into_inner()
            .state
            .expect("state");
        total_reward += r.reward;
        let done = r.done;
        last = Some(r);
        if done {
            break;
        }
    }
    let last = last.expect("stepped");
    assert!(last.done, "the episode ends");
    assert_eq!(last.status, pb::Status::ExplorationComplete as i32);
    assert!(last.explored_rate > 0.99, "explored {}", last.explored_rate);
    assert!(total_reward.is_finite());
    // Stepping a finished episode is a clear error; closing works once.
    let e = sim
        .step(pb::StepRequest {
            session: session.clone(),
            action: Some(pb::step_request::Action::Planner("nearest".into())),
        })
        .await
        .expect_err("episode over");
    assert_eq!(e.code(), Code::InvalidArgument);
    let closed = sim
        .close(pb::CloseRequest {
            session: session.clone(),
        })
        .await
        .expect("close")
        .into_inner();
    assert!(closed.closed);
    let e = sim
        .observe(pb::ObserveRequest {
            session,
            ..Default::default()
        })
        .await
        .expect_err("closed");
    assert_eq!(e.code(), Code::NotFound);
    s.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_navigation_episode_by_slot_through_the_simulator() {
    let s = server(quick()).await;
    let mut sim = SimulatorClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let reset = sim
        .reset(pb::ResetRequest {
            map_kind: "room".into(),
            seed: 1_000_005,
            task: pb::Task::Navigate as i32,
            ..Default::default()
        })
        .await
        .expect("reset")
        .into_inner();
    let goal = reset.goal.expect("the goal");
    let session = reset.state.expect("state").session;
    // Policy: the critic's guidepost (the true shortest path to the goal) where its next node is
    // an action, else one A* step.
    let (mut by_slot, mut last) = (0, None);
    for _ in 0..500 {
        let obs = sim
            .observe(pb::ObserveRequest {
                session: session.clone(),
                critic: true,
                belief: false,
                label: "oracle".into(),
                costs: true,
                ..Default::default()
            })
            .await
            .expect("observe")
            .into_inner();
        let label = obs.label_slot.expect("the oracle's label");
        let p = obs.policy.expect("navigation policy observation");
        // Slot costs: -1 exactly on invalid slots, and the cheapest slot is a step on a true
        // shortest route (checked below where the oracle follows the guidepost).
        let costs = &obs.slot_costs;
        assert_eq!(costs.len(), 25);
        for (k, &cost) in costs.iter().enumerate() {
            assert_eq!(
                p.edge_padding_mask[k] == 1,
                cost == -1.0,
                "slot {k}: {cost}"
            );
        }
        let best = (0..25)
            .filter(|&k| costs[k] >= 0.0)
            .map(|k| costs[k])
            .fold(f32::INFINITY, f32::min);
        // The goal's slot costs just the step: the distance on from the goal is 0.
        let robot = obs.state.as_ref().and_then(|s| s.robot).expect("robot");
        if let Some(k) = (0..25).find(|&k| {
            p.edge_padding_mask[k] == 0 && {
                let c = &p.cells[p.current_edge[k] as usize];
                (c.x, c.y) == (goal.x, goal.y)
            }
        }) {
            let step =
                f64::from(robot.x - goal.x).hypot(f64::from(robot.y - goal.y)) * reset.resolution;
            assert!(
                (f64::from(costs[k]) - step).abs() < 1e-3,
                "{} vs {step}",
                costs[k]
            );
        }
        let c = obs.critic.expect("navigation critic observation");
        assert_eq!((p.feature_dim, c.feature_dim), (9, 9));
        let f = p.feature_dim as usize;
        let goal_rows: Vec<usize> = (0..p.n_nodes as usize)
            .filter(|&k| p.cells[k].x == goal.x && p.cells[k].y == goal.y)
            .collect();
        assert_eq!(goal_rows.len(), 1, "the goal is one node");
        assert_eq!(
            p.node_inputs[goal_rows[0] * f + 8],
            0.0,
            "zero goal distance"
        );
        // The oracle follows the critic's guidepost where its next node is an action.
        let on_guidepost = |k: usize| c.node_inputs[c.current_edge[k] as usize * f + 5] == 1.0;
        if let Some(k) = (0..25).find(|&k| c.edge_padding_mask[k] == 0 && on_guidepost(k)) {
            assert_eq!(k as u32, label);
            assert!(
                costs[k] <= best + 1e-3,
                "guidepost step {} > {best}",
                costs[k]
            );
            by_slot += 1;
        }
        let action = pb::step_request::Action::Slot(label);
        let r = sim
            .step(pb::StepRequest {
                session: session.clone(),
                action: Some(action),
            })
            .await
            .expect("step")
            .into_inner()
            .state
            .expect("state");
        let done = r.done;
        last = Some(r);
        if done {
            break;
        }
    }
    let last = last.expect("stepped");
    assert_eq!(last.status, pb::Status::GoalReached as i32);
    assert_eq!(
        (last.robot.unwrap().x, last.robot.unwrap().y),
        (goal.x, goal.y)
    );
    assert!(
        by_slot * 2 > last.steps,
        "{by_slot} of {} steps by slot",
        last.steps
    );
    assert!(last.steps >= 3, "a real episode: {} steps", last.steps);
    eprintln!(
        "navigation: {} steps, {by_slot} by slot, {:.1} m",
        last.steps, last.travel_m
    );
    s.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stream_plan_keeps_the_robots_graph() {
    use cogniplan::plan::Task;
    use cogniplan::sim::load::{LoadOptions, load_world};
    use cogniplan::sim::{Episode, EpisodeConfig};
    let s = server(quick()).await;
    let mut client = PlannerClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    // The robot side: a simulated robot that sends its belief and pose, and drives to the answer.
    let world = load_world("generated:room:1000002", &LoadOptions::default()).expect("world");
    let mut ep = Episode::new(world, EpisodeConfig::new(Task::Explore)).expect("episode");
    let (tx, rx) = tokio::sync::mpsc::channel::<pb::PlanRequest>(1);
    let msg = |ep: &Episode| {
        let b = ep.belief();
        let w = b.cell_to_world(ep.robot());
        pb::PlanRequest {
            grid: Some(pb::Grid {
                width: b.width() as u32,
                height: b.height() as u32,
                resolution: b.resolution(),
                origin: Some(pb::Point { x: 0.0, y: 0.0 }),
                data: cogniplan::map::ros::to_ros_int8(b)
                    .into_iter()
                    .map(|v| v as u8)
                    .collect(),
                ..Default::default()
            }),
            pose: Some(pb::Pose {
                x: w[0],
                y: w[1],
                yaw: 0.0,
            }),
            task: pb::Task::Explore as i32,
            planner: "utility".into(),
            extras: Some(pb::Extras {
                graph: true,
                ..Default::default()
            }),
            ..Default::default()
        }
    };
    tx.send(msg(&ep)).await.expect("first message");
    let mut responses = client
        .stream_plan(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .expect("stream")
        .into_inner();
    let mut session = String::new();
    let mut nodes_seen = 0;
    for step in 0..25 {
        let r = responses
            .message()
            .await
            .expect("a response")
            .expect("not ended");
        if step == 0 {
            session = r.session.clone();
            assert!(!session.is_empty());
        }
        assert_eq!(r.session, session, "one session for the whole stream");
        let g = r.graph.expect("graph");
        assert!(
            g.nodes.len() >= nodes_seen,
            "the graph only grows: nodes are kept between messages"
        );
        nodes_seen = g.nodes.len();
        if r.status != pb::Status::Moving as i32 {
            break;
        }
        let c = r.waypoint_cell.expect("waypoint");
        ep.move_to(cogniplan::map::Pos::new(c.x, c.y))
            .expect("the waypoint is a legal move");
        tx.send(msg(&ep)).await.expect("next message");
    }
    assert!(ep.explored_rate() > 0.2, "explored {}", ep.explored_rate());
    drop(tx);
    // At most the answer to the last message is still on its way; then the stream ends cleanly.
    let mut pending = 0;
    while responses.message().await.expect("clean end").is_some() {
        pending += 1;
    }
    assert!(pending <= 1, "{pending} responses after the last message");
    s.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_readiness_metrics_and_openapi() {
    let s = server(quick()).await;
    let ch = grpc(&s).await;
    let mut health = tonic_health::pb::health_client::HealthClient::new(ch.clone());
    for svc in ["cogniplan.v1.Planner", "cogniplan.v1.Simulator"] {
        let r = health
            .check(tonic_health::pb::HealthCheckRequest {
                service: svc.into(),
            })
            .await
            .expect("health")
            .into_inner();
        assert_eq!(
            r.status,
            tonic_health::pb::health_check_response::ServingStatus::Serving as i32
        );
    }
    let info = PlannerClient::new(ch)
        .info(pb::InfoRequest {})
        .await
        .expect("info")
        .into_inner();
    assert!(info.explore_planners.contains(&"nearest".to_string()));
    assert!(!info.models[0].loaded, "models are off in this server");
    let c = reqwest::Client::new();
    assert_eq!(get_status(&c, http(&s, "/healthz")).await, 200);
    // Models disabled: not ready, and it says why.
    let r = c.get(http(&s, "/readyz")).send().await.expect("readyz");
    assert_eq!(r.status(), 503);
    assert!(r.text().await.expect("text").contains("models disabled"));
    // A request, then its counters and stage histograms.
    let _ = c
        .post(http(&s, "/v1/plan"))
        .json(&request())
        .send()
        .await
        .expect("plan");
    let m = c
        .get(http(&s, "/metrics"))
        .send()
        .await
        .expect("metrics")
        .text()
        .await
        .expect("text");
    assert!(m.contains("cogniplan_requests_total{op=\"plan\"} 1"), "{m}");
    assert!(
        m.contains("cogniplan_stage_seconds_bucket{stage=\"graph\""),
        "{m}"
    );
    assert!(
        m.contains("cogniplan_request_seconds_count{op=\"plan\"} 1"),
        "{m}"
    );
    let doc: serde_json::Value = c
        .get(http(&s, "/openapi.json"))
        .send()
        .await
        .expect("openapi")
        .json()
        .await
        .expect("json");
    assert!(doc["openapi"].as_str().is_some_and(|v| v.starts_with('3')));
    for p in [
        "/v1/plan",
        "/v1/predict",
        "/v1/streams/{session}",
        "/v1/simulator/step",
        "/healthz",
    ] {
        assert!(doc["paths"].get(p).is_some(), "OpenAPI lists {p}");
    }
    assert!(doc["components"]["schemas"].get("PlanRequest").is_some());
    s.shutdown().await.expect("clean shutdown");
}

/// `q` (extras.png) holds the cells of `p` (arrays): layouts exactly (255 free, 127 unknown, 1
/// occupied), P(free) as round(255 p); its arrays are empty.
fn same_as_png(p: &api::PredictionOut, q: &api::PredictionOut) {
    let grey = |png: &Option<Vec<u8>>| {
        let img = image::load_from_memory(png.as_deref().expect("a PNG")).expect("decodes");
        (img.width(), img.height(), img.into_luma8().into_raw())
    };
    assert_eq!(p.layouts.len(), q.layouts.len());
    assert_eq!(p.z, q.z);
    for (a, b) in p.layouts.iter().zip(&q.layouts) {
        assert!(b.data.is_empty());
        let (w, h, px) = grey(&b.png);
        assert_eq!((w, h), (a.width, a.height));
        let cells: Vec<i8> = px
            .iter()
            .map(|&v| match v {
                255 => 0,
                127 => -1,
                1 => 100,
                v => panic!("layout pixel {v}"),
            })
            .collect();
        assert_eq!(cells, a.data);
    }
    let (a, b) = (
        p.probability.as_ref().expect("P(free)"),
        q.probability.as_ref().expect("P(free) PNG"),
    );
    assert!(b.p_free.is_empty());
    let (w, h, px) = grey(&b.png);
    assert_eq!((w, h), (a.width, a.height));
    for (&v, &f) in px.iter().zip(&a.p_free) {
        assert_eq!(v, (f * 255.0).round() as u8);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn predictions_and_uncertainty_through_both_front_ends() {
    // The default configuration: the embedded generator.
    let s = server(CoreConfig::default()).await;
    let c = reqwest::Client::new();
    assert_eq!(get_status(&c, http(&s, "/readyz")).await, 200);
    let mut req = request();
    req.n_predictions = 4;
    req.extras = api::Extras {
        predictions: true,
        probability: true,
        ..Default::default()
    };
    let r: api::PlanResponse = post_json(&c, http(&s, "/v1/plan"), &req).await;
    assert_eq!(r.status, "MOVING");
    assert!(r.timings.predict_ms > 0.0);
    let p = r.prediction.expect("prediction");
    assert_eq!(p.layouts.len(), 4);
    assert_eq!(p.z.len(), 12);
    let known = req.grid.data.as_ref().expect("data");
    for l in &p.layouts {
        assert_eq!(l.data.len(), known.len());
        for (a, &k) in l.data.iter().zip(known) {
            match k {
                0 => assert_eq!(*a, 0, "known free stays free"),
                100 => assert_eq!(*a, 100, "known occupied stays occupied"),
                _ => {}
            }
        }
    }
    let prob = p.probability.clone().expect("P(free)");
    assert!(prob.p_free.iter().all(|v| (0.0..=1.0).contains(v)));
    assert!(
        prob.p_free.iter().any(|&v| v > 0.0 && v < 1.0),
        "some cells are uncertain"
    );
    // The same decision with extras.png: the layouts and P(free) as PNGs with the same cells.
    req.extras.png = true;
    let r: api::PlanResponse = post_json(&c, http(&s, "/v1/plan"), &req).await;
    let q = r.prediction.expect("prediction");
    same_as_png(&p, &q);

    // Predict over gRPC.
    let mut client = PlannerClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let m = to_proto(&req);
    let out = client
        .predict(pb::PredictRequest {
            grid: m.grid.clone(),
            pose: m.pose,
            n_predictions: 7,
            layouts: true,
            png: false,
        })
        .await
        .expect("predict")
        .into_inner();
    let pr = out.prediction.expect("prediction");
    assert_eq!(pr.layouts.len(), 7);
    assert_eq!(
        pr.probability.as_ref().expect("P(free)").p_free.len(),
        known.len()
    );
    // gRPC PNGs hold the same cells too.
    let png = client
        .predict(pb::PredictRequest {
            grid: m.grid,
            pose: m.pose,
            n_predictions: 7,
            layouts: true,
            png: true,
        })
        .await
        .expect("predict")
        .into_inner()
        .prediction
        .expect("prediction");
    let arrays = |p: &pb::Prediction, png: bool| api::PredictionOut {
        layouts: p
            .layouts
            .iter()
            .map(|l| api::GridOut {
                width: l.width,
                height: l.height,
                resolution: l.resolution,
                origin: api::Point::default(),
                data: l.data.iter().map(|&v| v as i8).collect(),
                png: png.then(|| l.png.clone()),
            })
            .collect(),
        z: p.z.clone(),
        probability: p.probability.as_ref().map(|m| api::ProbabilityMap {
            width: m.width,
            height: m.height,
            resolution: m.resolution,
            origin: api::Point::default(),
            p_free: m.p_free.clone(),
            png: png.then(|| m.png.clone()),
        }),
    };
    same_as_png(&arrays(&pr, false), &arrays(&png, true));
    let info = client
        .info(pb::InfoRequest {})
        .await
        .expect("info")
        .into_inner();
    assert!(info.models[0].loaded);
    assert_eq!(info.models[0].sha256.len(), 64);
    s.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_learned_planner_navigates_a_robot_to_its_goal_through_a_stream() {
    use cogniplan::map::Pos;
    use cogniplan::plan::{Status, Task};
    use cogniplan::service::sample::episode_request;
    use cogniplan::sim::load::{LoadOptions, ensure_reachable_goal, load_world};
    use cogniplan::sim::{Episode, EpisodeConfig};
    // The default configuration: the embedded generator and policies.
    let s = server(CoreConfig::default()).await;
    let c = reqwest::Client::new();
    let mut world = load_world("generated:room:1000005", &LoadOptions::default()).expect("world");
    ensure_reachable_goal(&mut world, 3);
    let mut ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).expect("episode");
    let ask = |ep: &Episode| {
        let mut r = episode_request(ep, "cogniplan");
        r.n_predictions = 4;
        r
    };
    // One stateless decision, over HTTP and gRPC alike.
    let one: api::PlanResponse = post_json(&c, http(&s, "/v1/plan"), &ask(&ep)).await;
    assert_eq!(one.status, "MOVING", "{one:?}");
    assert_eq!(one.planner, "cogniplan");
    let mut client = PlannerClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let g = client
        .plan(to_proto(&ask(&ep)))
        .await
        .expect("gRPC plan")
        .into_inner();
    assert_eq!(
        g.waypoint_cell.map(|w| (w.x, w.y)),
        one.waypoint_cell.as_ref().map(|w| (w.x, w.y))
    );
    // A stream: the robot moves to each waypoint and senses, until the episode ends.
    let mut r: api::PlanResponse = post_json(&c, http(&s, "/v1/streams"), &ask(&ep)).await;
    let session = r.session.clone();
    while !ep.is_done() {
        assert_eq!(r.status, "MOVING", "step {}: {r:?}", ep.steps());
        let w = r.waypoint_cell.expect("a waypoint");
        ep.move_to(Pos::new(w.x, w.y)).expect("a legal move");
        if !ep.is_done() {
            let url = http(&s, &format!("/v1/streams/{session}"));
            r = post_json(&c, url, &ask(&ep)).await;
        }
    }
    assert_eq!(ep.status(), Some(Status::GoalReached), "{:?}", ep.outcome());
    // At the goal (not a lattice node) the stream says so, and keeps saying so.
    for _ in 0..2 {
        let url = http(&s, &format!("/v1/streams/{session}"));
        let at: api::PlanResponse = post_json(&c, url, &ask(&ep)).await;
        assert_eq!(at.status, "GOAL_REACHED", "{at:?}");
    }
    s.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_grid_far_coarser_than_the_models_cells_is_refused_and_a_coarse_one_predicted() {
    let s = server(CoreConfig::default()).await;
    let c = reqwest::Client::new();
    let mut client = PlannerClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    // The sample request's grid at 0.4 m, relabelled: every cell and the pose keep their index.
    let at = |resolution: f64| {
        let mut r = request();
        let k = resolution / r.grid.resolution;
        r.grid.resolution = resolution;
        r.grid.origin = api::Point { x: 0.0, y: 0.0 };
        r.pose.x *= k;
        r.pose.y *= k;
        r.n_predictions = 2;
        r
    };
    // 10 m cells, the coarsest a grid may have: the model's 0.4 m copy would hold 625 times the
    // grid's cells, beyond its limit. Refused, not allocated.
    let huge = at(10.0);
    let cells = u64::from(huge.grid.width) * u64::from(huge.grid.height);
    assert!(625 * cells > 1 << 24, "{cells} cells");
    let r = c
        .post(http(&s, "/v1/plan"))
        .json(&huge)
        .send()
        .await
        .expect("send");
    assert_eq!(r.status(), 400);
    let body: api::ErrorBody = r.json().await.expect("error body");
    assert_eq!(body.field.as_deref(), Some("grid.resolution"), "{body:?}");
    assert!(body.message.contains("at most"), "{body:?}");
    let e = client
        .plan(to_proto(&huge))
        .await
        .expect_err("refused over gRPC too");
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(
        e.message().starts_with("grid.resolution:"),
        "{}",
        e.message()
    );
    // 1 m cells are predicted on a 0.4 m copy and mapped back: known cells kept.
    let mut coarse = at(1.0);
    coarse.extras.predictions = true;
    coarse.extras.probability = true;
    let r: api::PlanResponse = post_json(&c, http(&s, "/v1/plan"), &coarse).await;
    let p = r.prediction.expect("prediction");
    let known = coarse.grid.data.as_ref().expect("data");
    for l in &p.layouts {
        for (a, &k) in l.data.iter().zip(known) {
            if k != -1 {
                assert_eq!(i64::from(*a), k);
            }
        }
    }
    let prob = p.probability.expect("P(free)");
    assert!(prob.p_free.iter().any(|&v| v > 0.0 && v < 1.0));
    assert_eq!(get_status(&c, http(&s, "/healthz")).await, 200);
    s.shutdown().await.expect("clean shutdown");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn http_streams_and_grpc_reflection() {
    let s = server(quick()).await;
    let c = reqwest::Client::new();
    let req = request();
    let first: api::PlanResponse = post_json(&c, http(&s, "/v1/streams"), &req).await;
    assert!(!first.session.is_empty());
    let next: api::PlanResponse = post_json(
        &c,
        http(&s, &format!("/v1/streams/{}", first.session)),
        &req,
    )
    .await;
    assert_eq!(next.session, first.session);
    let closed: api::CloseResponse = c
        .delete(http(&s, &format!("/v1/streams/{}", first.session)))
        .send()
        .await
        .expect("close")
        .json()
        .await
        .expect("json");
    assert!(closed.closed);
    let gone = c
        .post(http(&s, &format!("/v1/streams/{}", first.session)))
        .json(&req)
        .send()
        .await
        .expect("after close");
    assert_eq!(gone.status(), 404);

    // Reflection lists both services.
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
    let mut rc = ServerReflectionClient::new(grpc(&s).await);
    let ask = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut answers = rc
        .server_reflection_info(tokio_stream::once(ask))
        .await
        .expect("reflection")
        .into_inner();
    let msg = answers
        .message()
        .await
        .expect("answer")
        .expect("one answer");
    let Some(MessageResponse::ListServicesResponse(list)) = msg.message_response else {
        panic!("unexpected reflection answer {msg:?}");
    };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    for want in [
        "cogniplan.v1.Planner",
        "cogniplan.v1.Simulator",
        "grpc.health.v1.Health",
    ] {
        assert!(names.iter().any(|n| n == want), "{want} in {names:?}");
    }
    s.shutdown().await.expect("clean shutdown");
}

/// Resets a simulator session and returns its id.
async fn reset(
    sim: &mut SimulatorClient<Channel>,
    kind: &str,
    seed: u64,
    task: pb::Task,
) -> String {
    reset_with(
        sim,
        pb::ResetRequest {
            map_kind: kind.into(),
            seed,
            task: task as i32,
            ..Default::default()
        },
    )
    .await
}

/// A new session from a full `ResetRequest`: its id.
async fn reset_with(sim: &mut SimulatorClient<Channel>, req: pb::ResetRequest) -> String {
    sim.reset(req)
        .await
        .expect("reset")
        .into_inner()
        .state
        .expect("state")
        .session
}

/// One Step decided by planner `name`.
async fn step_by(
    sim: &mut SimulatorClient<Channel>,
    session: &str,
    name: &str,
) -> Result<pb::EpisodeState, tonic::Status> {
    Ok(sim
        .step(pb::StepRequest {
            session: session.into(),
            action: Some(pb::step_request::Action::Planner(name.into())),
        })
        .await?
        .into_inner()
        .state
        .expect("state"))
}

/// One Observe asking for planner `name`'s label.
async fn labelled(
    sim: &mut SimulatorClient<Channel>,
    session: &str,
    name: &str,
) -> pb::ObserveResponse {
    sim.observe(pb::ObserveRequest {
        session: session.into(),
        label: name.into(),
        ..Default::default()
    })
    .await
    .expect("observe")
    .into_inner()
}

/// `Step(planner = "cogniplan")` runs the embedded learned planner inside the simulator (and it is
/// a label planner too); without models it is a clear INVALID_ARGUMENT.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_learned_planner_steps_a_simulator_episode() {
    let s = server(CoreConfig::default()).await;
    let mut sim = SimulatorClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let session = reset(&mut sim, "room", 1_000_001, pb::Task::Explore).await;
    let mut travel = 0.0;
    for k in 1..=3 {
        let label = labelled(&mut sim, &session, "cogniplan-z1")
            .await
            .label_slot;
        assert!(label.is_some(), "the learned planner labels step {k}");
        let st = step_by(&mut sim, &session, "cogniplan-z1")
            .await
            .expect("cogniplan step");
        assert_eq!(st.steps, k);
        assert!(st.travel_m > travel, "the robot moved");
        travel = st.travel_m;
    }
    s.shutdown().await.expect("clean shutdown");

    let s = server(quick()).await;
    let mut sim = SimulatorClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let session = reset(&mut sim, "room", 1_000_001, pb::Task::Explore).await;
    let e = step_by(&mut sim, &session, "cogniplan")
        .await
        .expect_err("no models loaded");
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().contains("explore.onnx"), "{}", e.message());
    s.shutdown().await.expect("clean shutdown");
}

/// A navigation session on room 1 000 005 with |Z| = 1 (room for its largest graph): its id.
async fn navigation_z1(sim: &mut SimulatorClient<Channel>) -> String {
    let req = pb::ResetRequest {
        map_kind: "room".into(),
        seed: 1_000_005,
        task: pb::Task::Navigate as i32,
        n_predictions: 1,
        max_nodes: 2048,
        ..Default::default()
    };
    reset_with(sim, req).await
}

/// Up to `n` steps of planner `name`: each step's label (asked for after `between`'s, when given)
/// is the move `Step(planner = name)` then makes. The number of steps compared.
async fn labels_are_its_steps(
    sim: &mut SimulatorClient<Channel>,
    session: &str,
    name: &str,
    between: Option<&str>,
    n: usize,
) -> usize {
    let mut steps = 0;
    for _ in 0..n {
        if let Some(other) = between {
            let obs = labelled(sim, session, other).await;
            assert!(obs.label_slot.is_some(), "{other} labels step {steps}");
        }
        let obs = labelled(sim, session, name).await;
        let Some(label) = obs.label_slot else {
            break;
        };
        let p = obs.policy.expect("policy observation");
        let cell = p.cells[p.current_edge[label as usize] as usize];
        let st = step_by(sim, session, name).await.expect("step");
        let robot = st.robot.expect("robot");
        assert_eq!((robot.x, robot.y), (cell.x, cell.y), "step {}", st.steps);
        steps += 1;
        if st.done {
            break;
        }
    }
    steps
}

/// A `risk+astar` label at the session's |Z| is planned on the prediction the observation already
/// made: it is the step a separate `risk+astar` (predicting for itself) then takes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn risk_astar_labels_match_its_own_steps() {
    let s = server(CoreConfig::default()).await;
    let mut sim = SimulatorClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let session = navigation_z1(&mut sim).await;
    let steps = labels_are_its_steps(&mut sim, &session, "risk+astar-z1", None, 8).await;
    assert!(steps >= 3, "{steps} steps compared");
    s.shutdown().await.expect("clean shutdown");
}

/// Label planners by name, each with its own state over the episode: asking for the privileged
/// `region-oracle` and for `cogniplan` (an actor) at every step, the oracle's label is the step a
/// separately stepping `region-oracle` takes; more names than a session keeps still answer; a bad
/// trust-region slack is INVALID_ARGUMENT.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn label_planners_keep_their_own_state_and_names_take_a_slack() {
    let s = server(CoreConfig::default()).await;
    let mut sim = SimulatorClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let session = navigation_z1(&mut sim).await;
    let oracle = "region-oracle-z1:0.05";
    let actor = Some("cogniplan-z1:0.05");
    let steps = labels_are_its_steps(&mut sim, &session, oracle, actor, 6).await;
    assert!(steps >= 3, "{steps} steps compared");
    for name in ["astar", "dstar", "risk+astar-z1", "cogniplan-z1", "astar"] {
        let obs = labelled(&mut sim, &session, name).await;
        assert!(obs.label_slot.is_some(), "{name}");
    }
    for bad in ["cogniplan-z1:-1", "region-oracle-z1:wide"] {
        let e = sim
            .observe(pb::ObserveRequest {
                session: session.clone(),
                label: bad.into(),
                ..Default::default()
            })
            .await
            .expect_err(bad);
        assert_eq!(e.code(), Code::InvalidArgument, "{bad}");
        assert!(e.message().contains("slack"), "{}", e.message());
    }
    s.shutdown().await.expect("clean shutdown");
}

/// Observe's `trust_region`: per slot, whether `cogniplan` may take it; `risk+astar`'s own step
/// (the first step of the best route) is always inside, invalid slots never. Only navigation
/// sessions with predictions have one.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_trust_region_comes_with_the_observation() {
    let s = server(CoreConfig::default()).await;
    let mut sim = SimulatorClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let ask = |session: &str| pb::ObserveRequest {
        session: session.into(),
        label: "risk+astar-z1".into(),
        trust_region: true,
        ..Default::default()
    };
    for (task, z) in [(pb::Task::Explore, 1), (pb::Task::Navigate, 0)] {
        let req = pb::ResetRequest {
            map_kind: "room".into(),
            seed: 1_000_005,
            task: task as i32,
            n_predictions: z,
            ..Default::default()
        };
        let session = reset_with(&mut sim, req).await;
        let e = sim.observe(ask(&session)).await.expect_err("no region");
        assert_eq!(e.code(), Code::InvalidArgument, "{task:?} |Z| = {z}");
        assert!(e.message().contains("trust_region"), "{}", e.message());
    }
    let session = navigation_z1(&mut sim).await;
    let (mut steps, mut narrower) = (0, 0);
    for _ in 0..8 {
        let obs = sim
            .observe(ask(&session))
            .await
            .expect("observe")
            .into_inner();
        let Some(label) = obs.label_slot else {
            break;
        };
        let p = obs.policy.expect("policy observation");
        let region = &obs.trust_region;
        assert_eq!(region.len(), 25);
        assert!(region[label as usize], "risk+astar's step is in the region");
        for (k, (&inside, &pad)) in region.iter().zip(&p.edge_padding_mask).enumerate() {
            assert!(!(inside && pad == 1), "invalid slot {k}");
        }
        let valid = p.edge_padding_mask.iter().filter(|&&m| m == 0).count();
        narrower += usize::from(region.iter().filter(|&&r| r).count() < valid);
        let st = step_by(&mut sim, &session, "risk+astar-z1")
            .await
            .expect("risk+astar step");
        steps += 1;
        if st.done {
            break;
        }
    }
    assert!(steps >= 3, "{steps} steps checked");
    assert!(narrower > 0, "the region excluded no slot in {steps} steps");
    s.shutdown().await.expect("clean shutdown");
}

/// `Observe(rollout = planner)` prices each slot by the travel of taking it and then following the
/// planner to the goal, on a copy of the episode: the session stays where it is, the planner's own
/// slot costs exactly what stepping the session with that planner to the end then travels, no slot
/// beats the true shortest cost-to-go, and bad requests are INVALID_ARGUMENT naming the field.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rollouts_price_slots_by_the_planners_travel_to_the_goal() {
    let s = server(CoreConfig::default()).await;
    let mut sim = SimulatorClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let ask = |session: &str, rollout: &str, slots: Vec<u32>| pb::ObserveRequest {
        session: session.into(),
        label: "astar".into(),
        costs: true,
        rollout: rollout.into(),
        rollout_slots: slots,
        ..Default::default()
    };
    let explore = reset(&mut sim, "room", 1_000_005, pb::Task::Explore).await;
    let e = sim
        .observe(pb::ObserveRequest {
            costs: false,
            ..ask(&explore, "astar", vec![])
        })
        .await
        .expect_err("explore");
    assert_eq!(e.code(), Code::InvalidArgument);
    assert!(e.message().contains("rollout"), "{}", e.message());
    let session = reset(&mut sim, "room", 1_000_005, pb::Task::Navigate).await;
    for (rollout, slots, field) in [
        ("", vec![0], "rollout"),
        ("no-such-planner", vec![], "rollout"),
        ("astar", vec![25], "rollout_slots"),
    ] {
        let e = sim
            .observe(ask(&session, rollout, slots))
            .await
            .expect_err(field);
        assert_eq!(e.code(), Code::InvalidArgument, "{rollout}");
        assert!(e.message().contains(field), "{}", e.message());
    }
    // Two steps in, so the rollouts start from a state with travel behind it.
    for _ in 0..2 {
        step_by(&mut sim, &session, "astar").await.expect("step");
    }
    let obs = sim
        .observe(ask(&session, "astar", vec![]))
        .await
        .expect("observe")
        .into_inner();
    let p = obs.policy.expect("policy observation");
    let before = obs.state.expect("state");
    assert_eq!(before.steps, 2, "the rollouts did not move the session");
    let (q, truth) = (&obs.rollout_costs, &obs.slot_costs);
    assert_eq!(q.len(), 25);
    let mut rolled = 0;
    for k in 0..25 {
        if p.edge_padding_mask[k] == 1 {
            assert_eq!(q[k], -1.0, "invalid slot {k}");
            continue;
        }
        assert!(q[k] >= truth[k] - 1e-3, "slot {k}: {} < {}", q[k], truth[k]);
        rolled += 1;
    }
    assert!(rolled >= 2, "{rolled} slots rolled out");
    let label = obs.label_slot.expect("astar's slot") as usize;
    // A step limit beyond the episode's end changes nothing; one step, then the true distance left
    // (4-connected, never shorter than the octile cost-to-go), is still no cheaper than the truth.
    for (steps, same) in [(1000, true), (1, false)] {
        let cut = sim
            .observe(pb::ObserveRequest {
                rollout_steps: steps,
                ..ask(&session, "astar", vec![label as u32])
            })
            .await
            .expect("observe")
            .into_inner()
            .rollout_costs[label];
        assert!(
            cut >= truth[label] - 1e-3,
            "{steps} steps: {cut} < {}",
            truth[label]
        );
        if same {
            assert_eq!(cut, q[label], "{steps} steps");
        }
    }
    let mut st = before.clone();
    while !st.done {
        st = step_by(&mut sim, &session, "astar").await.expect("step");
    }
    assert_eq!(st.status, pb::Status::GoalReached as i32);
    let travelled = (st.travel_m - before.travel_m) as f32;
    assert!(
        (q[label] - travelled).abs() < 1e-3,
        "astar's slot {label}: rollout {} against its own episode {travelled}",
        q[label]
    );
    s.shutdown().await.expect("clean shutdown");
}

/// A robot that stops one cell off each waypoint (a real robot's local planner has a tolerance)
/// still gets waypoints from a navigation stream, with every navigation planner, and is told
/// GOAL_REACHED one cell from its goal when it sends a `goal_tolerance`. Before, the classic
/// planners answered ROBOT_IN_OBSTACLE to every pose off the stream's lattice, and only the
/// goal's own cell was the goal.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn navigation_streams_take_poses_off_the_lattice_and_a_goal_tolerance() {
    use cogniplan::map::{Cell, Pos};
    use cogniplan::plan::Task;
    use cogniplan::service::sample::episode_request;
    use cogniplan::sim::load::{LoadOptions, ensure_reachable_goal, load_world};
    use cogniplan::sim::{Episode, EpisodeConfig};
    let s = server(CoreConfig::default()).await;
    let c = reqwest::Client::new();
    for planner in ["astar", "dstar", "risk+astar", "inpaint+astar"] {
        let mut world =
            load_world("generated:room:1000005", &LoadOptions::default()).expect("world");
        ensure_reachable_goal(&mut world, 3);
        let mut ep = Episode::new(world, EpisodeConfig::new(Task::Navigate)).expect("episode");
        let goal = ep.goal().expect("a goal");
        let res = ep.belief().resolution();
        let ask = |ep: &Episode, tolerance: f64| api::PlanRequest {
            goal_tolerance: tolerance,
            ..episode_request(ep, planner)
        };
        let mut r: api::PlanResponse =
            post_json(&c, http(&s, "/v1/streams"), &ask(&ep, 1.5 * res)).await;
        let session = r.session.clone();
        let url = http(&s, &format!("/v1/streams/{session}"));
        let mut off = 0;
        while r.status != "GOAL_REACHED" {
            assert_eq!(r.status, "MOVING", "{planner}, step {}: {r:?}", ep.steps());
            assert!(
                ep.steps() < 500,
                "{planner}: no goal after {} steps",
                ep.steps()
            );
            let w = r.waypoint_cell.expect("a waypoint");
            let w = Pos::new(w.x, w.y);
            // Stop on a free neighbour of the waypoint (of the goal too).
            let near = [(1, 0), (0, 1), (-1, 0), (0, -1)]
                .map(|(dx, dy)| Pos::new(w.x + dx, w.y + dy))
                .into_iter()
                .find(|&p| ep.belief().get(p) == Some(Cell::Free) && p != ep.robot());
            match near {
                Some(p) if ep.move_to(p).is_ok() => off += 1,
                _ => ep.move_to(w).expect("the waypoint is a legal move"),
            }
            r = post_json(&c, url.clone(), &ask(&ep, 1.5 * res)).await;
        }
        assert!(off >= 3, "{planner}: only {off} stops off a waypoint");
        let d = ep.robot().dist(goal) * res;
        assert!(
            d <= 1.5 * res,
            "{planner}: GOAL_REACHED {d} m from the goal"
        );
        if ep.robot() != goal {
            // Without the tolerance, only the goal's cell is the goal.
            let exact: api::PlanResponse = post_json(&c, url.clone(), &ask(&ep, 0.0)).await;
            assert_eq!(exact.status, "MOVING", "{planner}: {exact:?}");
        }
    }
    s.shutdown().await.expect("clean shutdown");
}

/// An open 30x30 room at 0.4 m (walls round the border), with a wall at column `wall` when
/// given, as a navigation request from cell `robot` to cell `goal`.
fn room_request(robot: (i32, i32), goal: (i32, i32), wall: Option<i32>) -> api::PlanRequest {
    use cogniplan::map::{Cell, OccupancyGrid, Pos};
    use cogniplan::plan::Task;
    let n = 30;
    let cells = (0..n * n)
        .map(|i| {
            let (x, y) = (i % n, i / n);
            let border = x == 0 || y == 0 || x == n - 1 || y == n - 1;
            if border || Some(x) == wall {
                Cell::Occupied
            } else {
                Cell::Free
            }
        })
        .collect();
    let room =
        OccupancyGrid::from_cells(n as usize, n as usize, 0.4, [0.0, 0.0], cells).expect("a room");
    let pos = |(x, y)| Pos::new(x, y);
    cogniplan::service::sample::grid_request(
        &room,
        pos(robot),
        Task::Navigate,
        Some(pos(goal)),
        "astar",
    )
}

/// A goal on the stream's lattice: a robot snapped onto it is not told GOAL_REACHED but sent
/// there (it was told GOAL_REACHED up to a lattice half-spacing, 1.8 m, away). A goal tolerance
/// does not reach through a wall.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_goal_on_the_lattice_and_a_tolerance_behind_a_wall() {
    let s = server(quick()).await;
    let c = reqwest::Client::new();
    // Lattice spacing at 0.4 m: 9 cells. Anchor (5, 5); the goal (14, 5) is a lattice point.
    let first = room_request((5, 5), (14, 5), None);
    let r: api::PlanResponse = post_json(&c, http(&s, "/v1/streams"), &first).await;
    assert_eq!(r.status, "MOVING", "{r:?}");
    let url = http(&s, &format!("/v1/streams/{}", r.session));
    let near: api::PlanResponse =
        post_json(&c, url.clone(), &room_request((12, 6), (14, 5), None)).await;
    assert_eq!(near.status, "MOVING", "{near:?}");
    let w = near.waypoint_cell.expect("a waypoint");
    assert_eq!((w.x, w.y), (14, 5), "straight to the goal: {near:?}");
    let at: api::PlanResponse = post_json(&c, url, &room_request((14, 5), (14, 5), None)).await;
    assert_eq!(at.status, "GOAL_REACHED", "{at:?}");
    // Two cells (0.8 m) from the goal with a 1 m tolerance: reached in the open, not through a
    // wall between them.
    let mut open = room_request((12, 20), (14, 20), None);
    open.goal_tolerance = 1.0;
    let r: api::PlanResponse = post_json(&c, http(&s, "/v1/plan"), &open).await;
    assert_eq!(r.status, "GOAL_REACHED", "{r:?}");
    let mut walled = room_request((12, 20), (14, 20), Some(13));
    walled.goal_tolerance = 1.0;
    let r: api::PlanResponse = post_json(&c, http(&s, "/v1/plan"), &walled).await;
    assert_ne!(r.status, "GOAL_REACHED", "{r:?}");
    s.shutdown().await.expect("clean shutdown");
}

/// A robot's map can lose free space: a door shuts in front of an exploring robot. Every
/// exploration planner on a stream then answers NO_REACHABLE_FRONTIER at once (the unknown space
/// is behind the door); when the door opens again, the robot goes through it within a few steps.
/// Before, the stream's graph kept its edge through the door and sent the robot straight into
/// the wall; then `cogniplan` wandered a few steps in the closed room first.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_door_that_shuts_and_opens_on_an_exploration_stream() {
    use cogniplan::map::Pos;
    use cogniplan::map::los::{Blocking, line_of_sight};
    use cogniplan::plan::Task;
    use cogniplan::service::sample::{grid_request, two_rooms};
    let s = server(CoreConfig::default()).await;
    let c = reqwest::Client::new();
    let (open, shut) = (two_rooms(true), two_rooms(false));
    let cells = |r: &api::PlanResponse| -> Vec<Pos> {
        r.path
            .iter()
            .map(|p| shut.world_to_cell([p.x, p.y]).expect("a path in the map"))
            .collect()
    };
    for planner in ["nearest", "utility", "inpaint+nearest", "cogniplan"] {
        let mut robot = Pos::new(5, 10);
        let ask = |g, robot| grid_request(g, robot, Task::Explore, None, planner);
        let first: api::PlanResponse =
            post_json(&c, http(&s, "/v1/streams"), &ask(&open, robot)).await;
        assert_eq!(first.status, "MOVING", "{planner}: {first:?}");
        let url = http(&s, &format!("/v1/streams/{}", first.session));
        let r: api::PlanResponse = post_json(&c, url.clone(), &ask(&shut, robot)).await;
        assert_eq!(r.status, "NO_REACHABLE_FRONTIER", "{planner}: {r:?}");
        // Open again: the robot drives through the door within a few steps.
        let mut again: api::PlanResponse = post_json(&c, url.clone(), &ask(&open, robot)).await;
        let mut through = false;
        for _ in 0..6 {
            assert_eq!(again.status, "MOVING", "{planner}: {again:?}");
            let path = cells(&again);
            for w in path.windows(2) {
                assert!(
                    line_of_sight(&open, w[0], w[1], Blocking::Occupied),
                    "{planner}: {:?} -> {:?} goes through a wall",
                    w[0],
                    w[1]
                );
            }
            through |= path.iter().any(|p| p.x > 19);
            if through {
                break;
            }
            let w = again.waypoint_cell.expect("a waypoint");
            robot = Pos::new(w.x, w.y);
            again = post_json(&c, url.clone(), &ask(&open, robot)).await;
        }
        assert!(
            through,
            "{planner}: no path through the open door: {again:?}"
        );
    }
    s.shutdown().await.expect("clean shutdown");
}

/// A hall 15 x 11 m at 0.1 m (a ROS-like map) split by a wall at x = 75 with a slot 0.3 m wide
/// (rows 18..=20) on the robot's row and a doorway 2 m wide (rows `door`..`door + 20`); the
/// cells at x < `solid_to` occupied, those at x >= `unknown_from` unknown.
fn slotted_hall(
    door: usize,
    solid_to: usize,
    unknown_from: usize,
) -> cogniplan::map::OccupancyGrid {
    use cogniplan::map::{Cell, OccupancyGrid};
    let (w, h) = (150, 110);
    OccupancyGrid::from_fn(w, h, 0.1, [0.0, 0.0], |x, y| {
        let wall = x == 75 && !(18..=20).contains(&y) && !(door..door + 20).contains(&y);
        if x == 0 || y == 0 || x == w - 1 || y == h - 1 || x < solid_to || wall {
            Cell::Occupied
        } else if x >= unknown_from {
            Cell::Unknown
        } else {
            Cell::Free
        }
    })
    .expect("hall")
}

/// The least distance (m) from the points of `path`, sampled every 2 cm, to the centre of an
/// occupied cell of `grid`, leaving out the points within `skip` m of a cell in `discs`.
fn clearance(
    grid: &cogniplan::map::OccupancyGrid,
    path: &[api::Point],
    discs: &[cogniplan::map::Pos],
    skip: f64,
) -> f64 {
    use cogniplan::map::Cell;
    let occupied: Vec<[f64; 2]> = grid
        .positions()
        .filter(|&p| grid.at(p) == Cell::Occupied)
        .map(|p| grid.cell_to_world(p))
        .collect();
    let centres: Vec<[f64; 2]> = discs.iter().map(|&p| grid.cell_to_world(p)).collect();
    let mut least = f64::INFINITY;
    for w in path.windows(2) {
        let n = ((w[1].x - w[0].x).hypot(w[1].y - w[0].y) / 0.02)
            .ceil()
            .max(1.0) as usize;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let (x, y) = (
                w[0].x + t * (w[1].x - w[0].x),
                w[0].y + t * (w[1].y - w[0].y),
            );
            if centres.iter().any(|c| (x - c[0]).hypot(y - c[1]) <= skip) {
                continue;
            }
            for o in &occupied {
                least = least.min((x - o[0]).hypot(y - o[1]));
            }
        }
    }
    least
}

/// `robot_radius`: the planners plan on the grid with known obstacles grown by the robot's
/// radius. Without it (0), every planner's path (in exploration its first step) goes through a
/// 0.3 m slot a 0.6 m robot cannot pass; with 0.3 m, every one keeps 0.3 m from the walls' edges
/// (0.35 m from their centres, less half a cell's diagonal for points between cell centres)
/// outside the robot's and goal's discs, on streams too (navigation to the goal; exploration,
/// whose graph is repaired behind the moving disc). A robot against the wall drives away, and a
/// goal beside one is planned to. Bad radii are refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_radius_keeps_paths_clear_of_walls() {
    use cogniplan::map::Pos;
    use cogniplan::plan::Task;
    use cogniplan::service::sample::grid_request;
    let s = server(CoreConfig::default()).await;
    let c = reqwest::Client::new();
    let mut g = PlannerClient::new(grpc(&s).await).max_decoding_message_size(usize::MAX);
    let hall = slotted_hall(46, 0, usize::MAX);
    let (robot, goal) = (Pos::new(20, 20), Pos::new(130, 20));
    // Cells are grown to the radius plus half a cell (0.35 m, centre to centre); a path point
    // lies within half a cell's diagonal of the centre of a cell left free.
    let (radius, res) = (0.3, 0.1);
    let (disc, margin) = (
        radius + 0.5 * res,
        radius + 0.5 * res - 0.5 * res * 2f64.sqrt(),
    );
    let path_of = |r: &pb::PlanResponse| -> Vec<api::Point> {
        r.path
            .iter()
            .map(|p| api::Point { x: p.x, y: p.y })
            .collect()
    };
    for planner in ["astar", "dstar", "risk+astar", "inpaint+astar", "cogniplan"] {
        let ask = |radius: f64, robot: Pos, goal: Pos| api::PlanRequest {
            robot_radius: radius,
            ..grid_request(&hall, robot, Task::Navigate, Some(goal), planner)
        };
        let point = g
            .plan(to_proto(&ask(0.0, robot, goal)))
            .await
            .expect("plan")
            .into_inner();
        assert_eq!(
            point.status,
            pb::Status::Moving as i32,
            "{planner}: {point:?}"
        );
        let point_path = path_of(&point);
        assert!(
            clearance(&hall, &point_path, &[robot, goal], disc) < 0.15,
            "{planner}: a point robot takes the slot: {point_path:?}"
        );
        let wide = g
            .plan(to_proto(&ask(radius, robot, goal)))
            .await
            .expect("plan")
            .into_inner();
        assert_eq!(
            wide.status,
            pb::Status::Moving as i32,
            "{planner}: {wide:?}"
        );
        let wide_path = path_of(&wide);
        let last = wide_path.last().expect("a path");
        let at_goal = hall.cell_to_world(goal);
        if !planner.contains("cogniplan") {
            assert!(
                (last.x - at_goal[0]).hypot(last.y - at_goal[1]) < 1e-9,
                "{planner}: the path ends at the goal: {wide_path:?}"
            );
        }
        let clear = clearance(&hall, &wide_path, &[robot, goal], disc);
        assert!(
            clear >= margin,
            "{planner}: {clear} m from a wall: {wide_path:?}"
        );
        // Against the wall (0.1 m from it) to a goal beside it.
        let (low, low_goal) = (Pos::new(20, 1), Pos::new(130, 1));
        let r = g
            .plan(to_proto(&ask(radius, low, low_goal)))
            .await
            .expect("plan")
            .into_inner();
        assert_eq!(r.status, pb::Status::Moving as i32, "{planner}: {r:?}");
        let p = path_of(&r);
        let clear = clearance(&hall, &p, &[low, low_goal], disc);
        assert!(clear >= margin, "{planner}: {clear} m from a wall: {p:?}");
    }
    // A stream drives to the goal through the doorway, the robot's disc moving with it.
    for planner in ["astar", "dstar"] {
        let ask = |robot: Pos| api::PlanRequest {
            robot_radius: radius,
            ..grid_request(&hall, robot, Task::Navigate, Some(goal), planner)
        };
        let mut r: api::PlanResponse = post_json(&c, http(&s, "/v1/streams"), &ask(robot)).await;
        let url = http(&s, &format!("/v1/streams/{}", r.session));
        let mut steps = 0;
        while r.status == "MOVING" {
            let clear = clearance(&hall, &r.path, &[goal], disc);
            assert!(
                clear >= margin,
                "{planner}: {clear} m from a wall: {:?}",
                r.path
            );
            steps += 1;
            assert!(steps <= 20, "{planner}: still moving after {steps} steps");
            let w = r.waypoint_cell.expect("a waypoint");
            r = post_json(&c, url.clone(), &ask(Pos::new(w.x, w.y))).await;
        }
        assert_eq!(r.status, "GOAL_REACHED", "{planner}: {r:?}");
    }
    // Exploration: the frontier lies behind the wall (x >= 100 unknown), the nearest node that
    // sees it through the slot (the doorway moved up, so that no node as near sees it through
    // that; the space left of x = 40 solid, so that none there sees it through the slot).
    let half = slotted_hall(80, 40, 100);
    for planner in ["nearest", "utility", "inpaint+nearest", "cogniplan"] {
        let ask = |radius: f64| api::PlanRequest {
            robot_radius: radius,
            ..grid_request(&half, Pos::new(56, 20), Task::Explore, None, planner)
        };
        let point: api::PlanResponse = post_json(&c, http(&s, "/v1/plan"), &ask(0.0)).await;
        let wide: api::PlanResponse = post_json(&c, http(&s, "/v1/plan"), &ask(radius)).await;
        for r in [&point, &wide] {
            assert_eq!(r.status, "MOVING", "{planner}: {r:?}");
        }
        let first = |r: &api::PlanResponse| r.path[..2].to_vec();
        let at = [Pos::new(56, 20)];
        let clear = clearance(&half, &first(&point), &at, disc);
        assert!(
            clear < 0.15,
            "{planner}: a point robot steps to the slot: {point:?}"
        );
        let clear = clearance(&half, &wide.path, &at, disc);
        assert!(
            clear >= margin,
            "{planner}: {clear} m from a wall: {wide:?}"
        );
    }
    // An exploration stream: the robot's disc moves every step, and the graph built on the
    // grown grid is repaired behind it; every first step keeps the clearance.
    for planner in ["nearest", "utility", "cogniplan"] {
        let ask = |robot: Pos| api::PlanRequest {
            robot_radius: radius,
            ..grid_request(&half, robot, Task::Explore, None, planner)
        };
        let mut robot = Pos::new(56, 20);
        let mut r: api::PlanResponse = post_json(&c, http(&s, "/v1/streams"), &ask(robot)).await;
        let url = http(&s, &format!("/v1/streams/{}", r.session));
        let mut steps = 0;
        while r.status == "MOVING" && steps < 25 {
            let clear = clearance(&half, &r.path[..2], &[robot], disc);
            assert!(
                clear >= margin,
                "{planner} step {steps}: {clear} m from a wall: {r:?}"
            );
            let w = r.waypoint_cell.expect("a waypoint");
            robot = Pos::new(w.x, w.y);
            r = post_json(&c, url.clone(), &ask(robot)).await;
            steps += 1;
        }
        assert!(steps >= 2, "{planner}: {steps} steps, then {r:?}");
    }
    for bad in [-0.1, f64::INFINITY, f64::NAN] {
        let mut m = to_proto(&grid_request(
            &hall,
            robot,
            Task::Navigate,
            Some(goal),
            "astar",
        ));
        m.robot_radius = bad;
        let e = g.plan(m).await.expect_err("a bad radius");
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{bad}: {e:?}");
        assert!(
            e.message().contains("robot_radius"),
            "{bad}: {}",
            e.message()
        );
    }
    s.shutdown().await.expect("clean shutdown");
}

/// A corridor 11 x 30 cells at 0.4 m with a wall stub at y = `stub` (x = 6..=9) off its side;
/// rows from `unknown_from` unknown. The lattice from (5, 5) has the nodes (5, 5), (5, 14) and
/// (5, 23) only.
fn stub_corridor(stub: usize, unknown_from: usize) -> cogniplan::map::OccupancyGrid {
    use cogniplan::map::{Cell, OccupancyGrid};
    let (w, h) = (11, 30);
    OccupancyGrid::from_fn(w, h, 0.4, [0.0, 0.0], |x, y| {
        if x == 0 || y == 0 || x == w - 1 || y == h - 1 || (y == stub && x >= 6) {
            Cell::Occupied
        } else if y >= unknown_from {
            Cell::Unknown
        } else {
            Cell::Free
        }
    })
    .expect("corridor")
}

/// A robot that stopped off its stream's lattice is planned for from the lattice point it sees;
/// when the planner's waypoint lies behind a wall's corner from where the robot is, its waypoint
/// is the farthest point it sees of the line from the lattice point to the planner's waypoint
/// (the robot drives straight to its waypoint), and from there it goes on. Before, every
/// planner sent the robot at (7, 7) straight to (5, 14), through the stub at (6, 10); then, to
/// the lattice point (5, 5), which a robot stopping near its waypoints may count as reached.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_off_lattice_robot_gets_a_waypoint_it_can_drive_to() {
    use cogniplan::map::Pos;
    use cogniplan::map::los::{Blocking, line_of_sight};
    use cogniplan::plan::Task;
    use cogniplan::service::sample::grid_request;
    let s = server(CoreConfig::default()).await;
    let c = reqwest::Client::new();
    let (start, off) = (Pos::new(5, 5), Pos::new(7, 7));
    let cases = [
        ("nearest", Task::Explore),
        ("utility", Task::Explore),
        ("inpaint+nearest", Task::Explore),
        ("cogniplan", Task::Explore),
        ("astar", Task::Navigate),
        ("dstar", Task::Navigate),
    ];
    for (planner, task) in cases {
        let (grid, goal) = match task {
            Task::Explore => (stub_corridor(10, 20), None),
            Task::Navigate => (stub_corridor(10, usize::MAX), Some(Pos::new(5, 25))),
        };
        let ask = |robot| grid_request(&grid, robot, task, goal, planner);
        let first: api::PlanResponse = post_json(&c, http(&s, "/v1/streams"), &ask(start)).await;
        let cell = |r: &api::PlanResponse| r.waypoint_cell.map(|w| Pos::new(w.x, w.y));
        assert_eq!(cell(&first), Some(Pos::new(5, 14)), "{planner}: {first:?}");
        let url = http(&s, &format!("/v1/streams/{}", first.session));
        let r: api::PlanResponse = post_json(&c, url.clone(), &ask(off)).await;
        assert_eq!(r.status, "MOVING", "{planner}: {r:?}");
        let w = cell(&r).expect("a waypoint");
        assert!(
            line_of_sight(&grid, off, w, Blocking::OccupiedOrUnknown),
            "{planner}: {w:?} is hidden from {off:?}: {r:?}"
        );
        // The last cell of x = 5 that (7, 7) sees past the stub's end.
        let past = Pos::new(5, 10);
        assert_eq!(w, past, "{planner}: {r:?}");
        let at = |p: &api::Point| grid.world_to_cell([p.x, p.y]).expect("in the map");
        let path: Vec<Pos> = r.path.iter().map(at).collect();
        assert_eq!(path[..3], [off, past, Pos::new(5, 14)], "{planner}: {r:?}");
        // There, having seen more of the corridor, it is sent on: a waypoint it sees, more than
        // a cell away.
        let later = match task {
            Task::Explore => stub_corridor(10, 28),
            Task::Navigate => grid.clone(),
        };
        let again = grid_request(&later, past, task, goal, planner);
        let r: api::PlanResponse = post_json(&c, url, &again).await;
        assert_eq!(r.status, "MOVING", "{planner}: {r:?}");
        let on = cell(&r).expect("a waypoint");
        assert!(on.dist2(past) > 2, "{planner}: {r:?}");
        assert!(
            line_of_sight(&later, past, on, Blocking::OccupiedOrUnknown),
            "{planner}: {on:?} is hidden from {past:?}: {r:?}"
        );
        let path: Vec<Pos> = r.path.iter().map(at).collect();
        assert_eq!(path.first(), Some(&past), "{planner}: {r:?}");
    }
    s.shutdown().await.expect("clean shutdown");
}

/// A robot a cell from its lattice point, beside a wall's end that hides the planner's waypoint
/// from it: what it sees of the planner's edge is its lattice point, too near to drive to (it may
/// count as reached already), so its waypoint is a cell near the lattice point, more than a
/// quarter spacing away, that it sees and that sees the planner's waypoint. Driven from waypoint
/// to waypoint it reaches the goal, each in sight and more than a cell away.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_beside_a_corner_near_its_lattice_point_is_sent_round_it() {
    use cogniplan::map::Pos;
    use cogniplan::map::los::{Blocking, line_of_sight};
    use cogniplan::plan::Task;
    use cogniplan::service::sample::grid_request;
    let s = server(CoreConfig::default()).await;
    let c = reqwest::Client::new();
    // The way on from the lattice point (5, 14) is (5, 23), behind the stub at (6, 15).
    let (grid, goal) = (stub_corridor(15, usize::MAX), Some(Pos::new(5, 25)));
    let (start, beside) = (Pos::new(5, 5), Pos::new(6, 14));
    for planner in ["astar", "dstar", "cogniplan"] {
        let ask = |robot| grid_request(&grid, robot, Task::Navigate, goal, planner);
        let first: api::PlanResponse = post_json(&c, http(&s, "/v1/streams"), &ask(start)).await;
        assert_eq!(first.status, "MOVING", "{planner}: {first:?}");
        let url = http(&s, &format!("/v1/streams/{}", first.session));
        let at = |p: &api::Point| grid.world_to_cell([p.x, p.y]).expect("in the map");
        let mut robot = beside;
        let mut r: api::PlanResponse = post_json(&c, url.clone(), &ask(robot)).await;
        let mut steps = 0;
        while r.status == "MOVING" {
            let w = r
                .waypoint_cell
                .map(|w| Pos::new(w.x, w.y))
                .expect("a waypoint");
            assert!(
                line_of_sight(&grid, robot, w, Blocking::OccupiedOrUnknown),
                "{planner}: {w:?} hidden from {robot:?}: {r:?}"
            );
            assert_eq!(r.path.first().map(at), Some(robot), "{planner}: {r:?}");
            if robot == beside {
                // Lattice spacing 9 cells at 0.4 m: more than 2.25 cells away.
                assert!(w.dist2(robot) * 16 > 81, "{planner}: {w:?} too near: {r:?}");
            }
            assert!(w.dist2(robot) > 2, "{planner}: {w:?} too near: {r:?}");
            steps += 1;
            assert!(steps <= 8, "{planner}: still moving after {steps} steps");
            robot = w;
            r = post_json(&c, url.clone(), &ask(robot)).await;
        }
        assert_eq!(r.status, "GOAL_REACHED", "{planner}: {r:?}");
        assert_eq!(robot, goal.expect("a goal"), "{planner}");
    }
    s.shutdown().await.expect("clean shutdown");
}
