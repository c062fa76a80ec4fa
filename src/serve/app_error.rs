//! What a handler answers when it cannot do what was asked: a status and a message, sent as the
//! JSON body `{"error": message}` that every route of the API answers with. Handlers return
//! `Result<_, AppError>` and use `?`; the conversions below say once which failure is which
//! status (a session's refusal is 409, its storage failing 500, the blocking pool gone 500).

use super::session::Refusal;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

/// A handler's failure: the status it answers with and what it says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AppError {
    /// The HTTP status.
    pub status: StatusCode,
    /// The message, for the person or script that asked.
    pub message: String,
}

/// The JSON body of every error.
#[derive(Serialize)]
struct ErrorBody<'a> {
    error: &'a str,
}

impl AppError {
    /// An error of `status` saying `message`.
    pub fn new(status: StatusCode, message: impl Into<String>) -> Self {
        AppError {
            status,
            message: message.into(),
        }
    }

    /// 400: the request makes no sense (its body, its parameters).
    pub fn bad_request(message: impl Into<String>) -> Self {
        AppError::new(StatusCode::BAD_REQUEST, message)
    }

    /// 404: no such thing, or not yet.
    pub fn not_found(message: impl Into<String>) -> Self {
        AppError::new(StatusCode::NOT_FOUND, message)
    }

    /// 409: not now, or not any more.
    pub fn conflict(message: impl Into<String>) -> Self {
        AppError::new(StatusCode::CONFLICT, message)
    }

    /// 503: another server serves this, or this one cannot yet.
    pub fn unavailable(message: impl Into<String>) -> Self {
        AppError::new(StatusCode::SERVICE_UNAVAILABLE, message)
    }

    /// 500: this server failed.
    pub fn internal(message: impl Into<String>) -> Self {
        AppError::new(StatusCode::INTERNAL_SERVER_ERROR, message)
    }
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        (
            self.status,
            Json(ErrorBody {
                error: &self.message,
            }),
        )
            .into_response()
    }
}

impl From<Refusal> for AppError {
    fn from(refusal: Refusal) -> Self {
        match refusal {
            Refusal::Storage(_) => AppError::internal(refusal.to_string()),
            _ => AppError::conflict(refusal.to_string()),
        }
    }
}

impl From<anyhow::Error> for AppError {
    fn from(error: anyhow::Error) -> Self {
        AppError::internal(format!("{error:#}"))
    }
}

impl From<tokio::task::JoinError> for AppError {
    fn from(error: tokio::task::JoinError) -> Self {
        AppError::internal(format!("the server could not finish the request: {error}"))
    }
}

/// `work` on tokio's blocking pool, off the async workers (it takes locks, writes to disk or
/// to the database, or renders a picture).
pub async fn blocking<T: Send + 'static>(
    work: impl FnOnce() -> T + Send + 'static,
) -> Result<T, AppError> {
    Ok(tokio::task::spawn_blocking(work).await?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_are_conflicts_but_storage_is_the_servers_failure() {
        assert_eq!(
            AppError::from(Refusal::AlreadyAnswered(3)).status,
            StatusCode::CONFLICT
        );
        assert_eq!(
            AppError::from(Refusal::Storage("disk full".into())).status,
            StatusCode::INTERNAL_SERVER_ERROR
        );
    }
}
