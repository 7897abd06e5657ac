//! The gRPC front end (tonic): converts `cogniplan.v1` messages to the core's [`api`] types and
//! back, and core errors to status codes. No planning logic lives here.

use super::ServiceError;
use super::api;
use super::core::PlanCore;
use super::proto as pb;
use std::pin::Pin;
use std::sync::Arc;
use tokio::sync::watch;
use tokio_stream::{Stream, StreamExt};
use tonic::{Request, Response, Status, Streaming};

type Res<T> = Result<Response<T>, Status>;

fn missing(field: &str) -> Status {
    ServiceError::invalid(field, "is required").grpc_status()
}

fn point_in(p: Option<pb::Point>) -> api::Point {
    p.map_or(api::Point::default(), |p| api::Point { x: p.x, y: p.y })
}

fn point_out(p: api::Point) -> pb::Point {
    pb::Point { x: p.x, y: p.y }
}

fn cell_out(c: api::CellIndex) -> pb::Cell {
    pb::Cell { x: c.x, y: c.y }
}

fn cell_in(c: pb::Cell) -> api::CellIndex {
    api::CellIndex { x: c.x, y: c.y }
}

/// A grid message as the core's type; `field` names it in errors ("grid", "map").
fn grid_in(g: pb::Grid, field: &str) -> Result<api::GridIn, Status> {
    if !g.png.is_empty() && !g.data.is_empty() {
        return Err(ServiceError::invalid(
            format!("{field}.data"),
            "send the cells as data or as png, not both",
        )
        .grpc_status());
    }
    let cells = if !g.png.is_empty() {
        api::CellData::Png(g.png)
    } else if !g.data.is_empty() {
        api::CellData::Int8(g.data.into_iter().map(|b| b as i8).collect())
    } else {
        api::CellData::Missing
    };
    let opt = |v: i32| (v != 0).then_some(v);
    Ok(api::GridIn {
        width: g.width,
        height: g.height,
        resolution: g.resolution,
        origin: point_in(g.origin),
        data: None,
        png_base64: None,
        occupied_threshold: opt(g.occupied_threshold),
        free_threshold: opt(g.free_threshold),
        cells: Some(cells),
    })
}

fn task_in(t: i32) -> Result<api::TaskName, Status> {
    match pb::Task::try_from(t) {
        Ok(pb::Task::Unspecified | pb::Task::Explore) => Ok(api::TaskName::Explore),
        Ok(pb::Task::Navigate) => Ok(api::TaskName::Navigate),
        Err(_) => {
            Err(ServiceError::invalid("task", format!("unknown task value {t}")).grpc_status())
        }
    }
}

fn plan_in(r: pb::PlanRequest) -> Result<api::PlanRequest, Status> {
    let grid = grid_in(r.grid.ok_or_else(|| missing("grid"))?, "grid")?;
    let pose = r.pose.ok_or_else(|| missing("pose"))?;
    let extras = r.extras.unwrap_or_default();
    Ok(api::PlanRequest {
        grid,
        pose: api::Pose {
            x: pose.x,
            y: pose.y,
            yaw: pose.yaw,
        },
        task: task_in(r.task)?,
        goal: r.goal.map(|g| api::Point { x: g.x, y: g.y }),
        planner: r.planner,
        n_predictions: r.n_predictions,
        extras: api::Extras {
            predictions: extras.predictions,
            probability: extras.probability,
            graph: extras.graph,
            png: extras.png,
        },
        deadline_ms: r.deadline_ms,
        goal_tolerance: r.goal_tolerance,
        robot_radius: r.robot_radius,
    })
}

fn status_out(s: &str) -> i32 {
    pb::Status::from_str_name(s).map_or(pb::Status::Unspecified as i32, |v| v as i32)
}

fn grid_out(g: api::GridOut) -> pb::GridOut {
    pb::GridOut {
        width: g.width,
        height: g.height,
        resolution: g.resolution,
        origin: Some(point_out(g.origin)),
        data: g.data.into_iter().map(|v| v as u8).collect(),
        png: g.png.unwrap_or_default(),
    }
}

