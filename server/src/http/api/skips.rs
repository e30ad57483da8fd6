//! Flag and skip: `POST /api/v1/assignments/{id}/skip` (the assignee), and the lead's list of
//! flagged episodes with their return to the pool.

use crate::auth::CurrentUser;
use crate::db::SkippedEpisode;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::skips;
use axum::Json;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use serde::Deserialize;
use utoipa::ToSchema;

/// Why the episode cannot be labelled.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SkipRequest {
    /// What is wrong ("the wrist camera is black from frame 40"), 1–1000 characters, not blank.
    #[schema(
        max_length = 1000,
        pattern = r"[^\u0009-\u000d\u0020\u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]"
    )]
    pub reason: String,
}

/// Flags the caller's in-progress assignment and skips it: the assignment is released (its
/// status becomes `skipped`) and the episode is handed to nobody until a lead returns it.
#[utoipa::path(post, path = "/api/v1/assignments/{id}/skip", tag = "assignments", request_body = SkipRequest,
    params(("id" = i64, Path, description = "Assignment id")),
    responses((status = 204, description = "Skipped"), (status = 404, body = ErrorBody),
        (status = 409, description = "Already submitted or skipped", body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn skip(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(body): ApiJson<SkipRequest>,
) -> Result<StatusCode, Error> {
    skips::skip(&state, &user, id, &body.reason).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// The project's flagged episodes waiting for a lead, oldest first (leads, admins).
#[utoipa::path(get, path = "/api/v1/projects/{id}/skipped", tag = "projects",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = [SkippedEpisode]), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn list(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<Vec<SkippedEpisode>>, Error> {
    Ok(Json(skips::list(&state, &user, id).await?))
}

/// Returns a flagged episode to the pool (leads, admins); it is handed out again, to anyone
/// but the annotator who skipped it.
#[utoipa::path(post, path = "/api/v1/projects/{id}/skipped/{episode_id}/return", tag = "projects",
    params(("id" = i64, Path, description = "Project id"), ("episode_id" = i64, Path, description = "Episode id")),
    responses((status = 204, description = "Returned"), (status = 403, body = ErrorBody),
        (status = 404, description = "No such project, or the episode is not flagged", body = ErrorBody)))]
pub async fn return_to_pool(
    State(state): State<AppState>,
    user: CurrentUser,
    Path((id, episode_id)): Path<(i64, i64)>,
) -> Result<StatusCode, Error> {
    skips::return_to_pool(&state, &user, id, episode_id).await?;
    Ok(StatusCode::NO_CONTENT)
}
