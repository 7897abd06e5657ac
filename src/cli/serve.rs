//! `cogniplan serve`: the gRPC and HTTP planning service. Every flag also reads an environment
//! variable (shown in `--help`), so containers are configured without a command line.

use anyhow::{Context, Result};
use clap::Args;
use cogniplan::service::{CoreConfig, ServeConfig, serve};
use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// gRPC address.
    #[arg(long, env = "COGNIPLAN_GRPC", default_value = "0.0.0.0:50051")]
    grpc: SocketAddr,
    /// HTTP address.
    #[arg(long, env = "COGNIPLAN_HTTP", default_value = "0.0.0.0:8080")]
    http: SocketAddr,
    /// Serve HTTP only.
    #[arg(long, env = "COGNIPLAN_NO_GRPC")]
    no_grpc: bool,
    /// Serve gRPC only.
    #[arg(long, env = "COGNIPLAN_NO_HTTP")]
    no_http: bool,
    /// Load models (generator.onnx, manifest.json) from this folder instead of the embedded ones.
    #[arg(long, env = "COGNIPLAN_MODELS")]
    models: Option<PathBuf>,
    /// Do not load any model (classic planners only).
    #[arg(long, env = "COGNIPLAN_NO_MODELS")]
    no_models: bool,
    /// Largest grid accepted, in cells.
    #[arg(long, env = "COGNIPLAN_MAX_CELLS", default_value_t = 4096 * 4096)]
    max_cells: u64,
    /// Most layout predictions per request (at most 7).
    #[arg(long, env = "COGNIPLAN_MAX_PREDICTIONS", default_value_t = 7)]
    max_predictions: u32,
    /// Largest request body / gRPC message, bytes.
    #[arg(long, env = "COGNIPLAN_MAX_BODY_BYTES", default_value_t = 64 << 20)]
    max_body_bytes: u64,
    /// Most open sessions per kind (streams, simulator episodes).
    #[arg(long, env = "COGNIPLAN_MAX_SESSIONS", default_value_t = 256)]
    max_sessions: u32,
    /// Requests computed at once (default: the number of CPUs).
    #[arg(long, env = "COGNIPLAN_MAX_CONCURRENT")]
    max_concurrent: Option<u32>,
    /// Requests allowed to wait for a worker; more are refused (HTTP 429 / RESOURCE_EXHAUSTED).
    #[arg(long, env = "COGNIPLAN_MAX_QUEUE", default_value_t = 64)]
    max_queue: u32,
    /// Idle sessions expire after this many seconds.
    #[arg(long, env = "COGNIPLAN_SESSION_IDLE_S", default_value_t = 300)]
    session_idle_s: u32,
    /// Default per-request deadline, milliseconds.
    #[arg(long, env = "COGNIPLAN_DEADLINE_MS", default_value_t = 30_000)]
    deadline_ms: u32,
    /// HTTP/1: seconds a client gets to send a request's headers after connecting or after its
    /// previous response; idle keep-alive connections close after it too (0: no bound).
    #[arg(long, env = "COGNIPLAN_HEADER_TIMEOUT_S", default_value_t = 30)]
    header_timeout_s: u32,
    /// HTTP/2 and gRPC: ping each connection this often and close it when a ping goes unanswered
    /// as long (TCP keepalive too on the gRPC port), so a client that dropped off the network
    /// ends its stream (0: off).
    #[arg(long, env = "COGNIPLAN_KEEPALIVE_S", default_value_t = 30)]
    keepalive_s: u32,
    /// ONNX Runtime intra-op threads per model session (default: the number of CPUs). The
    /// generator keeps up to (CPUs / this) sessions for concurrent requests.
    #[arg(long, env = "COGNIPLAN_ORT_THREADS")]
    ort_threads: Option<usize>,
    /// After SIGTERM, seconds that in-flight requests and open connections get to finish before
    /// the server exits anyway.
    #[arg(long, env = "COGNIPLAN_DRAIN_TIMEOUT_S", default_value_t = 30.0)]
    drain_timeout_s: f64,
    /// Log format.
    #[arg(long, env = "COGNIPLAN_LOG_FORMAT", default_value = "text", value_parser = ["text", "json"])]
    log_format: String,
}

fn init_logs(format: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // Colour only on a terminal: logs redirected to a file stay plain text.
    let b = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stdout().is_terminal())
        .with_target(false);
    let _ = if format == "json" {
        b.json().try_init()
    } else {
        b.try_init()
    };
}

pub fn run(a: ServeArgs) -> Result<()> {
    init_logs(&a.log_format);
    let mut core = CoreConfig {
        max_cells: a.max_cells,
        max_predictions: a.max_predictions,
        max_body_bytes: a.max_body_bytes,
        max_sessions: a.max_sessions,
        max_queue: a.max_queue,
        session_idle_s: a.session_idle_s,
        deadline_ms: a.deadline_ms,
        header_timeout_s: a.header_timeout_s,
        keepalive_s: a.keepalive_s,
        models_dir: a.models,
        no_models: a.no_models,
        ..CoreConfig::default()
    };
    if let Some(m) = a.max_concurrent {
        core.max_concurrent = m.max(1);
    }
    if let Some(t) = a.ort_threads {
        core.ort_threads = t.max(1);
    }
    let cfg = ServeConfig {
        grpc: (!a.no_grpc).then_some(a.grpc),
        http: (!a.no_http).then_some(a.http),
        core,
        drain: std::time::Duration::try_from_secs_f64(a.drain_timeout_s).map_err(|_| {
            anyhow::anyhow!(
                "--drain-timeout-s must be a number of seconds >= 0 (got {})",
                a.drain_timeout_s
            )
        })?,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    rt.block_on(serve(cfg, cogniplan::service::server::shutdown_signal()))?;
    Ok(())
}

/// `cogniplan health`: exits 0 when the URL answers 200 (the container's health check, so the
/// runtime image needs no curl).
#[derive(Args, Debug)]
pub struct HealthArgs {
    /// The URL to probe.
    #[arg(long, default_value = "http://127.0.0.1:8080/healthz")]
    url: String,
    /// Give up after this many milliseconds.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

pub fn health(a: HealthArgs) -> Result<()> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    let status = rt.block_on(async {
        reqwest::Client::builder()
            .timeout(std::time::Duration::from_millis(a.timeout_ms))
            .build()?
            .get(&a.url)
            .send()
            .await
            .map(|r| r.status())
    });
    match status {
        Ok(s) if s.is_success() => {
            println!("{} {}", a.url, s);
            Ok(())
        }
        Ok(s) => anyhow::bail!("{} answered {s}", a.url),
        Err(e) => anyhow::bail!("{} is not reachable: {}", a.url, super::error_chain(&e)),
    }
}
