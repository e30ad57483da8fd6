//! Inter-annotator agreement per batch and annotation type (recomputed from the submitted
//! annotations on every request), its history, and re-opening halted batches.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::{BatchAnnotation, BatchHold};
use crate::domain::annotation::Record;
use crate::domain::batch_agreement::{self, Thresholds, TypeAgreement};
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::{self, history::BatchHistory};
use axum::Json;
use axum::extract::{Path, State};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One batch's agreement.
#[derive(Serialize, ToSchema)]
pub struct BatchAgreement {
    /// Batch id.
    pub batch_id: i64,
    /// Batch name.
    pub batch: String,
    /// Episodes with at least one submitted annotation.
    pub episodes: usize,
    /// Per annotation type, over every annotation of the batch.
    pub types: Vec<TypeAgreement>,
    /// Whether the batch is halted (no new assignments).
    pub halted: bool,
    /// Its halts, oldest first (each with its re-opening, if any).
    pub holds: Vec<BatchHold>,
}

/// Agreement of a project.
#[derive(Serialize, ToSchema)]
pub struct ProjectAgreement {
    /// The thresholds applied.
    pub thresholds: Thresholds,
    /// Per batch, by name.
    pub batches: Vec<BatchAgreement>,
}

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
    let project = authz::project(&state, &user, id, ProjectAction::ViewAgreement).await?;
    Ok(Json(compute(&state, &project).await?))
}

/// The agreement report of a project.
pub async fn compute(state: &AppState, project: &crate::domain::Project) -> Result<ProjectAgreement, Error> {
    let (_, protocol) = state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?;
    let rows = state.store.project_annotations(project.id).await?;
    report(rows, Thresholds::from(protocol.thresholds), state.store.project_holds(project.id).await?)
}

/// The report from a project's annotations and holds (the dashboard loads the annotations once
/// for this and for the history).
pub fn report(
    rows: Vec<BatchAnnotation>,
    thresholds: Thresholds,
    holds: Vec<BatchHold>,
) -> Result<ProjectAgreement, Error> {
    let batches = workflow::by_batch(rows, |_| true)?
        .into_iter()
        .map(|((batch, batch_id), episodes)| {
            let items: Vec<(i64, Vec<Record>)> = episodes.into_values().collect();
            let holds: Vec<BatchHold> = holds.iter().filter(|h| h.batch_id == batch_id).cloned().collect();
            BatchAgreement {
                batch_id,
                batch,
                episodes: items.len(),
                types: batch_agreement::batch(&items, &thresholds),
                halted: holds.iter().any(|h| h.reopened_ms.is_none()),
                holds,
            }
        })
        .collect();
    Ok(ProjectAgreement { thresholds, batches })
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
    let project = authz::project(&state, &user, id, ProjectAction::ViewAgreement).await?;
    let (_, protocol) = state.store.current_protocol(id, project.task_type, state.clock.now_ms()).await?;
    let rows = state.store.project_annotations(id).await?;
    Ok(Json(workflow::history::compute(&rows, &Thresholds::from(protocol.thresholds))?))
}

/// Why a lead re-opens a halted batch.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Reopen {
    /// What the protocol revision changed ("grasp now starts at first contact").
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
    let project = authz::project(&state, &user, id, ProjectAction::ManageProtocol).await?;
    Ok(Json(workflow::holds::reopen(&state, &user, &project, batch_id, &body.note).await?))
}
