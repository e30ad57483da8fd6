//! The reconciliation queue's API. The queue, its items and the reviewer's decision are
//! [`crate::workflow::reconcile`]'s; these handlers parse, call and serialize.

use crate::auth::CurrentUser;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::reconcile::{self, Item, Resolution, SendBackRequest};
use axum::Json;
use axum::extract::{Query, State};
use serde::Deserialize;
use utoipa::IntoParams;

/// Which project's queue.
#[derive(Deserialize, IntoParams)]
pub struct QueueQuery {
    /// Project id.
    pub project: i64,
}

/// The project's reconciliation queue (reviewers, leads): open items first, each with both
/// annotations.
#[utoipa::path(get, path = "/api/v1/reconciliation", tag = "reconciliation", params(QueueQuery),
    responses((status = 200, body = [Item]), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn list(
    State(state): State<AppState>,
    user: CurrentUser,
    Query(q): Query<QueueQuery>,
) -> Result<Json<Vec<Item>>, Error> {
    Ok(Json(reconcile::queue(&state, &user, q.project).await?))
}

/// Resolves an item: the final record (validated like an annotation), the rationale, and
/// optionally a protocol note. The final record is kept with who decided and why.
#[utoipa::path(post, path = "/api/v1/reconciliation/{id}/resolve", tag = "reconciliation", request_body = Resolution,
    params(("id" = i64, Path, description = "Item id")),
    responses((status = 200, body = Item), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, description = "Already resolved", body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn resolve(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(res): ApiJson<Resolution>,
) -> Result<Json<Item>, Error> {
    Ok(Json(reconcile::resolve(&state, &user, id, res).await?))
}

/// Sends one of an open item's two annotations back to its annotator with a comment
/// (reviewers): the annotation is withdrawn, their assignment is in progress again with the
/// record as its draft, and the item closes; it reopens after the resubmission if the two still
/// disagree.
#[utoipa::path(post, path = "/api/v1/reconciliation/{id}/send-back", tag = "reconciliation", request_body = SendBackRequest,
    params(("id" = i64, Path, description = "Item id")),
    responses((status = 204, description = "Sent back"), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, description = "The item is resolved", body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn send_back(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(body): ApiJson<SendBackRequest>,
) -> Result<axum::http::StatusCode, Error> {
    reconcile::send_back(&state, &user, id, &body).await?;
    Ok(axum::http::StatusCode::NO_CONTENT)
}
