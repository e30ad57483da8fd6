//! The episode checks' findings: `GET /api/v1/episodes/{id}/flags` and, for a whole project,
//! `GET /api/v1/projects/{id}/flags?code=&severity=&batch=` (members: the flags describe the
//! recording, not anyone's labels).

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::StoredFlag;
use crate::domain::checks::Severity;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::state::AppState;
use axum::Json;
use axum::extract::{Query, State};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

/// Flags, by episode and frame.
#[derive(Serialize, ToSchema)]
pub struct Flags {
    pub flags: Vec<StoredFlag>,
}

/// The project list's filters.
#[derive(Deserialize, IntoParams)]
pub struct FlagQuery {
    /// Only this code (`dropped_frames`, `frozen_frames`, `joint_limit`, `ft_spike`, …).
    #[param(max_length = 64)]
    pub code: Option<String>,
    /// Only this severity.
    pub severity: Option<Severity>,
    /// Only this batch (by name).
    #[param(max_length = 100)]
    pub batch: Option<String>,
}

/// The checks' findings on one episode (members).
#[utoipa::path(get, path = "/api/v1/episodes/{id}/flags", tag = "episodes",
    params(("id" = i64, Path, description = "Episode id")),
    responses((status = 200, body = Flags), (status = 404, body = ErrorBody)))]
pub async fn episode(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<Flags>, Error> {
    let e = authz::episode(&state, &user, id, ProjectAction::View).await?;
    Ok(Json(Flags { flags: state.store.episode_flags(e.episode.id).await? }))
}

/// The checks' findings on a project's episodes, filtered (members).
#[utoipa::path(get, path = "/api/v1/projects/{id}/flags", tag = "projects",
    params(("id" = i64, Path, description = "Project id"), FlagQuery),
    responses((status = 200, body = Flags), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn project(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    Query(q): Query<FlagQuery>,
) -> Result<Json<Flags>, Error> {
    let p = authz::project(&state, &user, id, ProjectAction::View).await?;
    // The lengths the document states: longer text can name no code or batch.
    if q.code.as_ref().is_some_and(|c| c.chars().count() > 64) {
        return Err(Error::invalid("code", "at most 64 characters"));
    }
    if q.batch.as_ref().is_some_and(|b| b.chars().count() > 100) {
        return Err(Error::invalid("batch", "at most 100 characters"));
    }
    let flags = state.store.project_flags(p.id, q.code.as_deref(), q.severity, q.batch.as_deref()).await?;
    Ok(Json(Flags { flags }))
}
