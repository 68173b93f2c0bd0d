//! The server's errors: [`ServeError`] for starting and running it, [`RequestError`] for one
//! request (a 4xx or 5xx answer with one message).

use std::net::SocketAddr;

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use thiserror::Error;

/// Why a server could not start or stopped with an error.
#[derive(Debug, Error)]
pub enum ServeError {
    /// A setting out of range (the message names its flag).
    #[error("{0}")]
    Config(String),
    /// The address cannot be listened on (in use, not this machine's, no permission).
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// What the system said.
        source: std::io::Error,
    },
    /// The run cannot be loaded or predicted with.
    #[error(transparent)]
    Model(#[from] models::ModelError),
    /// The runtime or the listener failed.
    #[error("server: {0}")]
    Io(#[from] std::io::Error),
}

/// What a request gets instead of a motion: an HTTP status and one message, answered as JSON
/// `{"error": MESSAGE, "status": CODE}`.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
#[error("{status}: {message}")]
pub struct RequestError {
    /// The HTTP status (4xx: the request's fault; 503: busy or stopping).
    pub status: StatusCode,
    /// What is wrong, in one line.
    pub message: String,
}

impl RequestError {
    /// A request error with `status`.
    pub fn new(status: StatusCode, message: impl Into<String>) -> Self {
        RequestError {
            status,
            message: message.into(),
        }
    }

    /// 400: a body or option that cannot be read.
    pub fn bad_request(message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, message)
    }

    /// 422: readable, but not what the run takes (the image's size, an option's value).
    pub fn unprocessable(message: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, message)
    }

    /// 415: a body of another kind than an image or JSON.
    pub fn unsupported(message: impl Into<String>) -> Self {
        Self::new(StatusCode::UNSUPPORTED_MEDIA_TYPE, message)
    }

    /// 503: the queue is full or the server is stopping.
    pub fn unavailable(message: impl Into<String>) -> Self {
        Self::new(StatusCode::SERVICE_UNAVAILABLE, message)
    }
}

impl IntoResponse for RequestError {
    fn into_response(self) -> Response {
        let body = serde_json::json!({
            "error": self.message,
            "status": self.status.as_u16(),
        });
        (self.status, axum::Json(body)).into_response()
    }
}
