//! The audit log: recording who did what (called by the other workflow operations and the
//! CLI right after an audited action has been stored) and reading it (admins).
//!
//! An entry is written after its action commits, not in the same transaction: an action is
//! never undone because its entry could not be written, but the failure is returned to the
//! caller and logged, so it does not go unnoticed.

use crate::auth::CurrentUser;
use crate::authz::{self, GlobalAction};
use crate::db::{Actor, AuditEntry};
use crate::domain::status::AuditAction;
use crate::error::{Error, Result};
use crate::state::AppState;

/// The actor of a signed-in user.
pub fn by(user: &CurrentUser) -> Actor<'_> {
    Actor::User(user.user.id, &user.user.username)
}

/// Appends an entry: `actor` did `action` to `subject` (in `project`), with `detail`.
pub async fn record(
    state: &AppState,
    actor: &Actor<'_>,
    action: AuditAction,
    project: Option<i64>,
    subject: &str,
    detail: serde_json::Value,
) -> Result<()> {
    state.store.record_audit(actor, action, project, subject, &detail, state.clock.now_ms()).await.map_err(|e| {
        tracing::error!(error = %e, %action, subject, "audit entry not written");
        Error::from(e)
    })
}

/// Up to `limit` (1–500) entries older than entry `before`, newest first (admins).
pub async fn list(state: &AppState, user: &CurrentUser, limit: i64, before: Option<i64>) -> Result<Vec<AuditEntry>> {
    authz::global(user, GlobalAction::ReadAudit)?;
    if !(1..=500).contains(&limit) {
        return Err(Error::invalid("limit", "must be between 1 and 500"));
    }
    Ok(state.store.audit_entries(limit, before).await?)
}
