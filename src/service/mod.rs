//! The planning service: one core ([`core::PlanCore`]) that both front ends call — gRPC
//! ([`grpc`], tonic) and HTTP/JSON ([`http`], axum) — with request validation, limits, bounded
//! concurrency, sessions (a robot's stream, simulator episodes) and Prometheus metrics.
//!
//! The front ends only translate wire types into [`api`] types and [`ServiceError`] into status
//! codes; every check and every piece of CPU work happens in the core, off the async runtime.

pub mod api;
pub mod codec;
pub mod core;
pub mod error;
pub mod grpc;
pub mod http;
mod http_serve;
pub mod metrics;
pub mod proto;
pub mod request;
pub mod sample;
pub mod server;
pub mod sessions;
pub mod simulator;

pub use self::core::{CoreConfig, PlanCore};
pub use error::ServiceError;
pub use server::{ServeConfig, serve};
