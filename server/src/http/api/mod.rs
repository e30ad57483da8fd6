//! The JSON API under `/api/v1`, and its OpenAPI document (generated from the handlers'
//! annotations, served at `/api/v1/openapi.json`).

mod me;
mod openapi;
mod projects;
mod session;

use crate::state::AppState;
use axum::Router;
use axum::routing::{delete, get, post};

pub use openapi::ApiDoc;

/// The routes of `/api/v1`.
pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/api/v1/session",
            post(session::login).delete(session::logout),
        )
        .route("/api/v1/me", get(me::me))
        .route("/api/v1/me/password", post(me::change_password))
        .route(
            "/api/v1/me/tokens",
            get(me::list_tokens).post(me::create_token),
        )
        .route("/api/v1/me/tokens/{id}", delete(me::delete_token))
        .route(
            "/api/v1/projects",
            get(projects::list).post(projects::create),
        )
        .route("/api/v1/projects/{id}", get(projects::show))
        .route(
            "/api/v1/projects/{id}/members",
            get(projects::members).post(projects::add_member),
        )
        .route(
            "/api/v1/projects/{id}/members/{user_id}",
            delete(projects::remove_member),
        )
        .route("/api/v1/openapi.json", get(openapi::document))
}
