//! `POST /api/v1/session` (log in) and `DELETE /api/v1/session` (log out).

use crate::auth::{CurrentUser, login, secret, session};
use crate::domain::User;
use crate::error::Error;
use crate::http::ClientAddr;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use axum::Json;
use axum::extract::State;
use axum::http::header::SET_COOKIE;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Credentials.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LoginRequest {
    /// Login name.
    pub username: String,
    pub password: String,
}

/// The logged-in user.
#[derive(Serialize, ToSchema)]
pub struct SessionResponse {
    /// Who is logged in.
    pub user: User,
}

/// Logs in: checks the credentials and sets a new session cookie (a new id at every login;
/// a session the browser already had is ended).
#[utoipa::path(post, path = "/api/v1/session", tag = "session", request_body = LoginRequest, security(()),
    responses(
        (status = 200, description = "Logged in; `Set-Cookie` carries the session", body = SessionResponse),
        (status = 401, description = "Wrong username or password", body = ErrorBody),
        (status = 403, description = "Cross-origin request", body = ErrorBody),
        (status = 422, description = "Missing or mistyped field", body = ErrorBody),
        (status = 429, description = "Too many failed attempts", body = ErrorBody)))]
pub async fn login(
    State(state): State<AppState>,
    ClientAddr(addr): ClientAddr,
    headers: HeaderMap,
    ApiJson(req): ApiJson<LoginRequest>,
) -> Result<Response, Error> {
    let done = login::login(&state, &req.username, &req.password, &addr).await?;
    if let Some(old) = session::session_id_from(&headers, &state.config) {
        state.store.delete_session(&secret::storage_hash(&old)).await?;
    }
    let cookie = session::set_cookie(&state.config, &done.session_id);
    Ok(([(SET_COOKIE, cookie)], Json(SessionResponse { user: done.user })).into_response())
}

/// Logs out: deletes the session and clears the cookie.
#[utoipa::path(delete, path = "/api/v1/session", tag = "session",
    responses((status = 204, description = "Logged out"), (status = 401, body = ErrorBody)))]
pub async fn logout(State(state): State<AppState>, user: CurrentUser) -> Result<Response, Error> {
    if let crate::auth::AuthMethod::Session { id_hash } = &user.method {
        state.store.delete_session(id_hash).await?;
    }
    Ok((StatusCode::NO_CONTENT, [(SET_COOKIE, session::clear_cookie(&state.config))]).into_response())
}
