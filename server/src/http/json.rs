//! Request-body extractors that fail in the API's own error shape.
//!
//! axum's `Json` and `Form` reject with plain text; these wrappers keep the same parsing and
//! turn each rejection into an [`Error`]: malformed JSON → 400 with the line and column,
//! a wrong or missing field → 422 naming the field, an oversized body → 413.

use crate::error::Error;
use axum::extract::rejection::{FormRejection, JsonRejection};
use axum::extract::{FromRequest, Request};
use axum::http::StatusCode;
use serde::de::DeserializeOwned;

/// A JSON body, parsed into `T`.
pub struct ApiJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ApiJson<T> {
    type Rejection = Error;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        match axum::Json::<T>::from_request(req, state).await {
            Ok(axum::Json(v)) => Ok(ApiJson(v)),
            Err(rejection) => Err(json_rejection(rejection)),
        }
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
        JsonRejection::MissingJsonContentType(_) => {
            Error::UnsupportedMediaType("expected a body with Content-Type: application/json".into())
        }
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
