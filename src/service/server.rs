//! Running the service: the gRPC server (with standard health checking and reflection) and the
//! HTTP server over one shared core, a session sweeper, and graceful shutdown.

use super::core::{CoreConfig, PlanCore};
use super::grpc::{PlannerService, SimulatorService};
use super::proto::planner_server::PlannerServer;
use super::proto::simulator_server::SimulatorServer;
use super::{ServiceError, http, http_serve, proto};
use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// Where to listen and how the core is set up.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// gRPC address (`None`: no gRPC server).
    pub grpc: Option<SocketAddr>,
    /// HTTP address (`None`: no HTTP server).
    pub http: Option<SocketAddr>,
    pub core: CoreConfig,
    /// After the shutdown signal, how long in-flight requests and open connections may take to
    /// finish before the server exits anyway (a client that stalls mid-request must not hold
    /// the process).
    pub drain: std::time::Duration,
}

/// A running server.
pub struct RunningServer {
    pub core: Arc<PlanCore>,
    pub grpc_addr: Option<SocketAddr>,
    pub http_addr: Option<SocketAddr>,
    stop: watch::Sender<bool>,
    tasks: Vec<JoinHandle<Result<(), ServiceError>>>,
}

impl RunningServer {
    /// Asks both servers to stop accepting requests and waits until in-flight ones finish.
    pub async fn shutdown(self) -> Result<(), ServiceError> {
        let _ = self.stop.send(true);
        self.wait().await
    }

    /// Waits until the servers stop.
    pub async fn wait(self) -> Result<(), ServiceError> {
        for t in self.tasks {
            t.await
                .map_err(|e| ServiceError::Internal(format!("server task failed: {e}")))??;
        }
        Ok(())
    }

    /// A handle that stops the servers when `true` is sent.
    pub fn stopper(&self) -> watch::Sender<bool> {
        self.stop.clone()
    }
}

/// Resolves once the stop signal turns `true`, or its sender is gone (the servers, the session
/// sweeper and open gRPC streams all end on it).
pub(super) async fn stopped(mut rx: watch::Receiver<bool>) {
    while !*rx.borrow() {
        if rx.changed().await.is_err() {
            return;
        }
    }
}

/// A setting in whole seconds where 0 means off.
fn seconds_or_off(s: u32) -> Option<Duration> {
    (s > 0).then(|| Duration::from_secs(s as u64))
}

fn bind_err(what: &str, addr: SocketAddr, e: std::io::Error) -> ServiceError {
    ServiceError::Unavailable(format!(
        "cannot listen for {what} on {addr}: {e} (is another server using the port? pick another with --{what}-addr)"
    ))
}

/// Starts the servers on already bound listeners (tests bind port 0).
pub async fn start(
    core_cfg: CoreConfig,
    grpc: Option<TcpListener>,
    http_listener: Option<TcpListener>,
) -> Result<RunningServer, ServiceError> {
    let core = Arc::new(tokio::task::block_in_place(|| PlanCore::new(core_cfg))?);
    let (stop, rx) = watch::channel(false);
    let mut tasks = Vec::new();
    let limit = core.config().max_body_bytes.min(usize::MAX as u64) as usize;

    // Session sweeper.
    {
        let core = core.clone();
        let rx = rx.clone();
        tasks.push(tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_secs(10));
            loop {
                tokio::select! {
                    _ = tick.tick() => core.sweep_sessions(),
                    _ = stopped(rx.clone()) => return Ok(()),
                }
            }
        }));
    }

    let keepalive = seconds_or_off(core.config().keepalive_s);
    let mut grpc_addr = None;
    if let Some(listener) = grpc {
        grpc_addr = listener.local_addr().ok();
        let (reporter, health) = tonic_health::server::health_reporter();
        reporter
            .set_serving::<PlannerServer<PlannerService>>()
            .await;
        reporter
            .set_serving::<SimulatorServer<SimulatorService>>()
            .await;
        let reflection = tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(proto::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
            .build_v1()
            .map_err(|e| ServiceError::Internal(format!("gRPC reflection: {e}")))?;
        let planner = PlannerServer::new(PlannerService::new(core.clone(), rx.clone()))
            .max_decoding_message_size(limit)
            .max_encoding_message_size(usize::MAX);
        let simulator = SimulatorServer::new(SimulatorService::new(core.clone()))
            .max_decoding_message_size(limit)
            .max_encoding_message_size(usize::MAX);
        // TCP_NODELAY: without it small responses wait for the peer's delayed ACK (~40 ms).
        let incoming = tonic::transport::server::TcpIncoming::from(listener)
            .with_nodelay(Some(true))
            .with_keepalive(keepalive);
        let rx = rx.clone();
        tasks.push(tokio::spawn(async move {
            tonic::transport::Server::builder()
                .http2_keepalive_interval(keepalive)
                .http2_keepalive_timeout(keepalive)
                .add_service(health)
                .add_service(reflection)
                .add_service(planner)
                .add_service(simulator)
                .serve_with_incoming_shutdown(incoming, stopped(rx))
                .await
                .map_err(|e| ServiceError::Internal(format!("gRPC server: {e}")))
        }));
    }

    let mut http_addr = None;
    if let Some(listener) = http_listener {
        http_addr = listener.local_addr().ok();
        let app = http::router(core.clone());
        let header_timeout = seconds_or_off(core.config().header_timeout_s);
        let rx = rx.clone();
        tasks.push(tokio::spawn(async move {
            http_serve::serve_http(listener, app, header_timeout, keepalive, stopped(rx)).await;
            Ok(())
        }));
    }
    Ok(RunningServer {
        core,
        grpc_addr,
        http_addr,
        stop,
        tasks,
    })
}

/// Binds the configured addresses, serves until `shutdown` resolves, then drains.
pub async fn serve(
    cfg: ServeConfig,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServiceError> {
    let grpc = match cfg.grpc {
        Some(a) => Some(
            TcpListener::bind(a)
                .await
                .map_err(|e| bind_err("grpc", a, e))?,
        ),
        None => None,
    };
    let http_l = match cfg.http {
        Some(a) => Some(
            TcpListener::bind(a)
                .await
                .map_err(|e| bind_err("http", a, e))?,
        ),
        None => None,
    };
    let drain = cfg.drain;
    let server = start(cfg.core, grpc, http_l).await?;
    if let Some(a) = server.grpc_addr {
        tracing::info!(addr = %a, "gRPC listening (cogniplan.v1.Planner, cogniplan.v1.Simulator, health, reflection)");
    }
    if let Some(a) = server.http_addr {
        tracing::info!(addr = %a, "HTTP listening (/v1/..., /openapi.json, /healthz, /readyz, /metrics)");
    }
    shutdown.await;
    tracing::info!(
        drain_s = drain.as_secs_f64(),
        "shutting down: finishing in-flight requests"
    );
    match tokio::time::timeout(drain, server.shutdown()).await {
        Ok(r) => r,
        Err(_) => {
            tracing::warn!(
                drain_s = drain.as_secs_f64(),
                "connections still open after the drain timeout; exiting without them"
            );
            Ok(())
        }
    }
}

/// Resolves on SIGTERM or Ctrl-C.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}
