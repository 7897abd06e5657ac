//! The planning core: validation, layout prediction, graph building and planning for one
//! request, with bounded concurrency (a worker limit plus a bounded queue; beyond it requests
//! are refused with `Overloaded`), per-request deadlines and sessions. Both front ends call it.

use super::ServiceError;
use super::api::*;
use super::metrics::Metrics;
use super::request::{self, RequestLimits};
use super::sessions::{SessionStore, lock};
use super::simulator::SimSession;
use crate::graph::{BeliefGraph, GraphParams};
use crate::map::distance::inflate;
use crate::map::image_codec::{encode_belief_png_unfiltered, encode_grey_png_unfiltered};
use crate::map::los::{Blocking, line_of_sight, walk_between};
use crate::map::ros::to_ros_int8;
use crate::map::{Cell, OccupancyGrid, Pos};
use crate::plan::registry::{Models, build_planner};
use crate::plan::{Decision, PlanContext, Planner, Status, Task, planner_names};
use crate::predict::post::{Prediction, ProbabilityGrid};
use crate::predict::{Generator, PredictError, conditioning};
use sha2::{Digest, Sha256};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use tokio::sync::Semaphore;

pub use crate::predict::{MODEL_RESOLUTION, MODEL_WINDOW};

/// Everything the core is configured with.
#[derive(Debug, Clone)]
pub struct CoreConfig {
    /// Largest grid accepted (cells).
    pub max_cells: u64,
    /// Most predictions per request.
    pub max_predictions: u32,
    /// Largest request body (HTTP) / message (gRPC), bytes.
    pub max_body_bytes: u64,
    /// Most open sessions per kind (streams, simulator episodes).
    pub max_sessions: u32,
    /// Requests computed at once.
    pub max_concurrent: u32,
    /// Requests allowed to wait for a worker; beyond that they are refused.
    pub max_queue: u32,
    /// Sessions unused this long are dropped.
    pub session_idle_s: u32,
    /// Default per-request deadline.
    pub deadline_ms: u32,
    /// HTTP/1: seconds a connection gets to send a request's headers, counted from its opening
    /// and from its previous response (so idle keep-alive connections close after it too);
    /// 0: no bound.
    pub header_timeout_s: u32,
    /// HTTP/2 (gRPC, and HTTP/2 on the HTTP port): ping each connection this often and close it
    /// when a ping goes unanswered for as long (and TCP keepalive probes on the gRPC port after
    /// as long idle). So a robot that dropped off the network ends its stream. 0: off.
    pub keepalive_s: u32,
    /// Load models from this folder instead of the embedded ones.
    pub models_dir: Option<PathBuf>,
    /// Intra-op threads of ONNX Runtime.
    pub ort_threads: usize,
    /// Skip loading the generator (classic planners only).
    pub no_models: bool,
}

impl Default for CoreConfig {
    fn default() -> Self {
        let cpus = std::thread::available_parallelism().map_or(2, |n| n.get()) as u32;
        CoreConfig {
            max_cells: 4096 * 4096,
            max_predictions: 7,
            max_body_bytes: 64 << 20,
            max_sessions: 256,
            max_concurrent: cpus.max(1),
            max_queue: 64,
            session_idle_s: 300,
            deadline_ms: 30_000,
            header_timeout_s: 30,
            keepalive_s: 30,
            models_dir: None,
            // One generator session serves all requests (its runs are serialised), so it gets
            // every core: |Z| = 4 on 250x250 takes 155 ms with 2 threads, 320-450 ms with 1.
            ort_threads: cpus.max(1) as usize,
            no_models: false,
        }
    }
}

/// A robot's planning stream: its incremental graph and planner state.
pub struct StreamSession {
    task: Task,
    planner: Box<dyn Planner>,
    planner_name: String,
    /// Grid placement of the first message; later grids must match it.
    shape: (usize, usize, f64, [f64; 2]),
    graph: Option<BeliefGraph>,
    anchor: Pos,
}

/// The generator and what is known about it.
struct Model {
    generator: Option<Arc<Generator>>,
    info: ModelInfo,
    error: Option<String>,
}

