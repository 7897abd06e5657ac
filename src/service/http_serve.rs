//! The HTTP front end's connection loop: hyper's HTTP/1.1 + HTTP/2 server over the axum router,
//! with a header read timeout and graceful shutdown.
//!
//! `axum::serve` sets no timer on hyper's connections, so a client that opens a connection and
//! sends half a request line, or keeps an idle keep-alive connection, holds it (and a file
//! descriptor) for as long as it likes. Here every HTTP/1 connection must send a request's headers
//! within the header timeout of opening, and of its previous response: the same bound closes
//! idle keep-alive connections. HTTP/2 connections are pinged, as the gRPC server's are.

use axum::Router;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use std::future::Future;
use std::time::Duration;
use tokio::net::TcpListener;

/// Serves `app` on `listener` until `stop` resolves, then waits for open connections to finish
/// their in-flight requests (the caller bounds that wait with its drain timeout).
/// `header_timeout`: `None` for no bound. `keepalive`: HTTP/2 ping interval and timeout
/// (`None`: no pings).
pub(super) async fn serve_http(
    listener: TcpListener,
    app: Router,
    header_timeout: Option<Duration>,
    keepalive: Option<Duration>,
    stop: impl Future<Output = ()>,
) {
    let mut builder = Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(header_timeout);
    let mut h2 = builder.http2();
    h2.timer(TokioTimer::new()).keep_alive_interval(keepalive);
    if let Some(k) = keepalive {
        h2.keep_alive_timeout(k);
    }
    let graceful = GracefulShutdown::new();
    let mut stop = std::pin::pin!(stop);
    loop {
        let accepted = tokio::select! {
            a = listener.accept() => a,
            _ = stop.as_mut() => break,
        };
        let (stream, peer) = match accepted {
            Ok(a) => a,
            Err(e) => {
                // Out of file descriptors and the like: the listener itself is fine, so wait a
                // moment instead of spinning (or until the stop), then accept again.
                tracing::warn!(error = %e, "HTTP accept failed");
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_millis(100)) => continue,
                    _ = stop.as_mut() => break,
                }
            }
        };
        // TCP_NODELAY: without it small responses wait for the peer's delayed ACK (~40 ms).
        let _ = stream.set_nodelay(true);
        let service = TowerToHyperService::new(app.clone());
        let conn = builder
            .serve_connection_with_upgrades(TokioIo::new(stream), service)
            .into_owned();
        let conn = graceful.watch(conn);
        tokio::spawn(async move {
            if let Err(e) = conn.await {
                tracing::debug!(%peer, error = %e, "HTTP connection ended with an error");
            }
        });
    }
    drop(listener);
    graceful.shutdown().await;
}
