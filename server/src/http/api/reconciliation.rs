//! The reconciliation queue: episodes whose annotators disagree, with both annotations side
//! by side (where blind annotation ends), and the reviewer's final record.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::Reconciliation;
use crate::domain::annotation::{self, Record};
use crate::domain::batch_agreement::{self, Thresholds};
use crate::domain::reconcile::{self, Reason};
use crate::error::{Error, OrNotFound};
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use axum::Json;
use axum::extract::{Query, State};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

/// Which project's queue.
#[derive(Deserialize, IntoParams)]
pub struct QueueQuery {
    /// Project id.
    pub project: i64,
}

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
    /// The item.
    #[serde(flatten)]
    pub item: Reconciliation,
    /// Why it is here.
    pub reasons: Vec<Reason>,
    /// Every submitted annotation of the episode.
    pub annotations: Vec<Side>,
    /// The final record, once resolved.
    pub final_record: Option<serde_json::Value>,
}

fn json_err(e: serde_json::Error) -> Error {
    Error::Internal(anyhow::anyhow!("stored JSON: {e}"))
}

async fn item(state: &AppState, r: Reconciliation) -> Result<Item, Error> {
    let annotations = state
        .store
        .episode_annotations(r.episode_id)
        .await?
        .into_iter()
        .map(|(user_id, username, rec)| {
            Ok(Side { user_id, username, record: serde_json::from_str(&rec).map_err(json_err)? })
        })
        .collect::<Result<_, Error>>()?;
    let reasons = serde_json::from_str(&r.reasons).map_err(json_err)?;
    let final_record = r.final_record.as_deref().map(serde_json::from_str).transpose().map_err(json_err)?;
    Ok(Item { item: r, reasons, annotations, final_record })
}

/// Opens items for every episode that needs one: disagreement on success, partial credit more
/// than one band apart, a boundary or event beyond the tolerance, or a batch whose success
/// agreement is in `reconcile`.
pub async fn sync(state: &AppState, project: &crate::domain::Project) -> Result<(), Error> {
    let now = state.clock.now_ms();
    let (_, protocol) = state.store.current_protocol(project.id, project.task_type, now).await?;
    let t = protocol.thresholds;
    let thresholds = Thresholds::from(t);
    let batches = crate::workflow::by_batch(state.store.project_annotations(project.id).await?, |_| true)?;
    for episodes in batches.values() {
        let items: Vec<(i64, Vec<Record>)> = episodes.values().cloned().collect();
        let batch_reconcile =
            batch_agreement::batch(&items, &thresholds).iter().any(|t| t.kind == "success" && t.status == "reconcile");
        for (episode, (frames, recs)) in episodes {
            if recs.len() < 2 {
                continue;
            }
            let mut why = reconcile::reasons(&recs[0], &recs[1], *frames, t.boundary_frames, t.event_frames);
            if why.is_empty() && batch_reconcile {
                why.push(Reason {
                    code: "batch_reconcile".into(),
                    detail: "the batch's success agreement is in the reconcile band".into(),
                });
            }
            if !why.is_empty() {
                let text = serde_json::to_string(&why).map_err(Error::internal)?;
                state.store.open_reconciliation(project.id, *episode, &text, now).await?;
            }
        }
    }
    Ok(())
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
    let project = authz::project(&state, &user, q.project, ProjectAction::Reconcile).await?;
    sync(&state, &project).await?;
    let mut out = Vec::new();
    for r in state.store.reconciliations(project.id).await? {
        out.push(item(&state, r).await?);
    }
    Ok(Json(out))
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
    Ok(Json(resolve_item(&state, &user, id, res).await?))
}

/// Loads an item for a reviewer of its project (404 for anyone else).
pub async fn load(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
) -> Result<(Reconciliation, crate::domain::Project), Error> {
    let not_found = || Error::NotFound(format!("reconciliation item {id} not found"));
    let r = state.store.reconciliation(id).await.or_not_found(not_found)?;
    let project =
        authz::project(state, user, r.project_id, ProjectAction::Reconcile).await.or_not_found(not_found)?;
    Ok((r, project))
}

/// An item with its annotations, for the reviewer page.
pub async fn item_of(state: &AppState, r: Reconciliation) -> Result<Item, Error> {
    item(state, r).await
}

/// Resolves an item (shared by the API and the reviewer page).
pub async fn resolve_item(state: &AppState, user: &CurrentUser, id: i64, res: Resolution) -> Result<Item, Error> {
    let (r, project) = load(state, user, id).await?;
    let now = state.clock.now_ms();
    let (version, protocol) = state.store.current_protocol(project.id, project.task_type, now).await?;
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