/// The planning core.
pub struct PlanCore {
    cfg: CoreConfig,
    model: Model,
    /// The models of the model-backed planners (the generator above and the policies).
    planners: Models,
    workers: Arc<Semaphore>,
    waiting: AtomicUsize,
    pub metrics: Metrics,
    streams: SessionStore<StreamSession>,
    sims: SessionStore<SimSession>,
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A generator that is not loaded, and why.
fn unloaded(info: ModelInfo, error: String) -> Model {
    Model {
        generator: None,
        info,
        error: Some(error),
    }
}

fn load_model(cfg: &CoreConfig) -> Model {
    let info = |source: String| ModelInfo {
        name: "generator".into(),
        sha256: String::new(),
        bytes: 0,
        source,
        loaded: false,
    };
    if cfg.no_models {
        return unloaded(info(String::new()), "models disabled (--no-models)".into());
    }
    let (bytes, source) = match &cfg.models_dir {
        Some(dir) => {
            let p = dir.join("generator.onnx");
            match std::fs::read(&p) {
                Ok(b) => (b, p.display().to_string()),
                Err(e) => {
                    let msg = format!("cannot read {}: {e}", p.display());
                    return unloaded(info(p.display().to_string()), msg);
                }
            }
        }
        None => match crate::predict::embedded::GENERATOR {
            Some(b) => (b.to_vec(), "embedded".to_string()),
            None => {
                return unloaded(
                    info("embedded".into()),
                    "this binary was built without models/generator.onnx; pass --models DIR".into(),
                );
            }
        },
    };
    let sha = sha256_hex(&bytes);
    let mut info = ModelInfo {
        sha256: sha.clone(),
        bytes: bytes.len() as u64,
        ..info(source.clone())
    };
    if let Some(want) =
        crate::predict::embedded::manifest_sha256("generator", cfg.models_dir.as_deref())
        && want != sha
    {
        let msg =
            format!("generator.onnx from {source} has sha256 {sha}, but manifest.json says {want}");
        return unloaded(info, msg);
    }
    match Generator::from_bytes(&bytes, &source, cfg.ort_threads) {
        Ok(g) => {
            info.loaded = true;
            Model {
                generator: Some(Arc::new(g)),
                info,
                error: None,
            }
        }
        Err(e) => unloaded(info, e.to_string()),
    }
}

impl PlanCore {
    /// Builds the core: loads the models (a missing model or ONNX Runtime is logged and reported
    /// by `/readyz` and `Info`; classic planners work without them).
    pub fn new(cfg: CoreConfig) -> Result<PlanCore, ServiceError> {
        let model = load_model(&cfg);
        if let Some(e) = &model.error {
            tracing::warn!(error = %e, "layout prediction unavailable");
        } else {
            let sessions = model.generator.as_ref().map_or(0, |g| g.max_sessions());
            tracing::info!(
                sha256 = %model.info.sha256,
                source = %model.info.source,
                ort_threads = cfg.ort_threads,
                max_sessions = sessions,
                "generator loaded"
            );
        }
        let mut planners = Models {
            generator: model.generator.clone(),
            ..Models::default()
        };
        if !cfg.no_models {
            // Policies are small: one intra-op thread each, so that concurrent requests run in
            // parallel.
            planners.load_policies(cfg.models_dir.as_deref(), 1);
            for (file, why) in &planners.missing {
                tracing::warn!(model = %file, error = %why, "policy unavailable");
            }
        }
        let idle = Duration::from_secs(cfg.session_idle_s.max(1) as u64);
        Ok(PlanCore {
            planners,
            workers: Arc::new(Semaphore::new(cfg.max_concurrent.max(1) as usize)),
            waiting: AtomicUsize::new(0),
            metrics: Metrics::new().map_err(ServiceError::internal)?,
            streams: SessionStore::new("stream", cfg.max_sessions as usize, idle),
            sims: SessionStore::new("simulator", cfg.max_sessions as usize, idle),
            model,
            cfg,
        })
    }

    pub fn config(&self) -> &CoreConfig {
        &self.cfg
    }

    fn limits(&self) -> RequestLimits {
        RequestLimits {
            max_cells: self.cfg.max_cells,
            max_predictions: self.cfg.max_predictions,
        }
    }

    /// Whether the generator is loaded.
    pub fn ready(&self) -> bool {
        self.model.generator.is_some()
    }

    /// Why the generator is not loaded.
    pub fn model_error(&self) -> Option<&str> {
        self.model.error.as_deref()
    }

    /// Publishes the open session counts.
    fn count_sessions(&self) {
        let g = &self.metrics.sessions;
        g.with_label_values(&["stream"])
            .set(self.streams.len() as i64);
        g.with_label_values(&["simulator"])
            .set(self.sims.len() as i64);
    }

    /// Drops idle sessions (called periodically by the server).
    pub fn sweep_sessions(&self) {
        self.streams.sweep();
        self.sims.sweep();
        self.count_sessions();
    }

    /// Runs `f` on the blocking pool under the worker limit and the deadline; records metrics.
    pub async fn run<T, F>(
        self: &Arc<Self>,
        op: &'static str,
        deadline_ms: u32,
        f: F,
    ) -> Result<T, ServiceError>
    where
        T: Send + 'static,
        F: FnOnce(&PlanCore, f64) -> Result<T, ServiceError> + Send + 'static,
    {
        self.run_with(op, deadline_ms, f, None).await
    }