fn prediction_out(p: api::PredictionOut) -> pb::Prediction {
    pb::Prediction {
        layouts: p.layouts.into_iter().map(grid_out).collect(),
        z: p.z,
        probability: p.probability.map(|m| pb::ProbabilityMap {
            width: m.width,
            height: m.height,
            resolution: m.resolution,
            origin: Some(point_out(m.origin)),
            p_free: m.p_free,
            png: m.png.unwrap_or_default(),
        }),
    }
}

fn timings_out(t: api::Timings) -> pb::Timings {
    pb::Timings {
        queue_ms: t.queue_ms,
        validate_ms: t.validate_ms,
        predict_ms: t.predict_ms,
        graph_ms: t.graph_ms,
        plan_ms: t.plan_ms,
        total_ms: t.total_ms,
    }
}

fn plan_out(r: api::PlanResponse) -> pb::PlanResponse {
    pb::PlanResponse {
        status: status_out(&r.status),
        waypoint: r.waypoint.map(point_out),
        waypoint_cell: r.waypoint_cell.map(cell_out),
        path: r.path.into_iter().map(point_out).collect(),
        prediction: r.prediction.map(prediction_out),
        graph: r.graph.map(|g| pb::Graph {
            nodes: g
                .nodes
                .into_iter()
                .map(|n| pb::GraphNode {
                    position: Some(point_out(n.position)),
                    cell: Some(cell_out(n.cell)),
                    utility: n.utility,
                    visited: n.visited,
                    neighbours: n.neighbours,
                })
                .collect(),
            robot_node: g.robot_node,
        }),
        timings: Some(timings_out(r.timings)),
        planner: r.planner,
        session: r.session,
    }
}

fn state_out(s: api::EpisodeState) -> pb::EpisodeState {
    pb::EpisodeState {
        session: s.session,
        status: status_out(&s.status),
        done: s.done,
        steps: s.steps,
        max_steps: s.max_steps,
        travel_m: s.travel_m,
        explored_rate: s.explored_rate,
        robot: Some(cell_out(s.robot)),
        reward: s.reward,
    }
}

fn observation_out(o: api::GraphObservation) -> pb::GraphObservation {
    pb::GraphObservation {
        n_nodes: o.n_nodes,
        max_nodes: o.max_nodes,
        feature_dim: o.feature_dim,
        node_inputs: o.node_inputs,
        node_padding_mask: o.node_padding_mask,
        edge_mask: o.edge_mask,
        current_index: o.current_index,
        current_edge: o.current_edge,
        edge_padding_mask: o.edge_padding_mask,
        cells: o.cells.into_iter().map(cell_out).collect(),
    }
}

/// The `Planner` service.
#[derive(Clone)]
pub struct PlannerService {
    core: Arc<PlanCore>,
    /// Turns `true` when the server shuts down: open streams end then (a robot's stream would
    /// otherwise hold the shutdown for its whole drain timeout).
    stopping: watch::Receiver<bool>,
}

/// The `Simulator` service.
#[derive(Clone)]
pub struct SimulatorService {
    core: Arc<PlanCore>,
}

impl PlannerService {
    pub fn new(core: Arc<PlanCore>, stopping: watch::Receiver<bool>) -> Self {
        PlannerService { core, stopping }
    }
}

impl SimulatorService {
    pub fn new(core: Arc<PlanCore>) -> Self {
        SimulatorService { core }
    }
}

type PlanStream = Pin<Box<dyn Stream<Item = Result<pb::PlanResponse, Status>> + Send>>;

#[tonic::async_trait]
impl pb::planner_server::Planner for PlannerService {
    async fn plan(&self, req: Request<pb::PlanRequest>) -> Res<pb::PlanResponse> {
        let r = plan_in(req.into_inner())?;
        let deadline = r.deadline_ms;
        let out = self
            .core
            .run("plan", deadline, move |c, q| c.plan_blocking(&r, q))
            .await
            .map_err(|e| e.grpc_status())?;
        Ok(Response::new(plan_out(out)))
    }

