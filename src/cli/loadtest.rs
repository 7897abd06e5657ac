//! `cogniplan loadtest`: a load benchmark against a running server. It sends the same planning
//! request (a mid-exploration belief of a generated held-out map) from C concurrent clients and
//! reports requests/s and latency percentiles per concurrency level, as a table and JSON.

use anyhow::{Context, Result, bail};
use clap::Args;
use cogniplan::service::proto as pb;
use cogniplan::service::{api, sample};
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct LoadtestArgs {
    /// Server address: http://HOST:PORT (gRPC with --protocol grpc, HTTP/JSON with http).
    #[arg(long, default_value = "http://127.0.0.1:50051")]
    url: String,
    /// grpc or http.
    #[arg(long, default_value = "grpc", value_parser = ["grpc", "http"])]
    protocol: String,
    /// Planner of the requests.
    #[arg(long, default_value = "nearest")]
    planner: String,
    /// Layout predictions per request (0 = planning only).
    #[arg(long, default_value_t = 0)]
    predictions: u32,
    /// Concurrency levels (comma-separated).
    #[arg(long, default_value = "1,4,16", value_delimiter = ',')]
    concurrency: Vec<usize>,
    /// Requests per client at each level.
    #[arg(long, default_value_t = 50)]
    requests: usize,
    /// The map the request's belief comes from.
    #[arg(long, default_value = "generated:room:1000000")]
    map: String,
    /// Exploration steps (nearest planner) before the belief is taken.
    #[arg(long, default_value_t = 10)]
    steps: usize,
    /// Write the results as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(serde::Serialize)]
struct Level {
    concurrency: usize,
    requests: usize,
    errors: usize,
    seconds: f64,
    requests_per_s: f64,
    p50_ms: f64,
    p90_ms: f64,
    p99_ms: f64,
    max_ms: f64,
    /// The first failed request's error, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    first_error: Option<String>,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

async fn one_level(a: &LoadtestArgs, req: &api::PlanRequest, c: usize) -> Result<Level> {
    let mut tasks = Vec::new();
    let t0 = Instant::now();
    for _ in 0..c {
        let n = a.requests;
        let url = a.url.clone();
        if a.protocol == "grpc" {
            let msg = sample::to_proto(req);
            tasks.push(tokio::spawn(async move {
                let mut lat = Vec::with_capacity(n);
                let mut errors = 0usize;
                let mut first = None;
                let mut client = match pb::planner_client::PlannerClient::connect(url).await {
                    Ok(c) => c.max_decoding_message_size(usize::MAX),
                    Err(e) => return (lat, n, Some(format!("cannot connect: {e}"))),
                };
                for _ in 0..n {
                    let t = Instant::now();
                    match client.plan(msg.clone()).await {
                        Ok(_) => lat.push(t.elapsed().as_secs_f64() * 1000.0),
                        Err(e) => {
                            errors += 1;
                            first.get_or_insert_with(|| format!("{:?}: {}", e.code(), e.message()));
                        }
                    }
                }
                (lat, errors, first)
            }));
        } else {
            let body = serde_json::to_vec(req)?;
            tasks.push(tokio::spawn(async move {
                let mut lat = Vec::with_capacity(n);
                let mut errors = 0usize;
                let mut first = None;
                let client = reqwest::Client::new();
                let endpoint = format!("{}/v1/plan", url.trim_end_matches('/'));
                for _ in 0..n {
                    let t = Instant::now();
                    let r = client
                        .post(&endpoint)
                        .header("content-type", "application/json")
                        .body(body.clone())
                        .send()
                        .await;
                    match r {
                        Ok(resp) if resp.status().is_success() => {
                            let _ = resp.bytes().await;
                            lat.push(t.elapsed().as_secs_f64() * 1000.0)
                        }
                        Ok(resp) => {
                            errors += 1;
                            let status = resp.status();
                            let body = resp.text().await.unwrap_or_default();
                            first.get_or_insert_with(|| format!("HTTP {status}: {body}"));
                        }
                        Err(e) => {
                            errors += 1;
                            first.get_or_insert_with(|| super::error_chain(&e));
                        }
                    }
                }
                (lat, errors, first)
            }));
        }
    }
    let mut lat = Vec::new();
    let mut errors = 0;
    let mut first_error = None;
    for t in tasks {
        let (l, e, f) = t.await?;
        lat.extend(l);
        errors += e;
        first_error = first_error.or(f);
    }
    let secs = t0.elapsed().as_secs_f64();
    lat.sort_by(f64::total_cmp);
    Ok(Level {
        concurrency: c,
        requests: lat.len() + errors,
        errors,
        seconds: secs,
        requests_per_s: lat.len() as f64 / secs.max(1e-9),
        p50_ms: percentile(&lat, 0.5),
        p90_ms: percentile(&lat, 0.9),
        p99_ms: percentile(&lat, 0.99),
        max_ms: lat.last().copied().unwrap_or(f64::NAN),
        first_error,
    })
}

pub fn run(a: LoadtestArgs) -> Result<()> {
    if a.concurrency.is_empty() || a.concurrency.contains(&0) {
        bail!("--concurrency needs levels >= 1, e.g. 1,4,16");
    }
    if a.requests == 0 {
        bail!("--requests must be at least 1");
    }
    let req =
        sample::exploration_request(&a.map, a.steps, &a.planner).map_err(anyhow::Error::msg)?;
    let req = api::PlanRequest {
        n_predictions: a.predictions,
        ..req
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let mut levels = Vec::new();
    println!(
        "loadtest {} {} planner={} predictions={} ({} requests per client)",
        a.protocol, a.url, a.planner, a.predictions, a.requests
    );
    println!("| concurrency | requests | errors | req/s | p50 ms | p90 ms | p99 ms | max ms |");
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    for &c in &a.concurrency {
        let lvl = rt.block_on(one_level(&a, &req, c))?;
        println!(
            "| {} | {} | {} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} |",
            lvl.concurrency,
            lvl.requests,
            lvl.errors,
            lvl.requests_per_s,
            lvl.p50_ms,
            lvl.p90_ms,
            lvl.p99_ms,
            lvl.max_ms
        );
        levels.push(lvl);
        std::thread::sleep(Duration::from_millis(200));
    }
    if let Some(out) = &a.out {
        std::fs::write(out, serde_json::to_string_pretty(&levels)?)
            .with_context(|| format!("cannot write {}", out.display()))?;
    }
    if let Some(l) = levels.iter().find(|l| l.errors == l.requests) {
        bail!(
            "every request at concurrency {} failed; the first: {}",
            l.concurrency,
            l.first_error.as_deref().unwrap_or("(no message)")
        );
    }
    if let Some(e) = levels.iter().find_map(|l| l.first_error.as_deref()) {
        eprintln!("warning: some requests failed; the first: {e}");
    }
    Ok(())
}