    /// As [`PlanCore::run`], for work that opens a session: when its deadline passes or the
    /// client goes away, the client never learns the session's id, so `undo` closes it (at once
    /// when the work finished late, or when the still running work finishes).
    pub async fn run_opening<T, F>(
        self: &Arc<Self>,
        op: &'static str,
        deadline_ms: u32,
        f: F,
        undo: Undo<T>,
    ) -> Result<T, ServiceError>
    where
        T: Send + 'static,
        F: FnOnce(&PlanCore, f64) -> Result<T, ServiceError> + Send + 'static,
    {
        self.run_with(op, deadline_ms, f, Some(undo)).await
    }

    async fn run_with<T, F>(
        self: &Arc<Self>,
        op: &'static str,
        deadline_ms: u32,
        f: F,
        undo: Option<Undo<T>>,
    ) -> Result<T, ServiceError>
    where
        T: Send + 'static,
        F: FnOnce(&PlanCore, f64) -> Result<T, ServiceError> + Send + 'static,
    {
        let t0 = Instant::now();
        let deadline = self.deadline(deadline_ms);
        let result = self.run_inner(t0, deadline, f, undo).await;
        self.metrics
            .observe(op, t0.elapsed().as_secs_f64(), &result);
        if let Err(e) = &result {
            tracing::debug!(op, error = %e, "request failed");
        }
        result
    }

    fn deadline(&self, deadline_ms: u32) -> Duration {
        Duration::from_millis(if deadline_ms == 0 {
            self.cfg.deadline_ms
        } else {
            deadline_ms
        } as u64)
    }

    async fn run_inner<T, F>(
        self: &Arc<Self>,
        t0: Instant,
        deadline: Duration,
        f: F,
        undo: Option<Undo<T>>,
    ) -> Result<T, ServiceError>
    where
        T: Send + 'static,
        F: FnOnce(&PlanCore, f64) -> Result<T, ServiceError> + Send + 'static,
    {
        let permit = match self.workers.clone().try_acquire_owned() {
            Ok(p) => p,
            Err(_) => {
                let limit = self.cfg.max_queue as usize;
                if self.waiting.fetch_add(1, Ordering::SeqCst) >= limit {
                    self.waiting.fetch_sub(1, Ordering::SeqCst);
                    return Err(ServiceError::Overloaded(format!(
                        "all {} workers are busy and {limit} requests are queued; retry later",
                        self.cfg.max_concurrent
                    )));
                }
                self.metrics.queued.inc();
                let acquired =
                    tokio::time::timeout(deadline, self.workers.clone().acquire_owned()).await;
                self.waiting.fetch_sub(1, Ordering::SeqCst);
                self.metrics.queued.dec();
                match acquired {
                    Ok(Ok(p)) => p,
                    Ok(Err(_)) => return Err(ServiceError::Internal("worker pool closed".into())),
                    Err(_) => return Err(ServiceError::Deadline(deadline.as_millis() as u64)),
                }
            }
        };
        let queue_ms = ms(t0.elapsed());
        let core = self.clone();
        self.metrics.in_flight.inc();
        let task = tokio::task::spawn_blocking(move || {
            let _permit = permit;
            let r = f(&core, queue_ms).map(|value| Undelivered {
                value: Some(value),
                undo: undo.map(|u| (core.clone(), u)),
            });
            core.metrics.in_flight.dec();
            r
        });
        let left = deadline.saturating_sub(t0.elapsed());
        // Past this point every way out that does not hand the value to the client drops its
        // `Undelivered`, which undoes it: a missed deadline (now, or when the still running
        // work ends: tokio drops a task's output whose JoinHandle is gone), and a client that
        // went away (the handler's future, this one, is dropped).
        match tokio::time::timeout(left, task).await {
            // The timer may be polled after the worker finished (timer granularity, a busy
            // runtime): a result that came after the deadline is still a missed deadline.
            Ok(Ok(Ok(_))) if t0.elapsed() > deadline => {
                Err(ServiceError::Deadline(deadline.as_millis() as u64))
            }
            Ok(Ok(r)) => r.and_then(|u| {
                u.deliver()
                    .ok_or_else(|| ServiceError::Internal("a result was delivered twice".into()))
            }),
            Ok(Err(e)) => Err(ServiceError::Internal(format!(
                "the request's worker failed: {e}"
            ))),
            Err(_) => Err(ServiceError::Deadline(deadline.as_millis() as u64)),
        }
    }

    // ------------------------------------------------------------------ operations

