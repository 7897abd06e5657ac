//! `cogniplan serve` as a process: it logs its addresses, answers health checks and planning
//! requests, and exits cleanly on SIGTERM, also with a client stalled mid-request.

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Starts `cogniplan serve` on free loopback ports with `extra` flags; returns the process and
/// the HTTP address it logged.
fn start_serve(extra: &[&str]) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_cogniplan"))
        .args([
            "serve",
            "--grpc",
            "127.0.0.1:0",
            "--http",
            "127.0.0.1:0",
            "--no-models",
        ])
        .args(extra)
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start cogniplan serve");
    let stdout = child.stdout.take().expect("stdout");
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut http = None;
    let t0 = Instant::now();
    while http.is_none() && t0.elapsed() < Duration::from_secs(30) {
        if let Ok(line) = rx.recv_timeout(Duration::from_millis(200))
            && line.contains("HTTP listening")
        {
            http = line
                .split_whitespace()
                .find_map(|w| w.strip_prefix("addr=").map(str::to_string));
        }
    }
    let Some(addr) = http else {
        let _ = child.kill();
        panic!("serve did not log its HTTP address");
    };
    (child, addr)
}

/// Sends SIGTERM and waits (at most 20 s) for a clean exit.
fn stop_with_sigterm(mut child: Child) {
    let ok = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(ok.success());
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("wait") {
            assert!(s.success(), "serve exits 0 after SIGTERM, got {s}");
            break;
        }
        if t0.elapsed() > Duration::from_secs(20) {
            let _ = child.kill();
            panic!("serve did not stop within 20 s of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn serve_answers_and_stops_on_sigterm() {
    let (child, addr) = start_serve(&[]);
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let status = rt.block_on(async {
        reqwest::get(format!("http://{addr}/healthz"))
            .await
            .map(|r| r.status().as_u16())
    });
    assert_eq!(status.ok(), Some(200));
    stop_with_sigterm(child);
}

/// A client that stalls halfway through a request does not keep the server from exiting:
/// after the drain timeout (1 s here) it exits 0 with the connection still open.
#[test]
fn a_stalled_client_does_not_hold_the_shutdown() {
    let (child, addr) = start_serve(&["--drain-timeout-s", "1"]);
    let mut stalled = std::net::TcpStream::connect(&addr).expect("connect");
    stalled
        .write_all(
            b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n\
              Content-Length: 1000\r\n\r\n{\"a\":",
        )
        .expect("send a partial request");
    // The request has reached the server before the signal.
    std::thread::sleep(Duration::from_millis(300));
    stop_with_sigterm(child);
    drop(stalled);
}
