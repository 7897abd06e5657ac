//! The HTTP/JSON front end (axum): the core's operations under `/v1/...`, the OpenAPI document
//! (generated from the [`api`] types, so it cannot drift), health, readiness and metrics.

use super::ServiceError;
use super::api::*;
use super::core::PlanCore;
use axum::extract::rejection::JsonRejection;
use axum::extract::{DefaultBodyLimit, FromRequest, Path, Request, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use std::sync::Arc;
use utoipa::OpenApi;

/// An error as a JSON response.
pub struct HttpError(pub ServiceError);

impl IntoResponse for HttpError {
    fn into_response(self) -> Response {
        let e = self.0;
        let status =
            StatusCode::from_u16(e.http_status()).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let (field, message) = match &e {
            ServiceError::Invalid { field, message } => (Some(field.clone()), message.clone()),
            other => (None, other.message()),
        };
        let body = ErrorBody {
            error: e.kind().to_string(),
            field,
            message,
        };
        (status, Json(body)).into_response()
    }
}

impl From<ServiceError> for HttpError {
    fn from(e: ServiceError) -> Self {
        HttpError(e)
    }
}

/// A JSON body whose rejections are answered with an [`ErrorBody`] on `body`: 400 for malformed
/// JSON, wrong types, missing fields or a wrong content type; 413 for a body over the server's
/// limit (the message says the limit); 408 with kind "deadline" for a body that stopped arriving
/// (the request-body timeout; a client may retry that).
pub struct JsonBody<T>(pub T);

/// Whether the body's read failed on the request-body timeout.
fn body_timed_out(rej: &JsonRejection) -> bool {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(rej);
    while let Some(e) = cause {
        if e.is::<tower_http::timeout::TimeoutError>() {
            return true;
        }
        cause = e.source();
    }
    false
}

impl<T> FromRequest<Arc<PlanCore>> for JsonBody<T>
where
    Json<T>: FromRequest<Arc<PlanCore>, Rejection = JsonRejection>,
{
    type Rejection = Response;

    async fn from_request(req: Request, core: &Arc<PlanCore>) -> Result<Self, Self::Rejection> {
        let rej = match Json::<T>::from_request(req, core).await {
            Ok(Json(v)) => return Ok(JsonBody(v)),
            Err(rej) => rej,
        };
        let (code, kind, message) = if rej.status() == StatusCode::PAYLOAD_TOO_LARGE {
            let limit = core.config().max_body_bytes;
            (
                StatusCode::PAYLOAD_TOO_LARGE,
                "too_large",
                format!(
                    "{}: this server takes bodies up to {limit} bytes (--max-body-bytes); a grid \
                     costs 2-4 bytes a cell as JSON numbers, far less as png_base64",
                    rej.body_text()
                ),
            )
        } else if body_timed_out(&rej) {
            let ms = core.config().deadline_ms;
            (
                StatusCode::REQUEST_TIMEOUT,
                "deadline",
                format!(
                    "{} (the body stopped arriving for {ms} ms, the server's default deadline)",
                    rej.body_text()
                ),
            )
        } else {
            (StatusCode::BAD_REQUEST, "invalid", rej.body_text())
        };
        let body = ErrorBody {
            error: kind.into(),
            field: Some("body".into()),
            message,
        };
        Err((code, Json(body)).into_response())
    }
}

type Core = State<Arc<PlanCore>>;
type HttpResult<T> = Result<Json<T>, HttpError>;

#[utoipa::path(post, path = "/v1/plan", request_body = PlanRequest,
    responses((status = 200, body = PlanResponse), (status = 400, body = ErrorBody), (status = 429, body = ErrorBody)))]
async fn plan(State(core): Core, JsonBody(req): JsonBody<PlanRequest>) -> HttpResult<PlanResponse> {
    let d = req.deadline_ms;
    Ok(Json(
        core.run("plan", d, move |c, q| c.plan_blocking(&req, q))
            .await?,
    ))
}

#[utoipa::path(post, path = "/v1/predict", request_body = PredictRequest,
    responses((status = 200, body = PredictResponse), (status = 400, body = ErrorBody), (status = 503, body = ErrorBody)))]
async fn predict(
    State(core): Core,
    JsonBody(req): JsonBody<PredictRequest>,
) -> HttpResult<PredictResponse> {
    Ok(Json(
        core.run("predict", 0, move |c, q| c.predict_blocking(&req, q))
            .await?,
    ))
}

#[utoipa::path(get, path = "/v1/info", responses((status = 200, body = InfoResponse)))]
async fn info(State(core): Core) -> Json<InfoResponse> {
    Json(core.info())
}

/// Opens a planning stream with its first request; the response carries the session id.
#[utoipa::path(post, path = "/v1/streams", request_body = PlanRequest,
    responses((status = 200, body = PlanResponse), (status = 400, body = ErrorBody)))]
async fn stream_open(
    State(core): Core,
    JsonBody(req): JsonBody<PlanRequest>,
) -> HttpResult<PlanResponse> {
    let d = req.deadline_ms;
    Ok(Json(
        core.run_opening(
            "stream_plan",
            d,
            move |c, q| c.stream_start(&req, q),
            PlanCore::stream_undo_open,
        )
        .await?,
    ))
}