    /// Version, models, planners and limits.
    pub fn info(&self) -> InfoResponse {
        let c = &self.cfg;
        InfoResponse {
            version: env!("CARGO_PKG_VERSION").to_string(),
            models: vec![self.model.info.clone()],
            explore_planners: planner_names(Task::Explore)
                .iter()
                .map(|s| s.to_string())
                .chain(self.planners.planners(Task::Explore))
                .collect(),
            navigate_planners: planner_names(Task::Navigate)
                .iter()
                .map(|s| s.to_string())
                .chain(self.planners.planners(Task::Navigate))
                .collect(),
            limits: Limits {
                max_cells: c.max_cells,
                max_predictions: c.max_predictions,
                max_body_bytes: c.max_body_bytes,
                max_sessions: c.max_sessions,
                max_concurrent: c.max_concurrent,
                max_queue: c.max_queue,
                session_idle_s: c.session_idle_s,
                deadline_ms: c.deadline_ms,
            },
            observation: ObservationShape {
                max_nodes: crate::graph::observe::MAX_NODES as u32,
                feature_dim: crate::graph::observe::NODE_DIM as u32,
                k_slots: crate::graph::K_SLOTS as u32,
                navigate_feature_dim: crate::graph::NAV_NODE_DIM as u32,
            },
        }
    }

    /// Runs the generator on `grid` around `robot`.
    fn predict_grid(
        &self,
        grid: &OccupancyGrid,
        robot: Pos,
        n: usize,
    ) -> Result<Prediction, ServiceError> {
        let g = self.model.generator.as_ref().ok_or_else(|| {
            ServiceError::Unavailable(format!(
                "layout prediction needs the generator model: {}",
                self.model.error.as_deref().unwrap_or("not loaded")
            ))
        })?;
        conditioning(n).map_err(|e| ServiceError::invalid("n_predictions", e.to_string()))?;
        g.predict_any(grid, robot, n).map_err(|e| match e {
            PredictError::Invalid(m) => ServiceError::invalid("grid.resolution", m),
            e => ServiceError::Internal(e.to_string()),
        })
    }

    /// Layout prediction only.
    pub fn predict_blocking(
        &self,
        req: &PredictRequest,
        queue_ms: f64,
    ) -> Result<PredictResponse, ServiceError> {
        let t0 = Instant::now();
        let limits = self.limits();
        let grid = request::grid(&req.grid, "grid", &limits)?;
        let robot = request::robot_cell(&grid, req.pose)?;
        let n = match request::n_predictions(req.n_predictions, &limits)? {
            0 => 4.min(self.cfg.max_predictions.max(1) as usize),
            n => n,
        };
        let validate_ms = ms(t0.elapsed());
        let t1 = Instant::now();
        let p = self.predict_grid(&grid, robot, n)?;
        let predict_ms = ms(t1.elapsed());
        let zs =
            conditioning(n).map_err(|e| ServiceError::invalid("n_predictions", e.to_string()))?;
        let timings = Timings {
            queue_ms,
            validate_ms,
            predict_ms,
            total_ms: queue_ms + ms(t0.elapsed()),
            ..Timings::default()
        };
        self.metrics.stages(&timings);
        Ok(PredictResponse {
            prediction: prediction_out(&p, zs, req.layouts, true, req.png)?,
            timings,
        })
    }

    /// One planning decision (stateless).
    pub fn plan_blocking(
        &self,
        req: &PlanRequest,
        queue_ms: f64,
    ) -> Result<PlanResponse, ServiceError> {
        self.plan_with(req, queue_ms, None)
    }

