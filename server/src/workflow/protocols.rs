//! Protocol versions: saving a new version (which re-routes tier 1 and re-measures every batch
//! under the new thresholds) and edge-case notes.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::status::AuditAction;
use crate::error::Error;
use crate::state::AppState;

/// Saves a new protocol version (leads): validated, stored, then tier 1 routes the episodes a
/// newly enabled tier 1 applies to and every batch is measured against the new thresholds (halts and reconciliation items).
/// Returns the version.
pub async fn save_protocol(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    p: &crate::domain::protocol_spec::Protocol,
) -> Result<i64, Error> {
    let project = authz::project(state, user, project_id, ProjectAction::ManageProtocol).await?;
    p.validate()?;
    let v = state.store.save_protocol(project_id, project.task_type, p, user.user.id, state.clock.now_ms()).await?;
    tracing::info!(project = project_id, version = v, by = %user.user.username, "protocol saved");
    let detail = serde_json::json!({"version": v});
    let actor = super::audit::by(user);
    super::audit::record(
        state,
        &actor,
        AuditAction::ProtocolSaved,
        Some(project_id),
        &format!("protocol v{v}"),
        detail,
    )
    .await?;
    crate::workflow::tier1::route(state, &project).await?;
    // New thresholds apply to the batches' agreement at once, not only from the next submit.
    for b in state.store.batches(project_id).await? {
        super::submit::remeasure(state, project_id, b.id, v, p).await?;
    }
    Ok(v)
}

/// Attaches an edge-case note to a protocol version (reviewers, leads); `None`: the current one.
pub async fn add_protocol_note(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    version: Option<i64>,
    text: &str,
) -> Result<crate::db::ProtocolNote, Error> {
    let project = authz::project(state, user, project_id, ProjectAction::NoteProtocol).await?;
    let text = crate::domain::text::PROTOCOL_NOTE.check(text)?;
    let now = state.clock.now_ms();
    let current = state.store.current_protocol(project_id, project.task_type, now).await?.version;
    let version = version.unwrap_or(current);
    if !(1..=current).contains(&version) {
        return Err(Error::invalid("version", format!("must be a version of this protocol, 1 to {current}")));
    }
    Ok(state.store.add_protocol_note(project_id, version, text, user.user.id, now).await?)
}
