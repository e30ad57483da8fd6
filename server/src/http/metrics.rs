//! The HTTP side of the metrics: the middleware that times every request under its matched
//! route, and `GET /metrics`. The figures themselves are kept in [`crate::metrics`].

use crate::state::AppState;
use axum::extract::{MatchedPath, Request, State};
use axum::http::HeaderValue;
use axum::http::header::CONTENT_TYPE;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use bytes::Bytes;
use std::fmt::Write;
use std::time::Instant;

/// Middleware: times every request and records it under its matched route (never the raw
/// path, which would make one series per id).
pub async fn track(State(state): State<AppState>, req: Request, next: Next) -> Response {
    // The matched route is shared (an `Arc<str>` inside), the method a constant: no copies.
    let route = req.extensions().get::<MatchedPath>().cloned();
    let method = req.method().clone();
    let start = Instant::now();
    let mut resp = next.run(req).await;
    let secs = start.elapsed().as_secs_f64();
    let route = route.as_ref().map_or("unmatched", MatchedPath::as_str);
    state.metrics.observe(method.as_str(), route, resp.status().as_u16(), secs);
    // Server time, for browsers' dev tools and the benchmarks (W3C Server-Timing), written
    // once into the buffer the header value then owns.
    let mut timing = String::with_capacity(24);
    let _ = write!(timing, "app;dur={:.3}", secs * 1e3);
    if let Ok(v) = HeaderValue::from_maybe_shared(Bytes::from(timing)) {
        resp.headers_mut().insert("server-timing", v);
    }
    resp
}

/// `GET /metrics`.
pub async fn endpoint(State(state): State<AppState>) -> Response {
    let body = state.metrics.render(state.store.pool_stats(), state.store.backend_name());
    ([(CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], body).into_response()
}