    fn plan_with(
        &self,
        req: &PlanRequest,
        queue_ms: f64,
        stream: Option<&mut StreamSession>,
    ) -> Result<PlanResponse, ServiceError> {
        let t0 = Instant::now();
        let limits = self.limits();
        let grid = request::grid(&req.grid, "grid", &limits)?;
        if let Some(s) = stream.as_deref() {
            check_stream_message(s, req, &grid)?;
        }
        let mut robot = request::robot_cell(&grid, req.pose)?;
        let task = Task::from(req.task);
        let goal = match (task, req.goal) {
            (Task::Navigate, None) => {
                return Err(ServiceError::invalid("goal", "navigation needs a goal"));
            }
            (Task::Navigate, Some(g)) => Some(request::goal_cell(&grid, g)?),
            (Task::Explore, Some(_)) => {
                return Err(ServiceError::invalid(
                    "goal",
                    "exploration takes no goal: send task navigate to drive to it, or leave the goal out",
                ));
            }
            (Task::Explore, None) => None,
        };
        // Within the tolerance and with nothing known to be in the way (a wall between the robot
        // and a goal 0.2 m away is not "reached").
        let at_goal = request::within_goal_tolerance(req, task)?
            && goal.is_some_and(|g| line_of_sight(&grid, robot, g, Blocking::Occupied));
        let sensed = robot;
        let radius = request::robot_radius_cells(req, &grid)?;
        let n = request::n_predictions(req.n_predictions, &limits)?;
        if n == 0 && (req.extras.predictions || req.extras.probability) {
            let field = if req.extras.predictions {
                "extras.predictions"
            } else {
                "extras.probability"
            };
            return Err(ServiceError::invalid(
                field,
                "the layouts and P(free) returned are those of this request's n_predictions \
                 predictions: ask for n_predictions 1..=7 (0 runs none)",
            ));
        }
        if n > 0 && self.model.generator.is_none() {
            return Err(ServiceError::Unavailable(format!(
                "n_predictions > 0 needs the generator model: {}",
                self.model.error.as_deref().unwrap_or("not loaded")
            )));
        }
        // Planning runs on the grid with known obstacles grown by the robot's radius (a robot
        // or goal within it of a wall keeps the way out, see `inflate`); layout prediction, the
        // pose and goal checks and the tolerance's line read the grid as sensed.
        // A stateless request's planner is built (its name checked) before the growing.
        let mut local_planner: Option<(Box<dyn Planner>, String)> = match stream {
            Some(_) => None,
            None => {
                let name = planner_name_or_default(&req.planner, task);
                let p = build_planner(&name, task, &self.planners)
                    .map_err(|e| ServiceError::invalid("planner", e.to_string()))?;
                Some((p, name))
            }
        };
        let t_grow = Instant::now();
        let grown = radius.map(|r| {
            let keep: Vec<Pos> = std::iter::once(robot).chain(goal).collect();
            inflate(&grid, r, &keep)
        });
        let plan_grid = grown.as_ref().unwrap_or(&grid);
        let grow_ms = ms(t_grow.elapsed());
        let mut local_graph: Option<BeliefGraph> = None;
        let params = GraphParams::for_resolution(grid.resolution());
        let (planner, graph_slot, anchor, planner_name): (
            &mut dyn Planner,
            &mut Option<BeliefGraph>,
            Pos,
            String,
        ) = match stream {
            Some(s) => {
                // Every planner plans from a node of the stream's lattice (the belief graph's,
                // or in navigation its own graph's, both anchored at the stream's anchor), so a
                // robot that stops off it (a real one, near its waypoint) is snapped to the
                // lattice point nearest it when it sees that point in known free space (else the
                // stream's lattice is re-anchored at the robot, and its graph rebuilt). Without
                // this the navigation planners answered ROBOT_IN_OBSTACLE to every pose off it.
                // A robot at its navigation goal stays there (the goal need not be a lattice
                // node): the planner answers GOAL_REACHED.
                if goal != Some(robot) && !at_goal {
                    robot = snap_to_graph(s, plan_grid, robot, params);
                }
                let StreamSession {
                    planner,
                    planner_name,
                    graph,
                    anchor,
                    ..
                } = s;
                (planner.as_mut(), graph, *anchor, planner_name.clone())
            }
            None => {
                let Some((p, name)) = local_planner.as_mut() else {
                    return Err(ServiceError::Internal(
                        "a stateless request without its planner".into(),
                    ));
                };
                (p.as_mut(), &mut local_graph, robot, name.clone())
            }
        };
        let validate_ms = ms(t0.elapsed()) - grow_ms;

        // Prediction.
        let t1 = Instant::now();
        let prediction = if n > 0 {
            Some(self.predict_grid(&grid, robot, n)?)
        } else {
            None
        };
        let predict_ms = ms(t1.elapsed());

        // Graph.
        let sensed_grid = grown.as_ref().map(|_| &grid);
        let t2 = Instant::now();
        if planner.needs_graph() {
            let g = graph_slot.get_or_insert_with(|| BeliefGraph::new(plan_grid, anchor, params));
            g.visit(robot);
            g.update_sensed(plan_grid, sensed_grid, robot);
        }
        let graph = graph_slot.as_ref();
        // Growing the obstacles is graph building too.
        let graph_ms = grow_ms + ms(t2.elapsed());

        // Plan.
        let t3 = Instant::now();
        let ctx = PlanContext {
            task,
            belief: plan_grid,
            robot,
            anchor,
            graph,
            goal,
            truth: None,
            sensed: sensed_grid,
        };
        let decision: Decision = if at_goal {
            Decision::stop(Status::GoalReached)
        } else if goal == Some(robot) && robot != sensed {
            // Snapped onto a goal that lies on the lattice: the robot is not there yet, but sees
            // it in known free space (the snap checked that), so it drives straight to it.
            Decision::along(vec![sensed, robot])
        } else {
            let d = planner
                .plan(&ctx)
                .map_err(|e| ServiceError::invalid("planner", e.to_string()))?;
            via_snap(d, sensed, robot, plan_grid, params.spacing)
        };
        let plan_ms = ms(t3.elapsed());

        let world = |p: Pos| {
            let w = grid.cell_to_world(p);
            Point { x: w[0], y: w[1] }
        };
        let zs = if n > 0 {
            conditioning(n).unwrap_or(&[])
        } else {
            &[]
        };
        let timings = Timings {
            queue_ms,
            validate_ms,
            predict_ms,
            graph_ms,
            plan_ms,
            total_ms: queue_ms + ms(t0.elapsed()),
        };
        self.metrics.stages(&timings);
        Ok(PlanResponse {
            status: decision.status.name().to_string(),
            waypoint: decision.waypoint.map(world),
            waypoint_cell: decision.waypoint.map(|p| CellIndex { x: p.x, y: p.y }),
            path: decision.path.iter().map(|&p| world(p)).collect(),
            prediction: prediction
                .as_ref()
                .filter(|_| req.extras.predictions || req.extras.probability)
                .map(|p| {
                    prediction_out(
                        p,
                        zs,
                        req.extras.predictions,
                        req.extras.probability,
                        req.extras.png,
                    )
                })
                .transpose()?,
            graph: match (req.extras.graph, graph) {
                (true, Some(g)) => Some(graph_out(g, plan_grid, robot)),
                _ => None,
            },
            timings,
            planner: planner_name,
            session: String::new(),
        })
    }

