//! `GET /api/v1/projects/{id}/agreement`: inter-annotator agreement per batch and annotation
//! type, recomputed from the submitted annotations on every request.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::annotation::Record;
use crate::domain::batch_agreement::{self, Thresholds, TypeAgreement};
use crate::http::IdPath;
use crate::http::error::{AppError, ErrorBody};
use crate::state::AppState;
use axum::Json;
use axum::extract::State;
use serde::Serialize;
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// (batch name, id) → episode → (frames, records in slot order).
type ByBatch = BTreeMap<(String, i64), BTreeMap<i64, (i64, Vec<Record>)>>;

/// One batch's agreement.
#[derive(Serialize, ToSchema)]
pub struct BatchAgreement {
    /// Batch id.
    pub batch_id: i64,
    /// Batch name.
    pub batch: String,
    /// Episodes with at least one submitted annotation.
    pub episodes: usize,
    /// Per annotation type.
    pub types: Vec<TypeAgreement>,
}

/// Agreement of a project.
#[derive(Serialize, ToSchema)]
pub struct ProjectAgreement {
    /// The thresholds applied.
    pub thresholds: Thresholds,
    /// Per batch, by name.
    pub batches: Vec<BatchAgreement>,
}

/// Agreement per batch and type: statistic, value, items, raters, status (reviewers, leads).
#[utoipa::path(get, path = "/api/v1/projects/{id}/agreement", tag = "agreement",
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = ProjectAgreement), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<ProjectAgreement>, AppError> {
    let project = authz::project(&state, &user, id, ProjectAction::ViewAgreement).await?;
    Ok(Json(compute(&state, &project).await?))
}

/// The agreement report of a project (shared by the API and the dashboard page).
pub async fn compute(state: &AppState, project: &crate::domain::Project) -> Result<ProjectAgreement, AppError> {
    let id = project.id;
    let (_, protocol) = state.store.current_protocol(id, project.task_type, state.clock.now_ms()).await?;
    let rows = state.store.project_annotations(id).await?;
    let mut batches: ByBatch = BTreeMap::new();
    for r in rows {
        let record: Record =
            serde_json::from_str(&r.record).map_err(|e| AppError::Internal(anyhow::anyhow!("stored record: {e}")))?;
        batches
            .entry((r.batch, r.batch_id))
            .or_default()
            .entry(r.episode_id)
            .or_insert((r.frame_count, Vec::new()))
            .1
            .push(record);
    }
    let t = protocol.thresholds;
    let thresholds = Thresholds::from(t);
    let batches = batches
        .into_iter()
        .map(|((batch, batch_id), episodes)| {
            let items: Vec<(i64, Vec<Record>)> = episodes.into_values().collect();
            BatchAgreement {
                batch_id,
                batch,
                episodes: items.len(),
                types: batch_agreement::batch(&items, &thresholds),
            }
        })
        .collect();
    Ok(ProjectAgreement { thresholds, batches })
}
