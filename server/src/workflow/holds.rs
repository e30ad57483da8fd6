//! Halting a batch whose agreement is below the reconcile threshold, and re-opening it. After
//! every accepted submit the episode's batch is re-measured; a halt stops new assignments
//! (`Store::next_assignment_with` skips held batches). A lead re-opens a batch only under a
//! protocol version later than the one it halted under, and from then on the halt rule
//! measures only annotations made under the re-opening version or later, so the labels that
//! caused the halt cannot halt it again at once.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::BatchAnnotation;
use crate::db::BatchHold;
use crate::db::Fingerprint;
use crate::domain::batch_agreement::{self, Thresholds};
use crate::domain::holds;
use crate::domain::protocol_spec::Protocol;
use crate::error::{Error, OrNotFound};
use crate::state::AppState;

/// The protocol version from which a batch's annotations count for its halt rule.
pub fn counting_from(holds: &[BatchHold]) -> i64 {
    holds.iter().filter_map(|h| h.reopened_version).max().unwrap_or(0)
}

/// Re-measures a batch under the project's current protocol (`version`, `protocol`: the
/// caller has them at hand) and halts it when a required type's agreement says so. `rows` are
/// the batch's submitted annotations, decoded. Returns the reason when this call halted it.
pub async fn check_batch(
    state: &AppState,
    batch_id: i64,
    version: i64,
    protocol: &Protocol,
    rows: &[BatchAnnotation],
) -> Result<Option<String>, Error> {
    let past = state.store.batch_holds(batch_id).await?;
    if past.iter().any(|h| h.reopened_ms.is_none()) {
        return Ok(None);
    }
    let from = counting_from(&past);
    let grouped = super::group(rows, |r| r.protocol_version.unwrap_or(0) >= from);
    let Some(episodes) = grouped.into_values().next() else { return Ok(None) };
    let items: Vec<_> = episodes.into_values().collect();
    let double = items.iter().filter(|(_, r)| r.len() >= 2).count();
    let thresholds = Thresholds::from(protocol.thresholds);
    let types = batch_agreement::batch(&items, &thresholds);
    if from == 0 {
        // Measured over every annotation of the batch, as an export plan measures it: kept,
        // so that the plan measures again only what changed after this.
        state.agreement.put(batch_id, Fingerprint::of(rows), &thresholds, std::sync::Arc::new(types.clone()));
    }
    let name = rows.first().map_or("", |r| r.batch.as_str());
    decide(state, batch_id, name, version, protocol, &types, double).await
}

/// The halt rule on a measurement of the batch (its annotations in the rule's window: `types`,
/// and `double` episodes with two or more): halts it when a required type says so. Returns
/// the reason when this call halted it.
pub async fn decide(
    state: &AppState,
    batch_id: i64,
    name: &str,
    version: i64,
    protocol: &Protocol,
    types: &[batch_agreement::TypeAgreement],
    double: usize,
) -> Result<Option<String>, Error> {
    let Some(reason) = holds::halt_reason(
        types,
        &protocol.required,
        double,
        protocol.thresholds.min_items,
        protocol.thresholds.reconcile,
    ) else {
        return Ok(None);
    };
    if state.store.halt_batch(batch_id, version, &reason, state.clock.now_ms()).await? {
        // A halt is the quality gate doing its job, not a fault: info, with the batch's name.
        tracing::info!(batch = %name, batch_id, %reason, "batch halted: no new assignments until a lead re-opens it");
        return Ok(Some(reason));
    }
    Ok(None)
}

/// Re-opens a halted batch of the project under the current protocol version, which must be
/// later than the one it halted under (leads).
pub async fn reopen(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    batch_id: i64,
    note: &str,
) -> Result<BatchHold, Error> {
    let project = &authz::project(state, user, project_id, ProjectAction::ManageProtocol).await?;
    let note = crate::domain::text::REOPEN_NOTE.check(note)?;
    let batches = state.store.batches(project.id).await?;
    let Some(batch) = batches.iter().find(|b| b.id == batch_id) else {
        return Err(Error::NotFound("no such batch in this project".into()));
    };
    let past = state.store.batch_holds(batch_id).await?;
    let Some(open) = past.iter().find(|h| h.reopened_ms.is_none()) else {
        return Err(Error::Conflict(format!("batch {:?} is not halted", batch.name)));
    };
    let now = state.clock.now_ms();
    let version = state.store.current_protocol(project.id, project.task_type, now).await?.version;
    if version <= open.halted_version {
        return Err(Error::Conflict(format!(
            "batch {:?} halted under protocol v{}; save a protocol revision (v{} or later) that addresses the \
             disagreement before re-opening it",
            batch.name,
            open.halted_version,
            open.halted_version + 1
        )));
    }
    let hold = state
        .store
        .reopen_batch(batch_id, user.user.id, version, note, now)
        .await
        .or_not_found(|| Error::Conflict(format!("batch {:?} is not halted", batch.name)))?;
    tracing::info!(project = project.id, batch = batch_id, version, by = %user.user.username, "batch re-opened");
    let detail = serde_json::json!({"batch_id": batch_id, "version": version, "note": note});
    let action = crate::domain::status::AuditAction::BatchReopened;
    super::audit::record(
        state,
        &super::audit::by(user),
        action,
        Some(project.id),
        &format!("batch {}", batch.name),
        detail,
    )
    .await?;
    Ok(hold)
}