    // ------------------------------------------------------------------ streams

    /// Opens a planning stream for the task, planner and anchor (pose) of its first request.
    fn stream_open(&self, first: &PlanRequest) -> Result<String, ServiceError> {
        let limits = self.limits();
        let grid = request::grid(&first.grid, "grid", &limits)?;
        let robot = request::robot_cell(&grid, first.pose)?;
        let task = Task::from(first.task);
        let name = planner_name_or_default(&first.planner, task);
        let planner = build_planner(&name, task, &self.planners)
            .map_err(|e| ServiceError::invalid("planner", e.to_string()))?;
        let id = self.streams.insert(StreamSession {
            task,
            planner,
            planner_name: name,
            shape: (
                grid.width(),
                grid.height(),
                grid.resolution(),
                grid.origin(),
            ),
            graph: None,
            anchor: robot,
        })?;
        self.count_sessions();
        Ok(id)
    }

    /// Opens a stream with its first request and makes its first decision. A first request that
    /// fails (a navigation stream without a goal, too many predictions, ...) closes the session
    /// again: the client never got its id, so nothing else would.
    pub fn stream_start(
        &self,
        first: &PlanRequest,
        queue_ms: f64,
    ) -> Result<PlanResponse, ServiceError> {
        let id = self.stream_open(first)?;
        let r = self.stream_plan_blocking(&id, first, queue_ms);
        if r.is_err() {
            self.stream_close(&id);
        }
        r
    }

    /// One decision of a stream.
    pub fn stream_plan_blocking(
        &self,
        id: &str,
        req: &PlanRequest,
        queue_ms: f64,
    ) -> Result<PlanResponse, ServiceError> {
        let s = self.streams.get(id)?;
        let mut s = lock(&s);
        let mut r = self.plan_with(req, queue_ms, Some(&mut s))?;
        r.session = id.to_string();
        Ok(r)
    }

    /// Closes a stream.
    pub fn stream_close(&self, id: &str) -> bool {
        let r = self.streams.remove(id);
        self.count_sessions();
        r
    }

    // ------------------------------------------------------------------ simulator

    pub fn sim_reset_blocking(&self, req: &ResetRequest) -> Result<ResetResponse, ServiceError> {
        let sim = SimSession::reset(req, &self.limits())?;
        let (w, h, r) = sim.dims();
        let id = self.sims.insert(sim)?;
        self.count_sessions();
        let s = self.sims.get(&id)?;
        let s = lock(&s);
        let (start, goal) = s.start_goal();
        Ok(ResetResponse {
            state: s.state(&id),
            width: w,
            height: h,
            resolution: r,
            start,
            goal,
            max_nodes: s.max_nodes() as u32,
        })
    }

    pub fn sim_step_blocking(&self, req: &StepRequest) -> Result<StepResponse, ServiceError> {
        let s = self.sims.get(&req.session)?;
        let mut s = lock(&s);
        s.step(req, &self.planners, |g, robot, n| {
            self.predict_grid(g, robot, n)
        })?;
        Ok(StepResponse {
            state: s.state(&req.session),
        })
    }

    pub fn sim_observe_blocking(
        &self,
        req: &ObserveRequest,
    ) -> Result<ObserveResponse, ServiceError> {
        let s = self.sims.get(&req.session)?;
        let mut s = lock(&s);
        s.observe(req, &self.planners, |g, robot, n| {
            self.predict_grid(g, robot, n)
        })
    }

    /// Closes the stream an open started (its client missed the answer).
    pub fn stream_undo_open(&self, r: PlanResponse) {
        self.stream_close(&r.session);
    }

    /// Closes the episode a reset opened (its client missed the answer).
    pub fn sim_undo_reset(&self, r: ResetResponse) {
        self.sims.remove(&r.state.session);
        self.count_sessions();
    }