/// The next decision of a planning stream.
#[utoipa::path(post, path = "/v1/streams/{session}", request_body = PlanRequest,
    params(("session" = String, Path)),
    responses((status = 200, body = PlanResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn stream_plan(
    State(core): Core,
    Path(session): Path<String>,
    JsonBody(req): JsonBody<PlanRequest>,
) -> HttpResult<PlanResponse> {
    let d = req.deadline_ms;
    Ok(Json(
        core.run("stream_plan", d, move |c, q| {
            c.stream_plan_blocking(&session, &req, q)
        })
        .await?,
    ))
}

/// Closes a planning stream.
#[utoipa::path(delete, path = "/v1/streams/{session}", params(("session" = String, Path)),
    responses((status = 200, body = CloseResponse)))]
async fn stream_close(State(core): Core, Path(session): Path<String>) -> Json<CloseResponse> {
    Json(CloseResponse {
        closed: core.stream_close(&session),
    })
}

#[utoipa::path(post, path = "/v1/simulator/reset", request_body = ResetRequest,
    responses((status = 200, body = ResetResponse), (status = 400, body = ErrorBody)))]
async fn sim_reset(
    State(core): Core,
    JsonBody(req): JsonBody<ResetRequest>,
) -> HttpResult<ResetResponse> {
    Ok(Json(
        core.run_opening(
            "sim_reset",
            0,
            move |c, _| c.sim_reset_blocking(&req),
            PlanCore::sim_undo_reset,
        )
        .await?,
    ))
}

#[utoipa::path(post, path = "/v1/simulator/step", request_body = StepRequest,
    responses((status = 200, body = StepResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn sim_step(
    State(core): Core,
    JsonBody(req): JsonBody<StepRequest>,
) -> HttpResult<StepResponse> {
    Ok(Json(
        core.run("sim_step", 0, move |c, _| c.sim_step_blocking(&req))
            .await?,
    ))
}

#[utoipa::path(post, path = "/v1/simulator/observe", request_body = ObserveRequest,
    responses((status = 200, body = ObserveResponse), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn sim_observe(
    State(core): Core,
    JsonBody(req): JsonBody<ObserveRequest>,
) -> HttpResult<ObserveResponse> {
    Ok(Json(
        core.run("sim_observe", 0, move |c, _| c.sim_observe_blocking(&req))
            .await?,
    ))
}

#[utoipa::path(post, path = "/v1/simulator/close", request_body = CloseRequest,
    responses((status = 200, body = CloseResponse)))]
async fn sim_close(
    State(core): Core,
    JsonBody(req): JsonBody<CloseRequest>,
) -> Json<CloseResponse> {
    Json(core.sim_close(&req))
}

/// Liveness: the process serves requests.
#[utoipa::path(get, path = "/healthz", responses((status = 200, description = "alive")))]
async fn healthz() -> &'static str {
    "ok\n"
}

/// Readiness: the models are loaded.
#[utoipa::path(get, path = "/readyz",
    responses((status = 200, description = "models loaded"), (status = 503, description = "a model is missing")))]
async fn readyz(State(core): Core) -> Response {
    if core.ready() {
        (StatusCode::OK, "ready\n").into_response()
    } else {
        let why = core
            .model_error()
            .unwrap_or("models not loaded")
            .to_string();
        (
            StatusCode::SERVICE_UNAVAILABLE,
            format!("not ready: {why}\n"),
        )
            .into_response()
    }
}

/// Prometheus metrics.
#[utoipa::path(get, path = "/metrics", responses((status = 200, description = "Prometheus text format")))]
async fn metrics(State(core): Core) -> Response {
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        core.metrics.render(),
    )
        .into_response()
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "cogniplan",
        description = "Uncertainty-guided exploration and navigation planning (CogniPlan). The same operations as the gRPC services in proto/cogniplan/v1/planner.proto."
    ),
    paths(
        plan,
        predict,
        info,
        stream_open,
        stream_plan,
        stream_close,
        sim_reset,
        sim_step,
        sim_observe,
        sim_close,
        healthz,
        readyz,
        metrics
    )
)]
struct ApiDoc;

/// The OpenAPI document.
pub fn openapi() -> utoipa::openapi::OpenApi {
    ApiDoc::openapi()
}

async fn openapi_json() -> Json<utoipa::openapi::OpenApi> {
    Json(openapi())
}

/// The HTTP router over a core.
pub fn router(core: Arc<PlanCore>) -> Router {
    let limit = core.config().max_body_bytes.min(usize::MAX as u64) as usize;
    let body_timeout = std::time::Duration::from_millis(core.config().deadline_ms as u64);
    Router::new()
        .route("/v1/plan", post(plan))
        .route("/v1/predict", post(predict))
        .route("/v1/info", get(info))
        .route("/v1/streams", post(stream_open))
        .route(
            "/v1/streams/{session}",
            post(stream_plan).delete(stream_close),
        )
        .route("/v1/simulator/reset", post(sim_reset))
        .route("/v1/simulator/step", post(sim_step))
        .route("/v1/simulator/observe", post(sim_observe))
        .route("/v1/simulator/close", post(sim_close))
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
        .route("/metrics", get(metrics))
        .route("/openapi.json", get(openapi_json))
        .layer(DefaultBodyLimit::max(limit))
        // A body that stops arriving for longer than the default deadline ends its request (and
        // frees its connection) instead of holding it open.
        .layer(tower_http::timeout::RequestBodyTimeoutLayer::new(
            body_timeout,
        ))
        .with_state(core)
}
