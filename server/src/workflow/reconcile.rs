//! The reconciliation queue: episodes whose annotators disagree, with both annotations side by
//! side (where blind annotation ends), and the reviewer's final record.
//!
//! Items are opened where their inputs change — after an accepted submit ([`sync_batch`] for
//! the episode's batch) and after a protocol save (every batch) — never on a read.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::CurrentProtocol;
use crate::db::{BatchAnnotation, Json, Reconciliation};
use crate::domain::Project;
use crate::domain::annotation::{self, Record};
use crate::domain::batch_agreement::{self, Thresholds};
use crate::domain::protocol_spec::Protocol;
use crate::domain::reconcile::{self, Reason};
use crate::domain::status::{AgreementKind, AgreementStatus};
use crate::error::{Error, OrNotFound, Result};
use crate::state::AppState;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use utoipa::ToSchema;

/// One annotator's labels, as the reviewer sees them.
#[derive(Serialize, ToSchema)]
pub struct Side {
    /// Annotator.
    pub user_id: i64,
    /// Their login name.
    pub username: String,
    /// Their record.
    pub record: serde_json::Value,
}

/// A queue item with everything the reviewer needs.
#[derive(Serialize, ToSchema)]
pub struct Item {
    #[serde(flatten)]
    pub item: Reconciliation,
    /// Why it is here.
    pub reasons: Vec<Reason>,
    /// Every submitted annotation of the episode.
    pub annotations: Vec<Side>,
    /// The final record, once resolved.
    pub final_record: Option<serde_json::Value>,
}

/// A reviewer's decision.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    /// The final record (take A, take B, or an edit of either, field by field).
    pub record: Record,
    /// Why.
    pub rationale: String,
    /// An edge-case note for the current protocol version, when the disagreement showed an
    /// ambiguity.
    #[serde(default)]
    pub protocol_note: Option<String>,
}

/// Opens items for the episodes of one batch that need one and have none: disagreement on
/// success, partial credit more than one band apart, a boundary or event beyond the
/// tolerance, or a batch whose success agreement is in `reconcile`. `rows` are the batch's
/// submitted annotations (the caller has loaded them for the halt rule already).
pub async fn sync_batch(
    state: &AppState,
    project_id: i64,
    rows: &[BatchAnnotation],
    protocol: &Protocol,
) -> Result<usize> {
    let Some(batch_id) = rows.first().map(|r| r.batch_id) else { return Ok(0) };
    let t = protocol.thresholds;
    let grouped = super::group(rows, |_| true);
    let Some(episodes) = grouped.into_values().next() else { return Ok(0) };
    let items: Vec<(i64, Vec<Record>)> = episodes.values().cloned().collect();
    let batch_reconcile = batch_agreement::batch(&items, &Thresholds::from(t))
        .iter()
        .any(|a| a.kind == AgreementKind::Success && a.status == AgreementStatus::Reconcile);
    let episodes = episodes.iter().map(|(e, (frames, recs))| (*e, *frames, recs.as_slice()));
    open_items(state, project_id, batch_id, episodes, batch_reconcile, protocol).await
}

/// Opens the items of those of `episodes` (id, frame count, records in slot order) of the batch
/// that need one and have none, given the batch-level reconcile flag. Returns how many.
pub async fn open_items<'a>(
    state: &AppState,
    project_id: i64,
    batch_id: i64,
    episodes: impl Iterator<Item = (i64, i64, &'a [Record])>,
    batch_reconcile: bool,
    protocol: &Protocol,
) -> Result<usize> {
    let t = protocol.thresholds;
    let candidates: Vec<(i64, i64, &[Record])> = episodes.filter(|(_, _, recs)| recs.len() >= 2).collect();
    if candidates.is_empty() {
        return Ok(0);
    }
    let known: HashSet<i64> = state.store.reconciliation_episodes(batch_id).await?.into_iter().collect();
    let now = state.clock.now_ms();
    let mut opened = 0;
    for (episode, frames, recs) in candidates {
        if known.contains(&episode) {
            continue;
        }
        let mut why = reconcile::reasons(&recs[0], &recs[1], frames, t.boundary_frames, t.event_frames);
        if why.is_empty() && batch_reconcile {
            why.push(Reason {
                code: "batch_reconcile".into(),
                detail: "the batch's success agreement is in the reconcile band".into(),
            });
        }
        if !why.is_empty() {
            let text = serde_json::to_string(&why).map_err(Error::internal)?;
            state.store.open_reconciliation(project_id, episode, &text, now).await?;
            opened += 1;
        }
    }
    Ok(opened)
}

/// Syncs every batch of a project (after a protocol save: new tolerances, new thresholds).
pub async fn sync_project(state: &AppState, project: &Project, protocol: &Protocol) -> Result<usize> {
    let mut opened = 0;
    for b in state.store.batches(project.id).await? {
        let rows = state.store.batch_annotations(b.id).await?;
        opened += sync_batch(state, project.id, &rows, protocol).await?;
    }
    Ok(opened)
}