    pub fn sim_close(&self, req: &CloseRequest) -> CloseResponse {
        let closed = self.sims.remove(&req.session);
        self.count_sessions();
        CloseResponse { closed }
    }
}

/// A worker's result on its way to the client. Dropped without [`Undelivered::deliver`] (the
/// deadline passed, the client went away), it undoes what the work did: closes the session that
/// work opened, whose id the client will never learn.
struct Undelivered<T> {
    value: Option<T>,
    undo: Option<(Arc<PlanCore>, Undo<T>)>,
}

/// What undoes an undelivered result (closes the session it opened).
type Undo<T> = fn(&PlanCore, T);

impl<T> Undelivered<T> {
    fn deliver(mut self) -> Option<T> {
        self.undo = None;
        self.value.take()
    }
}

impl<T> Drop for Undelivered<T> {
    fn drop(&mut self) {
        if let (Some(v), Some((core, undo))) = (self.value.take(), self.undo.take()) {
            undo(&core, v);
        }
    }
}

/// The planner of a request, or the task's default (an empty name; the same for plans, streams
/// and simulator steps).
pub(crate) fn planner_name_or_default(name: &str, task: Task) -> String {
    if name.trim().is_empty() {
        match task {
            Task::Explore => "utility".to_string(),
            Task::Navigate => "astar".to_string(),
        }
    } else {
        name.trim().to_string()
    }
}

/// A stream's later messages keep its task, planner and grid shape (its graph is built on
/// them); checked before the pose, so a changed grid is named as such.
fn check_stream_message(
    s: &StreamSession,
    req: &PlanRequest,
    grid: &OccupancyGrid,
) -> Result<(), ServiceError> {
    if s.task != Task::from(req.task) {
        return Err(ServiceError::invalid(
            "task",
            format!(
                "this stream plans for {}; the task cannot change mid-stream",
                s.task.name()
            ),
        ));
    }
    let asked = req.planner.trim();
    if !asked.is_empty() && asked != s.planner_name {
        return Err(ServiceError::invalid(
            "planner",
            format!(
                "this stream plans with {}; open a new stream for {asked}",
                s.planner_name
            ),
        ));
    }
    let shape = (
        grid.width(),
        grid.height(),
        grid.resolution(),
        grid.origin(),
    );
    if shape != s.shape {
        return Err(ServiceError::invalid(
            "grid",
            format!(
                "this stream's grid is {}x{} at {} m with origin {:?}; every message must keep it",
                s.shape.0, s.shape.1, s.shape.2, s.shape.3
            ),
        ));
    }
    Ok(())
}

/// The planning cell of a streamed pose: the robot's own node, else the nearest lattice point
/// visible in known free space, else the graph is re-anchored at the robot.
fn snap_to_graph(
    s: &mut StreamSession,
    grid: &OccupancyGrid,
    robot: Pos,
    params: GraphParams,
) -> Pos {
    let sp = params.spacing;
    let rel = robot - s.anchor;
    let round = |v: i32| ((v as f64) / sp as f64).round() as i32 * sp;
    let lattice = Pos::new(s.anchor.x + round(rel.x), s.anchor.y + round(rel.y));
    if lattice == robot {
        return robot;
    }
    if grid.get(lattice) == Some(Cell::Free)
        && line_of_sight(grid, robot, lattice, Blocking::OccupiedOrUnknown)
    {
        return lattice;
    }
    s.anchor = robot;
    s.graph = None;
    robot
}

/// A decision made from `snapped`, the lattice point a robot at `sensed` was snapped to, for
/// the robot where it is: its path starts at `sensed`. The snap checked the line from the robot
/// to its lattice point, not to the planner's waypoint `w`, which a wall's corner (or the
/// unknown) may hide. Then the waypoint is the farthest cell of the planner's first edge (the
/// line from the lattice point to `w`, as `line_of_sight` walks it) that the robot sees and that
/// sees `w`; when that is nearer the robot than a quarter of the lattice `spacing` (a robot that
/// stops near its waypoint may count it as reached already, and stall), it is the free cell
/// within half a spacing of the lattice point, farther than that from the robot, that the robot
/// sees and that sees `w`, on the shortest way to `w` (on a grid of at most 33 x 33 such cells;
/// if there is none, the near one stays).
fn via_snap(
    mut d: Decision,
    sensed: Pos,
    snapped: Pos,
    grid: &OccupancyGrid,
    spacing: i32,
) -> Decision {
    if sensed == snapped || d.path.first() != Some(&snapped) {
        return d;
    }
    let sees = |a: Pos, b: Pos| line_of_sight(grid, a, b, Blocking::OccupiedOrUnknown);
    match d.waypoint {
        Some(w) if w != snapped && d.path.get(1) == Some(&w) && !sees(sensed, w) => {
            let mut edge = Vec::new();
            walk_between(snapped, w, |p| {
                edge.push(p);
                true
            });
            if edge.first() != Some(&snapped) {
                edge.reverse();
            }
            let near = edge
                .into_iter()
                .take_while(|&p| sees(sensed, p))
                .filter(|&p| sees(p, w))
                .last()
                .unwrap_or(snapped);
            let min_step = spacing as f64 / 4.0;
            let far_enough = |p: Pos| (p.dist2(sensed) as f64) >= min_step * min_step;
            let seen = if far_enough(near) {
                near
            } else {
                // At most 33 x 33 candidates whatever the resolution, tried shortest way first.
                let h = (spacing / 2).max(1);
                let stride = (spacing / 16).max(1);
                let n = h / stride;
                let len = |a: Pos, b: Pos| (a.dist2(b) as f64).sqrt();
                let mut cands: Vec<(f64, Pos)> = (-n..=n)
                    .flat_map(|j| {
                        (-n..=n)
                            .map(move |i| Pos::new(snapped.x + i * stride, snapped.y + j * stride))
                    })
                    .filter(|&p| grid.get(p) == Some(Cell::Free) && far_enough(p))
                    .map(|p| (len(sensed, p) + len(p, w), p))
                    .collect();
                cands.sort_by(|a, b| a.0.total_cmp(&b.0));
                cands
                    .into_iter()
                    .map(|(_, p)| p)
                    .find(|&p| sees(sensed, p) && sees(p, w))
                    .unwrap_or(near)
            };
            d.waypoint = Some(seen);
            d.path[0] = seen;
            d.path.insert(0, sensed);
        }
        // It drives straight to the waypoint from where it is.
        _ => d.path[0] = sensed,
    }
    d
}

/// A grid's size and placement for the wire, without its cells.
fn grid_shape_out(g: &OccupancyGrid) -> GridOut {
    GridOut {
        width: g.width() as u32,
        height: g.height() as u32,
        resolution: g.resolution(),
        origin: Point {
            x: g.origin()[0],
            y: g.origin()[1],
        },
        data: Vec::new(),
        png: None,
    }
}

/// A grid for the wire.
pub fn grid_out(g: &OccupancyGrid) -> GridOut {
    GridOut {
        data: to_ros_int8(g),
        ..grid_shape_out(g)
    }
}

/// A grid for the wire as a PNG (`extras.png`).
fn grid_out_png(g: &OccupancyGrid) -> Result<GridOut, ServiceError> {
    let png = encode_belief_png_unfiltered(g).map_err(ServiceError::internal)?;
    Ok(GridOut {
        png: Some(png),
        ..grid_shape_out(g)
    })
}

fn probability_out(p: &ProbabilityGrid, png: bool) -> Result<ProbabilityMap, ServiceError> {
    let (p_free, png) = if png {
        let grey: Vec<u8> = p
            .values()
            .iter()
            .map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            .collect();
        let bytes =
            encode_grey_png_unfiltered(p.width, p.height, &grey).map_err(ServiceError::internal)?;
        (Vec::new(), Some(bytes))
    } else {
        (p.values().to_vec(), None)
    };
    Ok(ProbabilityMap {
        width: p.width as u32,
        height: p.height as u32,
        resolution: p.resolution,
        origin: Point {
            x: p.origin[0],
            y: p.origin[1],
        },
        p_free,
        png,
    })
}

fn prediction_out(
    p: &Prediction,
    zs: &[[f32; 3]],
    layouts: bool,
    probability: bool,
    png: bool,
) -> Result<PredictionOut, ServiceError> {
    let layouts = match (layouts, png) {
        (false, _) => Vec::new(),
        (true, false) => p.layouts.iter().map(grid_out).collect(),
        (true, true) => p
            .layouts
            .iter()
            .map(grid_out_png)
            .collect::<Result<_, _>>()?,
    };
    Ok(PredictionOut {
        layouts,
        z: zs.iter().flatten().copied().collect(),
        probability: probability
            .then(|| probability_out(&p.p_free, png))
            .transpose()?,
    })
}

fn graph_out(g: &BeliefGraph, grid: &OccupancyGrid, robot: Pos) -> GraphOut {
    let nodes = g
        .nodes()
        .iter()
        .map(|n| {
            let w = grid.cell_to_world(n.cell);
            GraphNode {
                position: Point { x: w[0], y: w[1] },
                cell: CellIndex {
                    x: n.cell.x,
                    y: n.cell.y,
                },
                utility: n.utility,
                visited: n.visited,
                neighbours: n.neighbours().collect(),
            }
        })
        .collect();
    GraphOut {
        nodes,
        robot_node: g.node_at(robot).unwrap_or(crate::graph::NO_NODE),
    }
}
