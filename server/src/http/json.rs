//! Request-body extractors that fail in the API's own error shape.
//!
//! axum's `Json` and `Form` reject with plain text; these wrappers keep the same parsing and
//! turn each rejection into an [`Error`]: malformed JSON → 400 with the line and column,
//! a wrong or missing field → 422 naming the field, an oversized body → 413.
//!
//! Every JSON body Cairn accepts is an object, and serde would otherwise build a struct from
//! an array (`["x"]` filled a struct's first field), so any other top-level value is a 422
//! that says what was sent instead.

use crate::error::Error;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, FormRejection, JsonRejection};
use axum::extract::{FromRequest, Request};
use axum::http::header::CONTENT_TYPE;
use axum::http::{HeaderMap, StatusCode};
use serde::de::{DeserializeOwned, IgnoredAny};

/// A JSON object body, parsed into `T`.
pub struct ApiJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ApiJson<T> {
    type Rejection = Error;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        if !is_json(req.headers()) {
            return Err(Error::UnsupportedMediaType("expected a body with Content-Type: application/json".into()));
        }
        let bytes = Bytes::from_request(req, state).await.map_err(bytes_rejection)?;
        match top_level_kind(&bytes) {
            // Well-formed JSON of another shape is refused whether or not serde would take
            // it into `T`; malformed JSON stays a 400 with its position.
            Some(kind) if kind != "an object" && serde_json::from_slice::<IgnoredAny>(&bytes).is_ok() => {
                Err(Error::invalid("body", format!("must be a JSON object, got {kind}")))
            }
            _ => axum::Json::<T>::from_bytes(&bytes).map(|axum::Json(v)| ApiJson(v)).map_err(json_rejection),
        }
    }
}

/// `application/json` or any `application/*+json`, parameters ignored (axum's rule).
fn is_json(headers: &HeaderMap) -> bool {
    let Some(value) = headers.get(CONTENT_TYPE).and_then(|v| v.to_str().ok()) else {
        return false;
    };
    let essence = value.split(';').next().unwrap_or_default().trim().to_ascii_lowercase();
    essence == "application/json" || (essence.starts_with("application/") && essence.ends_with("+json"))
}

/// What the body's top-level JSON value is, judged by its first significant byte; `None` for
/// an empty body (which fails to parse with its own message).
fn top_level_kind(body: &[u8]) -> Option<&'static str> {
    let first = body.iter().find(|b| !matches!(b, b' ' | b'\t' | b'\n' | b'\r'))?;
    Some(match first {
        b'{' => "an object",
        b'[' => "an array",
        b'"' => "a string",
        b't' | b'f' => "a boolean",
        b'n' => "null",
        _ => "a number",
    })
}

fn bytes_rejection(r: BytesRejection) -> Error {
    if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
        Error::PayloadTooLarge("request body too large".into())
    } else {
        Error::BadRequest(r.body_text())
    }
}

fn json_rejection(r: JsonRejection) -> Error {
    let text = r.body_text();
    match r {
        JsonRejection::JsonDataError(_) => {
            // axum formats it as "Failed to deserialize …: <path>: <serde message>"; the path
            // is the field at fault.
            let detail = text.split_once("target type: ").map_or(text.as_str(), |(_, d)| d);
            match detail.split_once(": ") {
                Some((field, message)) if !field.contains(' ') => Error::invalid(field, message),
                _ => Error::invalid("body", detail),
            }
        }
        JsonRejection::JsonSyntaxError(_) => Error::BadRequest(format!("malformed JSON: {text}")),
        other if other.status() == StatusCode::PAYLOAD_TOO_LARGE => {
            Error::PayloadTooLarge("request body too large".into())
        }
        other => Error::BadRequest(other.body_text()),
    }
}

/// An `application/x-www-form-urlencoded` body, parsed into `T` (page forms).
pub struct ApiForm<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ApiForm<T> {
    type Rejection = Error;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        match axum::Form::<T>::from_request(req, state).await {
            Ok(axum::Form(v)) => Ok(ApiForm(v)),
            Err(r) => Err(form_rejection(r)),
        }
    }
}

fn form_rejection(r: FormRejection) -> Error {
    match r.status() {
        StatusCode::PAYLOAD_TOO_LARGE => Error::PayloadTooLarge("request body too large".into()),
        StatusCode::UNSUPPORTED_MEDIA_TYPE => Error::UnsupportedMediaType(r.body_text()),
        StatusCode::UNPROCESSABLE_ENTITY => Error::invalid("form", r.body_text()),
        _ => Error::BadRequest(r.body_text()),
    }
}
