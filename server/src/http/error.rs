//! The HTTP layer's one error type and its mapping to responses, in one place.
//!
//! Every API failure has the shape `{"error": {"code": "…", "message": "…"}}`. A 500 carries
//! no detail in its body: the cause is logged here, inside the request's tracing span.

use crate::db::StoreError;
use crate::domain::FieldError;
use axum::Json;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::ToSchema;

/// Everything an API handler can fail with.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// 400: the request could not be read (malformed JSON, bad query string).
    #[error("{0}")]
    BadRequest(String),
    /// 401: no valid credentials.
    #[error("{0}")]
    Unauthorized(String),
    /// 403: authenticated, but the role does not allow this.
    #[error("{0}")]
    Forbidden(String),
    /// 403: a state-changing cookie request from another origin.
    #[error("cross-origin request refused: the Origin header does not match this server")]
    Csrf,
    /// 404: no such resource, or one the user may not know about.
    #[error("{0}")]
    NotFound(String),
    /// 405: the path exists but not with this method.
    #[error("method not allowed")]
    MethodNotAllowed,
    /// 409: the request clashes with the current state (a taken name).
    #[error("{0}")]
    Conflict(String),
    /// 413: the body is larger than the route accepts.
    #[error("{0}")]
    PayloadTooLarge(String),
    /// 415: the body is not of the media type the route reads.
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// 422: a field has an invalid value; the message names it.
    #[error("{field}: {message}")]
    Invalid {
        /// The field's name.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// 429: too many attempts; retry after the given number of seconds.
    #[error("too many failed attempts; try again later")]
    RateLimited {
        /// Seconds until the window has passed.
        retry_after_secs: u64,
    },
    /// 503: a dependency (the database) is down; the detail is logged, not shown.
    #[error("{0}")]
    Unavailable(String),
    /// 500: a bug or an outage. Logged, never shown.
    #[error("internal error")]
    Internal(#[from] anyhow::Error),
}

/// The JSON body of every error response.
#[derive(Serialize, ToSchema)]
pub struct ErrorBody {
    /// The error.
    pub error: ErrorDetail,
}

/// What went wrong.
#[derive(Serialize, ToSchema)]
pub struct ErrorDetail {
    /// A stable machine-readable code (`not_found`, `invalid_field`, …).
    pub code: &'static str,
    /// A human-readable explanation.
    pub message: String,
    /// For `invalid_field`: the field at fault.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

impl AppError {
    /// A 422 for `field`.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> AppError {
        AppError::Invalid { field: field.into(), message: message.into() }
    }

    /// The status and stable code of this error.
    pub fn status_and_code(&self) -> (StatusCode, &'static str) {
        match self {
            AppError::BadRequest(_) => (StatusCode::BAD_REQUEST, "bad_request"),
            AppError::Unauthorized(_) => (StatusCode::UNAUTHORIZED, "unauthorized"),
            AppError::Forbidden(_) => (StatusCode::FORBIDDEN, "forbidden"),
            AppError::Csrf => (StatusCode::FORBIDDEN, "csrf"),
            AppError::NotFound(_) => (StatusCode::NOT_FOUND, "not_found"),
            AppError::MethodNotAllowed => (StatusCode::METHOD_NOT_ALLOWED, "method_not_allowed"),
            AppError::Conflict(_) => (StatusCode::CONFLICT, "conflict"),
            AppError::PayloadTooLarge(_) => (StatusCode::PAYLOAD_TOO_LARGE, "payload_too_large"),
            AppError::UnsupportedMediaType(_) => (StatusCode::UNSUPPORTED_MEDIA_TYPE, "unsupported_media_type"),
            AppError::Invalid { .. } => (StatusCode::UNPROCESSABLE_ENTITY, "invalid_field"),
            AppError::RateLimited { .. } => (StatusCode::TOO_MANY_REQUESTS, "rate_limited"),
            AppError::Unavailable(_) => (StatusCode::SERVICE_UNAVAILABLE, "unavailable"),
            AppError::Internal(_) => (StatusCode::INTERNAL_SERVER_ERROR, "internal"),
        }
    }

    /// The message safe to show a client (never the cause of a 500).
    pub fn public_message(&self) -> String {
        match self {
            AppError::Internal(e) => {
                tracing::error!(error = ?e, "internal error");
                "internal server error".to_owned()
            }
            other => other.to_string(),
        }
    }

    /// The error for a bare status produced outside a handler (a router fallback, a layer).
    pub fn from_status(status: StatusCode) -> AppError {
        let reason = status.canonical_reason().unwrap_or("error").to_lowercase();
        match status {
            StatusCode::BAD_REQUEST => AppError::BadRequest(reason),
            StatusCode::UNAUTHORIZED => AppError::Unauthorized(reason),
            StatusCode::FORBIDDEN => AppError::Forbidden(reason),
            StatusCode::NOT_FOUND => AppError::NotFound("no such route".into()),
            StatusCode::METHOD_NOT_ALLOWED => AppError::MethodNotAllowed,
            StatusCode::PAYLOAD_TOO_LARGE => AppError::PayloadTooLarge("request body too large".into()),
            StatusCode::UNSUPPORTED_MEDIA_TYPE => AppError::UnsupportedMediaType(reason),
            StatusCode::UNPROCESSABLE_ENTITY => AppError::invalid("body", reason),
            StatusCode::TOO_MANY_REQUESTS => AppError::RateLimited { retry_after_secs: 60 },
            _ => AppError::Internal(anyhow::anyhow!("unmapped status {status}")),
        }
    }
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let (status, code) = self.status_and_code();
        let field = match &self {
            AppError::Invalid { field, .. } => Some(field.clone()),
            _ => None,
        };
        let message = self.public_message();
        let mut resp = (status, Json(ErrorBody { error: ErrorDetail { code, message, field } })).into_response();
        if let AppError::RateLimited { retry_after_secs } = self
            && let Ok(v) = HeaderValue::from_str(&retry_after_secs.to_string())
        {
            resp.headers_mut().insert(header::RETRY_AFTER, v);
        }
        resp
    }
}

impl From<StoreError> for AppError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::NotFound => AppError::NotFound("not found".into()),
            StoreError::Conflict(m) => AppError::Conflict(m),
            StoreError::Corrupt(m) => AppError::Internal(anyhow::anyhow!("corrupt row: {m}")),
            StoreError::Other(e) => AppError::Internal(e),
        }
    }
}

impl From<FieldError> for AppError {
    fn from(e: FieldError) -> Self {
        AppError::invalid(e.field, e.message)
    }
}

/// A page handler's failure: a login redirect or an error rendered as HTML.
#[derive(Debug)]
pub enum PageError {
    /// Not logged in: go to the login page, then come back to `next`.
    Login {
        /// The path to return to.
        next: String,
    },
    /// Any other failure, shown as an error page with its status.
    App(AppError),
}

impl<E: Into<AppError>> From<E> for PageError {
    fn from(e: E) -> Self {
        PageError::App(e.into())
    }
}

impl IntoResponse for PageError {
    fn into_response(self) -> Response {
        match self {
            PageError::Login { next } => super::pages::login_redirect(&next),
            PageError::App(e) => super::pages::error_page(e),
        }
    }
}
