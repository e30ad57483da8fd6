//! `GET /api/v1/projects/{id}/tier1`: what tier 1 decided: the settings in force, figures per
//! batch (accepted automatically, spot-checks pending, agreed, disagreed) and every episode's
//! route with the pre-label it was decided on. Reviewers and leads only: the routes carry the
//! pre-labels, which annotators must not see.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::{BatchTier1, EpisodeRoute};
use crate::domain::protocol_spec::Tier1;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::state::AppState;
use axum::Json;
use axum::extract::State;
use serde::Serialize;
use utoipa::ToSchema;

/// Tier 1 of a project.
#[derive(Serialize, ToSchema)]
pub struct Tier1View {
    /// The current protocol's tier-1 settings.
    pub settings: Tier1,
    /// Per batch with routed episodes.
    pub batches: Vec<BatchTier1>,
    /// Every routed episode.
    pub episodes: Vec<EpisodeRoute>,
}

/// Tier-1 settings, figures per batch, and routes (reviewers, leads).
#[utoipa::path(get, path = "/api/v1/projects/{id}/tier1", tag = "agreement",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = Tier1View), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<Tier1View>, Error> {
    let project = authz::project(&state, &user, id, ProjectAction::ViewAgreement).await?;
    let protocol = state.store.current_protocol(id, project.task_type, state.clock.now_ms()).await?.protocol;
    Ok(Json(Tier1View {
        settings: protocol.tier1,
        batches: state.store.project_tier1(id).await?,
        episodes: state.store.project_routes(id).await?,
    }))
}
