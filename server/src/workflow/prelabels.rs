//! Automated pre-labels: importing them from a pipeline (API or CLI), which feeds the
//! `prelabel_disagreement` gate and tier-1 routing.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::error::Error;
use crate::state::AppState;

/// Who is importing: the API's caller (checked for the `Ingest` action here), or an operator
/// running the CLI against the database (whoever can run the binary on it is trusted).
pub enum Caller<'a> {
    /// A user of the HTTP API.
    User(&'a CurrentUser),
    /// The `cairn` command line.
    Operator,
}

/// Imports automated pre-labels from `source` into a project (leads): each label names its
/// episode by id or source name; the first problem is a 422 naming `labels[i].<field>`, and
/// then nothing is stored.
pub async fn import_prelabels(
    state: &AppState,
    caller: Caller<'_>,
    project_id: i64,
    source: &str,
    labels: &[crate::domain::prelabel::Prelabel],
) -> Result<(usize, usize), Error> {
    if let Caller::User(user) = caller {
        authz::project(state, user, project_id, ProjectAction::Ingest).await?;
    }
    let source = crate::domain::text::PRELABEL_SOURCE.check(source)?;
    let mut resolved = Vec::new();
    for (i, l) in labels.iter().enumerate() {
        let at = format!("labels[{i}]");
        l.check(&at)?;
        let id = match (l.episode_id, &l.episode) {
            (Some(id), _) => (state.store.episode_project(id).await.ok() == Some(project_id)).then_some(id),
            (None, Some(name)) => state.store.episode_by_source(project_id, name.trim()).await?,
            (None, None) => None,
        };
        let Some(id) = id else {
            return Err(Error::invalid(format!("{at}.episode"), "no such episode in this project"));
        };
        resolved.push((id, l.success, l.confidence, l.extra().to_string()));
    }
    let rows: Vec<crate::db::NewPrelabel<'_>> = resolved
        .iter()
        .map(|(episode_id, success, confidence, extra)| crate::db::NewPrelabel {
            episode_id: *episode_id,
            success: *success,
            confidence: *confidence,
            extra,
        })
        .collect();
    let stored = state.store.upsert_prelabels(project_id, source, &rows, state.clock.now_ms()).await?;
    let actor = match caller {
        Caller::User(user) => super::audit::by(user),
        Caller::Operator => crate::db::Actor::Operator,
    };
    let detail = serde_json::json!({"labels": labels.len(), "stored": stored});
    let action = crate::domain::status::AuditAction::PrelabelsImported;
    super::audit::record(state, &actor, action, Some(project_id), &format!("pre-labels from {source}"), detail).await?;
    let routed = crate::workflow::tier1::route(state, &state.store.project(project_id).await?).await?;
    Ok((stored, routed))
}