    async fn predict(&self, req: Request<pb::PredictRequest>) -> Res<pb::PredictResponse> {
        let r = req.into_inner();
        let grid = grid_in(r.grid.ok_or_else(|| missing("grid"))?, "grid")?;
        let pose = r.pose.ok_or_else(|| missing("pose"))?;
        let a = api::PredictRequest {
            grid,
            pose: api::Pose {
                x: pose.x,
                y: pose.y,
                yaw: pose.yaw,
            },
            n_predictions: r.n_predictions,
            layouts: r.layouts,
            png: r.png,
        };
        let out = self
            .core
            .run("predict", 0, move |c, q| c.predict_blocking(&a, q))
            .await
            .map_err(|e| e.grpc_status())?;
        Ok(Response::new(pb::PredictResponse {
            prediction: Some(prediction_out(out.prediction)),
            timings: Some(timings_out(out.timings)),
        }))
    }

    type StreamPlanStream = PlanStream;

    async fn stream_plan(
        &self,
        req: Request<Streaming<pb::PlanRequest>>,
    ) -> Res<Self::StreamPlanStream> {
        let mut inbound = req.into_inner();
        let core = self.core.clone();
        let stopping = super::server::stopped(self.stopping.clone());
        let (tx, rx) = tokio::sync::mpsc::channel::<Result<pb::PlanResponse, Status>>(4);
        tokio::spawn(async move {
            tokio::pin!(stopping);
            let mut session: Option<String> = None;
            loop {
                // A decision under way is finished; a shutdown ends the stream between messages.
                let next = tokio::select! {
                    m = inbound.next() => m,
                    _ = &mut stopping => {
                        let e = ServiceError::Unavailable(
                            "the server is shutting down; open a new stream".into(),
                        );
                        let _ = tx.send(Err(e.grpc_status())).await;
                        break;
                    }
                };
                let msg = match next {
                    None => break,
                    Some(Err(status)) => {
                        tracing::debug!(%status, "stream ended by the client");
                        let _ = tx.send(Err(status)).await;
                        break;
                    }
                    Some(Ok(m)) => m,
                };
                let r = match plan_in(msg) {
                    Ok(r) => r,
                    Err(status) => {
                        let _ = tx.send(Err(status)).await;
                        break;
                    }
                };
                let sid = session.clone();
                let deadline = r.deadline_ms;
                // A missed deadline ends the stream, so its session is closed in either case
                // (the first message's by `undo`: `session` is not set then).
                let out = core
                    .run_opening(
                        "stream_plan",
                        deadline,
                        move |c, q| match sid {
                            Some(id) => c.stream_plan_blocking(&id, &r, q),
                            None => c.stream_start(&r, q),
                        },
                        PlanCore::stream_undo_open,
                    )
                    .await;
                match out {
                    Ok(resp) => {
                        session = Some(resp.session.clone());
                        if tx.send(Ok(plan_out(resp))).await.is_err() {
                            break;
                        }
                    }
                    Err(e) => {
                        let _ = tx.send(Err(e.grpc_status())).await;
                        break;
                    }
                }
            }
            if let Some(id) = session {
                core.stream_close(&id);
            }
        });
        let out = tokio_stream::wrappers::ReceiverStream::new(rx);
        Ok(Response::new(Box::pin(out) as PlanStream))
    }

    async fn info(&self, _req: Request<pb::InfoRequest>) -> Res<pb::InfoResponse> {
        let i = self.core.info();
        Ok(Response::new(pb::InfoResponse {
            version: i.version,
            models: i
                .models
                .into_iter()
                .map(|m| pb::ModelInfo {
                    name: m.name,
                    sha256: m.sha256,
                    bytes: m.bytes,
                    source: m.source,
                    loaded: m.loaded,
                })
                .collect(),
            explore_planners: i.explore_planners,
            navigate_planners: i.navigate_planners,
            limits: Some(pb::Limits {
                max_cells: i.limits.max_cells,
                max_predictions: i.limits.max_predictions,
                max_body_bytes: i.limits.max_body_bytes,
                max_sessions: i.limits.max_sessions,
                max_concurrent: i.limits.max_concurrent,
                max_queue: i.limits.max_queue,
                session_idle_s: i.limits.session_idle_s,
                deadline_ms: i.limits.deadline_ms,
            }),
            observation: Some(pb::ObservationShape {
                max_nodes: i.observation.max_nodes,
                feature_dim: i.observation.feature_dim,
                k_slots: i.observation.k_slots,
                navigate_feature_dim: i.observation.navigate_feature_dim,
            }),
        }))
    }
}

