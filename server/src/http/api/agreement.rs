//! Inter-annotator agreement per batch and annotation type (recomputed from the submitted
//! annotations on every request), its history, and re-opening halted batches. The report is
//! [`crate::workflow::agreement`]'s; these handlers parse, call and serialize.

use crate::auth::CurrentUser;
use crate::db::BatchHold;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::agreement::{self, ProjectAgreement};
use crate::workflow::{self, history::BatchHistory};
use axum::Json;
use axum::extract::{Path, State};
use serde::Deserialize;
use utoipa::ToSchema;

/// Agreement per batch and type: statistic, value, items, raters, status, and the batch's
/// halts (reviewers, leads).
#[utoipa::path(get, path = "/api/v1/projects/{id}/agreement", tag = "agreement",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = ProjectAgreement), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<ProjectAgreement>, Error> {
    Ok(Json(agreement::project_report(&state, &user, id).await?))
}

/// Agreement per batch over time: the report recomputed after successive double-annotated
/// episodes (at most 24 points per batch).
#[utoipa::path(get, path = "/api/v1/projects/{id}/agreement/history", tag = "agreement",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = [BatchHistory]), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn history(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<Vec<BatchHistory>>, Error> {
    Ok(Json(workflow::history::project_history(&state, &user, id).await?))
}

/// Why a lead re-opens a halted batch.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Reopen {
    /// What the protocol revision changed ("grasp now starts at first contact"), 1–4000
    /// characters, not blank.
    #[schema(
        max_length = 4000,
        pattern = r"[^\u0009-\u000d\u0020\u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]"
    )]
    pub note: String,
}

/// Re-opens a halted batch under the current protocol version, which must be later than the
/// one it halted under (leads). From then on its halt rule counts only annotations made under
/// the new version.
#[utoipa::path(post, path = "/api/v1/projects/{id}/batches/{batch_id}/reopen", tag = "agreement", request_body = Reopen,
    params(("id" = i64, Path, description = "Project id"), ("batch_id" = i64, Path, description = "Batch id")),
    responses((status = 200, body = BatchHold), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, description = "Not halted, or no protocol revision since the halt", body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn reopen(
    State(state): State<AppState>,
    user: CurrentUser,
    Path((id, batch_id)): Path<(i64, i64)>,
    ApiJson(body): ApiJson<Reopen>,
) -> Result<Json<BatchHold>, Error> {
    Ok(Json(workflow::holds::reopen(&state, &user, id, batch_id, &body.note).await?))
}
