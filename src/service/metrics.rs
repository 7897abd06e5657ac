//! Prometheus metrics: requests, errors and latency histograms per operation and per stage
//! (validate, predict, graph, plan), in-flight work and open sessions.

use super::ServiceError;
use super::api::Timings;
use prometheus::{
    Encoder, HistogramOpts, HistogramVec, IntCounterVec, IntGauge, IntGaugeVec, Opts, Registry,
    TextEncoder,
};

/// The server's metrics, in their own registry.
pub struct Metrics {
    registry: Registry,
    requests: IntCounterVec,
    errors: IntCounterVec,
    latency: HistogramVec,
    stages: HistogramVec,
    pub in_flight: IntGauge,
    pub queued: IntGauge,
    pub sessions: IntGaugeVec,
}

const BUCKETS: &[f64] = &[
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0,
];

impl Metrics {
    /// Fresh metrics.
    pub fn new() -> Result<Metrics, prometheus::Error> {
        let registry = Registry::new_custom(Some("cogniplan".into()), None)?;
        let requests = IntCounterVec::new(
            Opts::new("requests_total", "Requests by operation"),
            &["op"],
        )?;
        let errors = IntCounterVec::new(
            Opts::new(
                "errors_total",
                "Failed requests by operation and error kind",
            ),
            &["op", "kind"],
        )?;
        let latency = HistogramVec::new(
            HistogramOpts::new("request_seconds", "Request latency by operation")
                .buckets(BUCKETS.to_vec()),
            &["op"],
        )?;
        let stages = HistogramVec::new(
            HistogramOpts::new(
                "stage_seconds",
                "Time per stage (queue, validate, predict, graph, plan)",
            )
            .buckets(BUCKETS.to_vec()),
            &["stage"],
        )?;
        let in_flight = IntGauge::new("in_flight", "Requests being computed")?;
        let queued = IntGauge::new("queued", "Requests waiting for a worker")?;
        let sessions = IntGaugeVec::new(Opts::new("sessions", "Open sessions by kind"), &["kind"])?;
        registry.register(Box::new(requests.clone()))?;
        registry.register(Box::new(errors.clone()))?;
        registry.register(Box::new(latency.clone()))?;
        registry.register(Box::new(stages.clone()))?;
        registry.register(Box::new(in_flight.clone()))?;
        registry.register(Box::new(queued.clone()))?;
        registry.register(Box::new(sessions.clone()))?;
        Ok(Metrics {
            registry,
            requests,
            errors,
            latency,
            stages,
            in_flight,
            queued,
            sessions,
        })
    }

    /// Records one finished request.
    pub fn observe<T>(&self, op: &str, seconds: f64, result: &Result<T, ServiceError>) {
        self.requests.with_label_values(&[op]).inc();
        self.latency.with_label_values(&[op]).observe(seconds);
        if let Err(e) = result {
            self.errors.with_label_values(&[op, e.kind()]).inc();
        }
    }

    /// Records the stage timings of one request (stages that took no time are skipped).
    pub fn stages(&self, t: &Timings) {
        for (stage, ms) in [
            ("queue", t.queue_ms),
            ("validate", t.validate_ms),
            ("predict", t.predict_ms),
            ("graph", t.graph_ms),
            ("plan", t.plan_ms),
        ] {
            if ms > 0.0 {
                self.stages.with_label_values(&[stage]).observe(ms / 1000.0);
            }
        }
    }

    /// The Prometheus text exposition.
    pub fn render(&self) -> String {
        let mut buf = Vec::new();
        let enc = TextEncoder::new();
        if enc.encode(&self.registry.gather(), &mut buf).is_err() {
            return String::new();
        }
        String::from_utf8(buf).unwrap_or_default()
    }
}