#[tonic::async_trait]
impl pb::simulator_server::Simulator for SimulatorService {
    async fn reset(&self, req: Request<pb::ResetRequest>) -> Res<pb::ResetResponse> {
        let r = req.into_inner();
        let a = api::ResetRequest {
            map_kind: r.map_kind,
            map: r.map.map(|g| grid_in(g, "map")).transpose()?,
            seed: r.seed,
            task: task_in(r.task)?,
            start: r.start.map(cell_in),
            goal: r.goal.map(cell_in),
            max_steps: r.max_steps,
            n_predictions: r.n_predictions,
            max_nodes: r.max_nodes,
        };
        let out = self
            .core
            .run_opening(
                "sim_reset",
                0,
                move |c, _| c.sim_reset_blocking(&a),
                PlanCore::sim_undo_reset,
            )
            .await
            .map_err(|e| e.grpc_status())?;
        Ok(Response::new(pb::ResetResponse {
            state: Some(state_out(out.state)),
            width: out.width,
            height: out.height,
            resolution: out.resolution,
            start: Some(cell_out(out.start)),
            goal: out.goal.map(cell_out),
            max_nodes: out.max_nodes,
        }))
    }

    async fn step(&self, req: Request<pb::StepRequest>) -> Res<pb::StepResponse> {
        let r = req.into_inner();
        let mut a = api::StepRequest {
            session: r.session,
            ..api::StepRequest::default()
        };
        match r.action {
            Some(pb::step_request::Action::Slot(s)) => a.slot = Some(s),
            Some(pb::step_request::Action::Waypoint(w)) => a.waypoint = Some(cell_in(w)),
            Some(pb::step_request::Action::Planner(p)) => a.planner = Some(p),
            None => return Err(missing("action")),
        }
        let out = self
            .core
            .run("sim_step", 0, move |c, _| c.sim_step_blocking(&a))
            .await
            .map_err(|e| e.grpc_status())?;
        Ok(Response::new(pb::StepResponse {
            state: Some(state_out(out.state)),
        }))
    }

    async fn observe(&self, req: Request<pb::ObserveRequest>) -> Res<pb::ObserveResponse> {
        let r = req.into_inner();
        let a = api::ObserveRequest {
            session: r.session,
            critic: r.critic,
            belief: r.belief,
            label: r.label,
            costs: r.costs,
            trust_region: r.trust_region,
            rollout: r.rollout,
            rollout_slots: r.rollout_slots,
            rollout_steps: r.rollout_steps,
        };
        let out = self
            .core
            .run("sim_observe", 0, move |c, _| c.sim_observe_blocking(&a))
            .await
            .map_err(|e| e.grpc_status())?;
        Ok(Response::new(pb::ObserveResponse {
            state: Some(state_out(out.state)),
            policy: out.policy.map(observation_out),
            critic: out.critic.map(observation_out),
            belief: out.belief.map(grid_out),
            label_slot: out.label_slot,
            slot_costs: out.slot_costs,
            trust_region: out.trust_region,
            rollout_costs: out.rollout_costs,
        }))
    }

    async fn close(&self, req: Request<pb::CloseRequest>) -> Res<pb::CloseResponse> {
        let r = req.into_inner();
        let out = self
            .core
            .sim_close(&api::CloseRequest { session: r.session });
        Ok(Response::new(pb::CloseResponse { closed: out.closed }))
    }
}
