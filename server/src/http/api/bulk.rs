//! `POST /api/v1/projects/{id}/bulk`: a lead's bulk action on selected episodes (the batch
//! review page's buttons call the same operation, `workflow::bulk`).

use crate::auth::CurrentUser;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::bulk::{self, BulkAction, BulkReport};
use axum::Json;
use axum::extract::State;
use serde::Deserialize;
use utoipa::ToSchema;

/// A bulk action and the episodes it applies to.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BulkRequest {
    /// `approve` (accept the pre-labels as tier 1), `send_to_tier2`, `exclude` (needs a
    /// reason) or `include`.
    pub action: BulkAction,
    /// Episodes of the project, 1–1000 (duplicates count once).
    #[schema(min_items = 1, max_items = 1000)]
    pub episode_ids: Vec<i64>,
    /// Why (required to exclude): 1–1000 characters, not blank.
    #[schema(
        max_length = 1000,
        pattern = r"[^\u0009-\u000d\u0020\u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]"
    )]
    pub reason: Option<String>,
}

/// Applies a bulk action to episodes of the project (leads, admins); says per episode what
/// changed or why not. Recorded in the audit log.
#[utoipa::path(post, path = "/api/v1/projects/{id}/bulk", tag = "projects", request_body = BulkRequest,
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = BulkReport), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn apply(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(body): ApiJson<BulkRequest>,
) -> Result<Json<BulkReport>, Error> {
    Ok(Json(bulk::apply(&state, &user, id, body.action, &body.episode_ids, body.reason.as_deref()).await?))
}
