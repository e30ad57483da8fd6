//! The agreement report: per batch and annotation type, from the submitted annotations
//! (each batch measured on its own rows, remembered under their fingerprint), with each
//! batch's halts. The statistics are pure functions in
//! [`crate::domain::batch_agreement`]; this module loads and groups.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::{BatchAnnotation, BatchHold};
use crate::domain::Project;
use crate::domain::annotation::Record;
use crate::domain::batch_agreement::{self, Thresholds, TypeAgreement};
use crate::error::Result;
use crate::state::AppState;
use serde::Serialize;
use std::collections::HashMap;
use utoipa::ToSchema;

/// One batch's agreement.
#[derive(Serialize, ToSchema)]
pub struct BatchAgreement {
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

/// The agreement report of a project, for a caller who may see agreement (reviewers, leads).
pub async fn project_report(state: &AppState, user: &CurrentUser, project_id: i64) -> Result<ProjectAgreement> {
    let project = authz::project(state, user, project_id, ProjectAction::ViewAgreement).await?;
    compute(state, &project).await
}

/// The agreement report of a project the caller has already been authorized for: each
/// batch's agreement as remembered under its current fingerprint (`state/agreement_cache.rs`),
/// measured now from that batch's rows alone where it changed. Equal to [`report`] over the
/// project's rows: both measure each batch on its own rows (`tests/summaries.rs`).
pub async fn compute(state: &AppState, project: &Project) -> Result<ProjectAgreement> {
    let protocol = state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?.protocol;
    let thresholds = Thresholds::from(protocol.thresholds);
    let store = &state.store;
    let holds = store.project_holds(project.id).await?;
    let names: HashMap<i64, String> = store.batches(project.id).await?.into_iter().map(|b| (b.id, b.name)).collect();
    let episodes: HashMap<i64, i64> = store.batch_annotated_episodes(project.id).await?.into_iter().collect();
    let mut batches = Vec::new();
    for (batch_id, fingerprint) in store.batch_fingerprints(project.id).await? {
        let (Some(name), Some(&episodes)) = (names.get(&batch_id), episodes.get(&batch_id)) else { continue };
        let types = match state.agreement.get(batch_id, fingerprint, &thresholds) {
            Some(types) => types.as_ref().clone(),
            None => super::export::measure(state, batch_id, &thresholds).await?,
        };
        let holds: Vec<BatchHold> = holds.iter().filter(|h| h.batch_id == batch_id).cloned().collect();
        batches.push(BatchAgreement {
            batch_id,
            batch: name.clone(),
            episodes: usize::try_from(episodes).unwrap_or(0),
            types,
            halted: holds.iter().any(|h| h.reopened_ms.is_none()),
            holds,
        });
    }
    batches.sort_by(|a, b| (a.batch.as_str(), a.batch_id).cmp(&(b.batch.as_str(), b.batch_id)));
    Ok(ProjectAgreement { thresholds, batches })
}

/// The report from a project's annotations and holds (the dashboard loads the annotations once
/// for this and for the history).
pub fn report(rows: &[BatchAnnotation], thresholds: Thresholds, holds: Vec<BatchHold>) -> Result<ProjectAgreement> {
    let batches = super::group(rows, |_| true)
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
