//! CSRF protection: a strict Origin check on every state-changing request that a browser
//! could make with ambient credentials.
//!
//! A request is checked when its method is not GET/HEAD/OPTIONS and it either carries the
//! session cookie or is a login (login CSRF). Requests authenticated by `Authorization:
//! Bearer` are not ambient and are not checked. A checked request must carry `Origin` (or,
//! failing that, `Referer`) naming exactly this server's origin: the configured
//! `public_origin`, or else the scheme and `Host` of the request itself. Browsers always send
//! `Origin` on cross-site POST, PUT, PATCH and DELETE, so a forged request is refused.
//! `SameSite=Lax` on the cookie is a second layer, not the only one.

use crate::auth::session;
use crate::error::Error;
use crate::state::AppState;
use axum::extract::{Request, State};
use axum::http::header::{AUTHORIZATION, HOST, ORIGIN, REFERER};
use axum::http::{HeaderMap, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

/// Paths that log in: checked even without a cookie.
const LOGIN_PATHS: [&str; 2] = ["/api/v1/session", "/login"];

/// Middleware: refuses a cross-origin state-changing cookie request with 403 `csrf`.
pub async fn check(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if needs_check(&req, &state) && !origin_matches(req.headers(), &state) {
        tracing::warn!(path = %req.uri().path(), "refused a state-changing request from another origin");
        return Error::Csrf.into_response();
    }
    next.run(req).await
}

fn needs_check(req: &Request, state: &AppState) -> bool {
    if matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS) {
        return false;
    }
    let bearer =
        req.headers().get(AUTHORIZATION).and_then(|v| v.to_str().ok()).is_some_and(|v| v.starts_with("Bearer "));
    if bearer {
        return false;
    }
    LOGIN_PATHS.contains(&req.uri().path()) || session::session_id_from(req.headers(), &state.config).is_some()
}

fn origin_matches(headers: &HeaderMap, state: &AppState) -> bool {
    let expected = match &state.config.public_origin {
        Some(o) => o.clone(),
        None => {
            let Some(host) = headers.get(HOST).and_then(|h| h.to_str().ok()) else {
                return false;
            };
            let scheme = if state.config.secure_cookies { "https" } else { "http" };
            format!("{scheme}://{host}")
        }
    };
    if let Some(origin) = headers.get(ORIGIN) {
        return origin.to_str().is_ok_and(|o| o == expected);
    }
    // Some older browsers omit Origin on same-origin form posts; the Referer then decides.
    headers
        .get(REFERER)
        .and_then(|r| r.to_str().ok())
        .is_some_and(|r| r == expected || r.starts_with(&format!("{expected}/")))
}