/// Syncs every project (at start-up). Returns the items opened.
pub async fn sync_all(state: &AppState) -> Result<usize> {
    let mut opened = 0;
    for project in state.store.list_projects().await? {
        let protocol =
            state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?.protocol;
        opened += sync_project(state, &project, &protocol).await?;
    }
    Ok(opened)
}

/// The project's queue for a reviewer: open items first, each with every annotation.
pub async fn queue(state: &AppState, user: &CurrentUser, project_id: i64) -> Result<Vec<Item>> {
    let project = authz::project(state, user, project_id, ProjectAction::Reconcile).await?;
    let mut out = Vec::new();
    for r in state.store.reconciliations(project.id).await? {
        out.push(item(state, r).await?);
    }
    Ok(out)
}

/// Loads an item for a reviewer of its project (404 for anyone else).
pub async fn load(state: &AppState, user: &CurrentUser, id: i64) -> Result<(Reconciliation, Project)> {
    let not_found = || Error::NotFound(format!("reconciliation item {id} not found"));
    let r = state.store.reconciliation(id).await.or_not_found(not_found)?;
    let project = authz::project(state, user, r.project_id, ProjectAction::Reconcile).await.or_not_found(not_found)?;
    Ok((r, project))
}

/// An item with its annotations and decoded reasons.
pub async fn item(state: &AppState, r: Reconciliation) -> Result<Item> {
    let annotations = state
        .store
        .episode_annotations(r.episode_id)
        .await?
        .into_iter()
        .map(|a| Side { user_id: a.user_id, username: a.username, record: a.record.into_inner() })
        .collect();
    let reasons = r.reasons.0.clone();
    let final_record = r.final_record.clone().map(Json::into_inner);
    Ok(Item { item: r, reasons, annotations, final_record })
}

/// Resolves an item: the final record (validated like an annotation), the rationale, and
/// optionally a protocol note. The final record is kept with who decided and why.
pub async fn resolve(state: &AppState, user: &CurrentUser, id: i64, res: Resolution) -> Result<Item> {
    let (r, project) = load(state, user, id).await?;
    let now = state.clock.now_ms();
    let CurrentProtocol { version, protocol } =
        state.store.current_protocol(project.id, project.task_type, now).await?;
    let episode = state.episode(r.episode_id).await?;
    annotation::validate(&res.record, episode.episode.frame_count, &protocol)
        .map_err(|e| Error::invalid(format!("record.{}", e.field), e.message))?;
    let rationale = res.rationale.trim();
    if rationale.is_empty() || rationale.chars().count() > 4000 {
        return Err(Error::invalid("rationale", "say why, in 1 to 4000 characters"));
    }
    let text = serde_json::to_string(&res.record).map_err(Error::internal)?;
    let resolved = state.store.resolve_reconciliation(id, &text, rationale, user.user.id, now).await?;
    if let Some(note) = res.protocol_note.as_deref().map(str::trim).filter(|n| !n.is_empty()) {
        state.store.add_protocol_note(project.id, version, note, user.user.id, now).await?;
    }
    tracing::info!(item = id, episode = r.episode_id, by = %user.user.username, "reconciled");
    item(state, resolved).await
}

/// A reviewer's send-back: whose annotation, and what to look at again.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SendBackRequest {
    /// The login name of the annotator whose annotation goes back (one of the item's two).
    #[schema(min_length = 1, max_length = 64, pattern = r"^[A-Za-z0-9][A-Za-z0-9._-]*$")]
    pub annotator: String,
    /// What to look at again, 1–2000 characters, not blank.
    #[schema(
        max_length = 2000,
        pattern = r"[^\u0009-\u000d\u0020\u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]"
    )]
    pub comment: String,
}

/// Sends one of an open item's annotations back to its annotator with a comment (reviewers):
/// the annotation is withdrawn, their assignment is in progress again with the record as its
/// draft, the item closes; it reopens after the resubmission if the two still disagree.
pub async fn send_back(state: &AppState, user: &CurrentUser, id: i64, req: &SendBackRequest) -> Result<i64> {
    let (r, project) = load(state, user, id).await?;
    if r.status != crate::domain::status::ItemStatus::Open {
        return Err(Error::Conflict("the item is resolved; nothing to send back".into()));
    }
    let comment = crate::domain::text::SEND_BACK_COMMENT.check(&req.comment)?;
    let who = state
        .store
        .episode_annotations(r.episode_id)
        .await?
        .into_iter()
        .find(|a| a.username == req.annotator)
        .ok_or_else(|| Error::invalid("annotator", format!("{:?} has no annotation in this item", req.annotator)))?;
    state.store.send_back(id, r.episode_id, who.user_id, user.user.id, comment, state.clock.now_ms()).await?;
    tracing::info!(item = id, episode = r.episode_id, to = %req.annotator, by = %user.user.username, "annotation sent back");
    Ok(project.id)
}
