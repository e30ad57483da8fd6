//! The HTTP side of the metrics: the middleware that times every request under its matched
//! route, and `GET /metrics`. The figures themselves are kept in [`crate::metrics`].

use crate::state::AppState;
use axum::extract::{MatchedPath, Request, State};
use axum::http::header::CONTENT_TYPE;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::time::Instant;

/// Middleware: times every request and records it under its matched route (never the raw
/// path, which would make one series per id).
pub async fn track(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let route = req.extensions().get::<MatchedPath>().map_or_else(|| "unmatched".to_owned(), |p| p.as_str().to_owned());
    let method = req.method().as_str().to_owned();
    let start = Instant::now();
    let mut resp = next.run(req).await;
    let secs = start.elapsed().as_secs_f64();
    state.metrics.observe(&method, &route, resp.status().as_u16(), secs);
    // Server time, for browsers' dev tools and the benchmarks (W3C Server-Timing).
    if let Ok(v) = axum::http::HeaderValue::from_str(&format!("app;dur={:.3}", secs * 1e3)) {
        resp.headers_mut().insert("server-timing", v);
    }
    resp
}

/// `GET /metrics`.
pub async fn endpoint(State(state): State<AppState>) -> Response {
    let body = state.metrics.render(state.store.pool_stats(), state.store.backend_name());
    ([(CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], body).into_response()
}
