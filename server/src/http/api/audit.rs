//! The audit log for admins: `GET /api/v1/audit`, newest first, paged by entry id.

use crate::auth::CurrentUser;
use crate::db::AuditEntry;
use crate::error::Error;
use crate::http::error::ErrorBody;
use crate::state::AppState;
use axum::Json;
use axum::extract::{Query, State};
use serde::Deserialize;
use utoipa::IntoParams;

/// Paging of the audit log.
#[derive(Deserialize, IntoParams)]
pub struct AuditQuery {
    /// Entries per page, 1–500 (default 100).
    #[serde(default = "default_limit")]
    #[param(minimum = 1, maximum = 500)]
    pub limit: i64,
    /// Only entries older than this entry id (the last id of the previous page).
    pub before: Option<i64>,
}

fn default_limit() -> i64 {
    100
}

/// Who did what: account and role changes, memberships, protocol saves, re-opened batches,
/// pre-label imports and exports, newest first (admins).
#[utoipa::path(get, path = "/api/v1/audit", tag = "admin", params(AuditQuery),
    responses((status = 200, body = [AuditEntry]), (status = 401, body = ErrorBody), (status = 403, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn list(
    State(state): State<AppState>,
    user: CurrentUser,
    Query(q): Query<AuditQuery>,
) -> Result<Json<Vec<AuditEntry>>, Error> {
    Ok(Json(crate::workflow::audit::list(&state, &user, q.limit, q.before).await?))
}
