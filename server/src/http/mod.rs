//! The HTTP layer: the router, its middleware stack, small shared extractors, and the
//! connection loop that serves them ([`listen`]: timeouts and the connection cap).
//!
//! Layers, outermost first: [`security::harden`] (headers, API error shape) → request span
//! (`tracing`, named by the matched route) → [`metrics::track`] → body limit → CSRF check →
//! the routes. Handlers are thin: they extract, call [`crate::ops`] or the store through
//! [`crate::authz`], and serialize.

pub mod api;
pub mod assets;
pub mod blocking;
pub mod csrf;
pub mod error;
pub mod extract;
pub mod health;
pub mod json;
pub mod listen;
pub mod metrics;
pub mod pages;
pub mod security;

use crate::error::Error;
use crate::state::AppState;
use axum::extract::{DefaultBodyLimit, FromRequestParts, MatchedPath, Path, Request};
use axum::http::request::Parts;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Router, middleware};
use std::time::Duration;
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::trace::TraceLayer;

/// The whole application.
pub fn router(state: AppState) -> Router {
    let limit = state.config.max_body_bytes;
    let upload_limit = usize::try_from(state.config.max_upload_bytes).unwrap_or(usize::MAX);
    // Body limits per sub-router: the upload route streams large files to disk, every other
    // route takes at most `max_body_bytes`.
    let small = Router::new()
        .merge(api::router())
        .merge(pages::router())
        .route("/healthz", get(health::healthz))
        .route("/readyz", get(health::readyz))
        .route("/metrics", get(metrics::endpoint))
        .route("/static/{*path}", get(assets::serve))
        .fallback(fallback)
        .layer(DefaultBodyLimit::max(limit))
        .layer(RequestBodyLimitLayer::new(limit));
    let upload =
        api::upload_router().layer(DefaultBodyLimit::max(upload_limit)).layer(RequestBodyLimitLayer::new(upload_limit));
    Router::new()
        .merge(upload)
        .merge(small)
        .layer(middleware::from_fn_with_state(state.clone(), csrf::check))
        .layer(middleware::from_fn_with_state(state.clone(), metrics::track))
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(|req: &Request| {
                    let route = req.extensions().get::<MatchedPath>().map_or("unmatched", |p| p.as_str());
                    tracing::info_span!("request", method = %req.method(), route, status = tracing::field::Empty)
                })
                .on_response(|resp: &Response, latency: Duration, span: &tracing::Span| {
                    span.record("status", resp.status().as_u16());
                    tracing::debug!(latency_ms = latency.as_secs_f64() * 1e3, "response");
                }),
        )
        .layer(middleware::from_fn(security::harden))
        .with_state(state)
}

async fn fallback(req: Request) -> Response {
    if req.uri().path().starts_with("/api/") {
        Error::NotFound(format!("no route for {} {}", req.method(), req.uri().path())).into_response()
    } else {
        pages::error_page(Error::NotFound("There is no page at this address.".into()))
    }
}

/// The client's address (see [`crate::http::extract::client_addr`]).
pub struct ClientAddr(pub String);

impl FromRequestParts<AppState> for ClientAddr {
    type Rejection = Error;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, Self::Rejection> {
        Ok(ClientAddr(crate::http::extract::client_addr(parts, state)))
    }
}

/// A single integer `{id}` path parameter; anything else is a 400 that says so.
pub struct IdPath(pub i64);

impl<S: Send + Sync> FromRequestParts<S> for IdPath {
    type Rejection = Error;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Self::Rejection> {
        match Path::<i64>::from_request_parts(parts, state).await {
            Ok(Path(id)) => Ok(IdPath(id)),
            Err(_) => Err(Error::BadRequest("the id in the path must be an integer".into())),
        }
    }
}
