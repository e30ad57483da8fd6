//! Export jobs as leads see them: start one, list a project's, read one with its manifest,
//! find its folder for download. Each checks `ProjectAction::Export` itself; an export of a
//! project the caller may not see is a 404, exactly like a missing one.

use super::export::{self as plan, ExportRequest};
use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::{ExportRow, StoreError};
use crate::domain::status::ExportState;
use crate::error::Error;
use crate::export::job;
use crate::state::AppState;
use serde::Serialize;
use std::path::PathBuf;
use utoipa::ToSchema;

/// An export with its counts (and, when asked for one export, its manifest).
#[derive(Serialize, ToSchema)]
pub struct ExportView {
    /// The stored row.
    #[serde(flatten)]
    pub row: ExportRow,
    /// The options, as checked.
    #[schema(value_type = Object)]
    pub options: serde_json::Value,
    /// Excluded episodes by reason code (once done).
    #[schema(value_type = Object)]
    pub excluded_by_reason: serde_json::Value,
    /// Where to download it (once done).
    pub download: Option<String>,
    /// The manifest (`GET /api/v1/exports/{id}` of a finished export).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub manifest: Option<serde_json::Value>,
}

fn view(row: ExportRow) -> ExportView {
    ExportView {
        options: row.options.0.clone(),
        excluded_by_reason: serde_json::json!(row.excluded.0),
        download: (row.state == ExportState::Done).then(|| format!("/api/v1/exports/{}/download", row.id)),
        manifest: None,
        row,
    }
}

/// Plans and starts an export; returns its row as first stored (`running`).
pub async fn start(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    req: &ExportRequest,
) -> Result<ExportView, Error> {
    let plan = plan::plan_for(state, user, project_id, req).await?;
    let options = serde_json::to_string(&plan.options).map_err(|e| Error::Internal(e.into()))?;
    let id = state
        .store
        .create_export(project_id, Some(user.user.id), &plan.options.format, &options, state.clock.now_ms())
        .await?;
    let detail = serde_json::json!({"export_id": id, "options": plan.options});
    let action = crate::domain::status::AuditAction::ExportStarted;
    super::audit::record(state, &super::audit::by(user), action, Some(project_id), &format!("export {id}"), detail)
        .await?;
    job::spawn(state.clone(), plan, id, user.user.username.clone());
    Ok(view(state.store.export(id).await?))
}

/// A project's exports, newest first.
pub async fn list(state: &AppState, user: &CurrentUser, project_id: i64) -> Result<Vec<ExportView>, Error> {
    authz::project(state, user, project_id, ProjectAction::Export).await?;
    Ok(state.store.project_exports(project_id).await?.into_iter().map(view).collect())
}

async fn row(state: &AppState, user: &CurrentUser, id: i64) -> Result<ExportRow, Error> {
    let not_found = || Error::NotFound(format!("export {id} not found"));
    let row = state.store.export(id).await.map_err(|e| match e {
        StoreError::NotFound => not_found(),
        other => other.into(),
    })?;
    authz::project(state, user, row.project_id, ProjectAction::Export).await.map_err(|e| match e {
        Error::NotFound(_) => not_found(),
        other => other,
    })?;
    Ok(row)
}

/// One export, with its manifest once done.
pub async fn show(state: &AppState, user: &CurrentUser, id: i64) -> Result<ExportView, Error> {
    let row = row(state, user, id).await?;
    let done = row.state == ExportState::Done;
    let mut v = view(row);
    if done {
        let path = job::folder(&state.config.data_dir, id).join("manifest.json");
        let text =
            tokio::fs::read(&path).await.map_err(|e| Error::Internal(anyhow::anyhow!("{}: {e}", path.display())))?;
        v.manifest = Some(serde_json::from_slice(&text).map_err(|e| Error::Internal(e.into()))?);
    }
    Ok(v)
}

/// The folder of a finished export and the archive's top folder name; 409 while it runs or
/// after it failed.
pub async fn download(state: &AppState, user: &CurrentUser, id: i64) -> Result<(PathBuf, String), Error> {
    let row = row(state, user, id).await?;
    if row.state != ExportState::Done {
        let why = row.error.map(|e| format!(": {e}")).unwrap_or_default();
        return Err(Error::Conflict(format!(
            "export {id} is {}{why}; only a finished export can be downloaded",
            row.state
        )));
    }
    Ok((job::folder(&state.config.data_dir, id), format!("cairn-export-{id}-{}", row.format)))
}
