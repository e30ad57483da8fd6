//! The JSON API under `/api/v1`, and its OpenAPI document (generated from the handlers'
//! annotations, served at `/api/v1/openapi.json`).

pub mod agreement;
mod assignments;
mod audit;
mod bulk;
mod corrections;
mod episodes;
mod exports;
mod flags;
mod me;
mod media;
mod media_responses;
mod openapi;
mod prelabels;
mod projects;
mod protocol;
pub mod reconciliation;
mod session;
mod skips;
mod suggestions;
mod tier1;
mod timing;
mod upload;
mod users;

use crate::state::AppState;
use axum::Router;
use axum::routing::{delete, get, patch, post, put};

pub use openapi::ApiDoc;

/// The routes of `/api/v1`.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/session", post(session::login).delete(session::logout))
        .route("/api/v1/me", get(me::me))
        .route("/api/v1/me/password", post(me::change_password))
        .route("/api/v1/me/tokens", get(me::list_tokens).post(me::create_token))
        .route("/api/v1/me/tokens/{id}", delete(me::delete_token))
        .route("/api/v1/projects", get(projects::list).post(projects::create))
        .route("/api/v1/projects/{id}", get(projects::show))
        .route("/api/v1/projects/{id}/members", get(projects::members).post(projects::add_member))
        .route("/api/v1/projects/{id}/members/{user_id}", delete(projects::remove_member))
        .route("/api/v1/projects/{id}/episodes", get(episodes::list))
        .route("/api/v1/projects/{id}/batches", get(episodes::batches))
        .route("/api/v1/projects/{id}/import", post(episodes::import))
        .route("/api/v1/episodes/{id}", get(episodes::show))
        .route("/api/v1/episodes/{id}/alignment", get(media::alignment))
        .route("/api/v1/episodes/{id}/flags", get(flags::episode))
        .route("/api/v1/episodes/{id}/prelabels", get(prelabels::episode))
        .route("/api/v1/projects/{id}/flags", get(flags::project))
        .route("/api/v1/episodes/{id}/cameras/{camera}/frames", get(media::frames))
        .route("/api/v1/episodes/{id}/cameras/{camera}/frames/{index}", get(media::frame))
        .route("/api/v1/episodes/{id}/cameras/{camera}/thumbnails", get(media::thumbnails))
        .route("/api/v1/episodes/{id}/streams/{name}", get(media::stream))
        .route("/api/v1/episodes/{id}/frames/{index}/values", get(media::values_at))
        .route("/api/v1/projects/{id}/agreement", get(agreement::show))
        .route("/api/v1/projects/{id}/agreement/history", get(agreement::history))
        .route("/api/v1/projects/{id}/tier1", get(tier1::show))
        .route("/api/v1/projects/{id}/corrections", get(corrections::show))
        .route("/api/v1/projects/{id}/batches/{batch_id}/reopen", post(agreement::reopen))
        .route("/api/v1/projects/{id}/protocol", get(protocol::show).put(protocol::save))
        .route("/api/v1/projects/{id}/protocol/notes", post(protocol::note))
        .route("/api/v1/projects/{id}/prelabels", post(prelabels::import))
        .route("/api/v1/reconciliation", get(reconciliation::list))
        .route("/api/v1/reconciliation/{id}/resolve", post(reconciliation::resolve))
        .route("/api/v1/reconciliation/{id}/send-back", post(reconciliation::send_back))
        .route("/api/v1/projects/{id}/next", post(assignments::next))
        .route("/api/v1/assignments/{id}", get(assignments::show))
        .route("/api/v1/assignments/{id}/draft", put(assignments::draft))
        .route("/api/v1/assignments/{id}/heartbeat", post(assignments::heartbeat))
        .route("/api/v1/assignments/{id}/submit", post(assignments::submit))
        .route("/api/v1/assignments/{id}/skip", post(skips::skip))
        .route("/api/v1/assignments/{id}/suggestions", get(suggestions::show))
        .route("/api/v1/projects/{id}/skipped", get(skips::list))
        .route("/api/v1/projects/{id}/bulk", post(bulk::apply))
        .route("/api/v1/episodes/{id}/clock-offsets", post(timing::set_clock_offset))
        .route("/api/v1/projects/{id}/robot-limits", get(timing::robot_limits).put(timing::save_robot_limits))
        .route("/api/v1/projects/{id}/skipped/{episode_id}/return", post(skips::return_to_pool))
        .route("/api/v1/me/assignments", get(assignments::mine))
        .route("/api/v1/projects/{id}/exports", get(exports::list).post(exports::create))
        .route("/api/v1/exports/{id}", get(exports::show))
        .route("/api/v1/exports/{id}/download", get(exports::download))
        .route("/api/v1/audit", get(audit::list))
        .route("/api/v1/users", get(users::list).post(users::create))
        .route("/api/v1/users/{id}", patch(users::update))
        .route("/api/v1/openapi.json", get(openapi::document))
}

/// The upload route, which takes bodies up to `max_upload_bytes` (streamed to disk), unlike
/// every other route.
pub fn upload_router() -> Router<AppState> {
    Router::new().route("/api/v1/projects/{id}/episodes", post(upload::upload))
}
