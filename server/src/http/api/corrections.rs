//! `GET /api/v1/projects/{id}/corrections`: the correction rate of every pre-label source
//! (the built-in detectors per detector version, and imported ones) per batch and over the
//! project, with the
//! differences by kind and the domain's reading, and the detectors' evaluation against the
//! human final labels (`docs/detectors.md`, "Correction rates"). Reviewers, leads, admins.

use crate::auth::CurrentUser;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::state::AppState;
use crate::workflow::corrections::{self, Corrections};
use axum::Json;
use axum::extract::State;

/// Correction rates per pre-label source and batch (the built-in detectors per detector
/// version: a re-run at a new version keeps the old version's rates), and the detectors'
/// evaluation of their current rows (reviewers, leads).
#[utoipa::path(get, path = "/api/v1/projects/{id}/corrections", tag = "agreement",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = Corrections), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<Corrections>, Error> {
    Ok(Json(corrections::load(&state, &user, id).await?))
}
