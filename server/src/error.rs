//! The application's one error type. Services (`workflow/`, `ops`, `authz`, `auth`) return it;
//! `http/error.rs` maps it to a status, a stable code and the one JSON body, in one place.
//! Lower layers have their own: [`StoreError`] for the store, [`FieldError`] for validation,
//! `IngestError` for episode files; each converts into this one.

use crate::db::StoreError;
use crate::domain::FieldError;

/// Everything an operation can fail with, by what the caller should be told.
#[derive(Debug, thiserror::Error)]
pub enum Error {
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
        /// The field at fault (`segments[2].end_frame`).
        field: String,
        /// What is wrong with it.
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

/// The application's result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A 422 for `field`.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Error {
        Error::Invalid { field: field.into(), message: message.into() }
    }

    /// A 500 from any error (stored data that does not parse, a failed encode): the cause is
    /// logged when the response is made, never shown.
    pub fn internal(e: impl Into<anyhow::Error>) -> Error {
        Error::Internal(e.into())
    }

    /// The whole cause, for logs: an internal error's chain of causes (its `Display` says
    /// only "internal error", which is what a client may see), any other error as displayed.
    pub fn detail(&self) -> String {
        match self {
            Error::Internal(e) => format!("internal error: {e:#}"),
            other => other.to_string(),
        }
    }

    /// A 500 whose cause is a message with context.
    pub fn internal_msg(context: &str, e: impl std::fmt::Display) -> Error {
        Error::Internal(anyhow::anyhow!("{context}: {e}"))
    }
}

impl From<StoreError> for Error {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::NotFound => Error::NotFound("not found".into()),
            StoreError::Conflict(m) => Error::Conflict(m),
            StoreError::Corrupt(m) => Error::Internal(anyhow::anyhow!("corrupt row: {m}")),
            StoreError::Other(e) => Error::Internal(e),
        }
    }
}

impl From<FieldError> for Error {
    fn from(e: FieldError) -> Self {
        Error::invalid(e.field, e.message)
    }
}

/// Turns the store's "no such row" into the error the caller should see, keeping every other
/// store error as it is.
pub trait OrNotFound<T> {
    /// `StoreError::NotFound` becomes `not_found()`.
    fn or_not_found(self, not_found: impl FnOnce() -> Error) -> Result<T>;
}

impl<T> OrNotFound<T> for std::result::Result<T, StoreError> {
    fn or_not_found(self, not_found: impl FnOnce() -> Error) -> Result<T> {
        self.map_err(|e| match e {
            StoreError::NotFound => not_found(),
            other => other.into(),
        })
    }
}

impl<T> OrNotFound<T> for Result<T> {
    fn or_not_found(self, not_found: impl FnOnce() -> Error) -> Result<T> {
        self.map_err(|e| match e {
            Error::NotFound(_) => not_found(),
            other => other,
        })
    }
}
