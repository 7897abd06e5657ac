//! Service errors: a few kinds, mapped once to gRPC codes and HTTP statuses.

use thiserror::Error;

/// What went wrong with a request. Validation errors name the offending field.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ServiceError {
    /// The request is malformed or out of range; `field` names the offending field.
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    /// All workers are busy and the queue is full; retry later.
    #[error("server overloaded: {0}")]
    Overloaded(String),
    /// The request's deadline passed before it finished.
    #[error("deadline exceeded after {0} ms")]
    Deadline(u64),
    /// The session does not exist (never created, closed, or expired).
    #[error("session '{0}' not found (it may have expired; start a new one)")]
    NoSession(String),
    /// A feature that needs a missing part (the generator model, ONNX Runtime).
    #[error("unavailable: {0}")]
    Unavailable(String),
    /// A bug or a failure inside the server.
    #[error("internal error: {0}")]
    Internal(String),
}

impl ServiceError {
    /// A fault of the server's own, from any error.
    pub fn internal(e: impl std::fmt::Display) -> ServiceError {
        ServiceError::Internal(e.to_string())
    }

    /// A validation error on `field`.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> ServiceError {
        ServiceError::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The label used in metrics.
    pub fn kind(&self) -> &'static str {
        match self {
            ServiceError::Invalid { .. } => "invalid",
            ServiceError::Overloaded(_) => "overloaded",
            ServiceError::Deadline(_) => "deadline",
            ServiceError::NoSession(_) => "no_session",
            ServiceError::Unavailable(_) => "unavailable",
            ServiceError::Internal(_) => "internal",
        }
    }

    /// The HTTP status of this error.
    pub fn http_status(&self) -> u16 {
        match self {
            ServiceError::Invalid { .. } => 400,
            ServiceError::NoSession(_) => 404,
            ServiceError::Overloaded(_) => 429,
            ServiceError::Unavailable(_) => 503,
            ServiceError::Deadline(_) => 504,
            ServiceError::Internal(_) => 500,
        }
    }

    /// The message without the kind prefix.
    pub fn message(&self) -> String {
        match self {
            ServiceError::Invalid { message, .. } => message.clone(),
            ServiceError::Overloaded(m)
            | ServiceError::Unavailable(m)
            | ServiceError::Internal(m) => m.clone(),
            ServiceError::Deadline(_) | ServiceError::NoSession(_) => self.to_string(),
        }
    }

    /// The gRPC status of this error; the metadata carry the kind and the field.
    pub fn grpc_status(&self) -> tonic::Status {
        let mut s = self.grpc_code();
        if let Ok(v) = self.kind().parse() {
            s.metadata_mut().insert("cogniplan-error-kind", v);
        }
        if let ServiceError::Invalid { field, .. } = self
            && let Ok(v) = field.parse()
        {
            s.metadata_mut().insert("cogniplan-field", v);
        }
        s
    }

    fn grpc_code(&self) -> tonic::Status {
        let msg = self.to_string();
        match self {
            ServiceError::Invalid { .. } => tonic::Status::invalid_argument(msg),
            ServiceError::NoSession(_) => tonic::Status::not_found(msg),
            ServiceError::Overloaded(_) => tonic::Status::resource_exhausted(msg),
            ServiceError::Unavailable(_) => tonic::Status::unavailable(msg),
            ServiceError::Deadline(_) => tonic::Status::deadline_exceeded(msg),
            ServiceError::Internal(_) => tonic::Status::internal(msg),
        }
    }
}
