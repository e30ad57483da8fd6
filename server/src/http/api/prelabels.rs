//! `POST /api/v1/projects/{id}/prelabels`: automated labels per episode, with their source.

use crate::auth::CurrentUser;
use crate::domain::prelabel::Prelabel;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::prelabels::Caller;
use axum::Json;
use axum::extract::State;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A batch of pre-labels from one automation.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PrelabelImport {
    /// The automation's name ("vlm-success-v3"), 1–100 characters, not blank, without control
    /// characters.
    #[schema(
        max_length = 100,
        pattern = r"^[^\u0000-\u001f\u007f-\u009f]*[^\u0000-\u0020\u007f-\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000][^\u0000-\u001f\u007f-\u009f]*$"
    )]
    pub source: String,
    pub labels: Vec<Prelabel>,
}

/// How many were stored.
#[derive(Serialize, ToSchema)]
pub struct Imported {
    /// Labels stored (replacing this source's earlier label of the same episode).
    pub stored: usize,
    /// Episodes tier 1 routed as a result (0 unless the protocol enables tier 1).
    pub routed: usize,
}

/// Imports pre-labels (leads). The `prelabel_disagreement` gate compares annotators with them.
#[utoipa::path(post, path = "/api/v1/projects/{id}/prelabels", tag = "prelabels", request_body = PrelabelImport,
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = Imported), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn import(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(body): ApiJson<PrelabelImport>,
) -> Result<Json<Imported>, Error> {
    let (stored, routed) =
        crate::workflow::prelabels::import_prelabels(&state, Caller::User(&user), id, &body.source, &body.labels)
            .await?;
    Ok(Json(Imported { stored, routed }))
}
