//! User administration for admins in the browser and over the API: create an account (the
//! password generated and shown once), change a role, disable or enable, reset a password.
//! Every change is audited; an admin cannot lock themselves out (demote or disable their own
//! account).

use crate::auth::{CurrentUser, password, secret};
use crate::authz::{self, GlobalAction};
use crate::domain::status::AuditAction;
use crate::domain::{Role, User, validate_username};
use crate::error::{Error, OrNotFound, Result};
use crate::state::AppState;
use crate::workflow::audit;

/// A change to one account; absent fields stay as they are.
#[derive(Clone, Debug, Default, serde::Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UserChange {
    /// The new global role.
    #[serde(default)]
    pub role: Option<Role>,
    /// Disable (true: their sessions end) or enable (false) the account.
    #[serde(default)]
    pub disabled: Option<bool>,
    /// Generate a new password (shown once in the answer); their sessions end.
    #[serde(default)]
    pub reset_password: Option<bool>,
}

/// Every account, by name (admins).
pub async fn list(state: &AppState, user: &CurrentUser) -> Result<Vec<User>> {
    authz::global(user, GlobalAction::ManageUsers)?;
    Ok(state.store.list_users().await?)
}

/// Creates an account with a generated password; returns it with the password, shown once.
pub async fn create(state: &AppState, user: &CurrentUser, username: &str, role: Role) -> Result<(User, String)> {
    authz::global(user, GlobalAction::ManageUsers)?;
    validate_username(username)?;
    let pw = secret::new_password();
    let hash = password::hash(pw.clone()).await.map_err(Error::internal)?;
    let created = state.store.create_user(username, &hash, role, state.clock.now_ms()).await?;
    let detail = serde_json::json!({"role": created.role});
    audit::record(state, &audit::by(user), AuditAction::UserCreated, None, &format!("user {username}"), detail).await?;
    Ok((created, pw))
}

/// Applies `change` to account `id`; returns the account and, after a reset, the new password.
pub async fn update(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    change: &UserChange,
) -> Result<(User, Option<String>)> {
    authz::global(user, GlobalAction::ManageUsers)?;
    let mut target = state.store.user_by_id(id).await.or_not_found(|| Error::NotFound(format!("no user {id}")))?;
    let own = target.id == user.user.id;
    if own && (change.disabled == Some(true) || change.role.is_some_and(|r| r != Role::Admin)) {
        return Err(Error::Conflict("you cannot disable or demote your own account: ask another admin".into()));
    }
    let subject = format!("user {}", target.username);
    let by = audit::by(user);
    if let Some(role) = change.role.filter(|r| *r != target.role) {
        let from = target.role;
        target = state.store.set_role(&target.username, role).await?;
        let detail = serde_json::json!({"from": from, "to": role});
        audit::record(state, &by, AuditAction::RoleChanged, None, &subject, detail).await?;
    }
    match change.disabled {
        Some(true) if !target.disabled => {
            target = state.store.disable_user(&target.username).await?;
            audit::record(state, &by, AuditAction::UserDisabled, None, &subject, serde_json::json!({})).await?;
        }
        Some(false) if target.disabled => {
            target = state.store.enable_user(&target.username).await?;
            audit::record(state, &by, AuditAction::UserEnabled, None, &subject, serde_json::json!({})).await?;
        }
        _ => {}
    }
    let mut new_password = None;
    if change.reset_password == Some(true) {
        let pw = secret::new_password();
        let hash = password::hash(pw.clone()).await.map_err(Error::internal)?;
        state.store.set_password_hash(target.id, &hash, None).await?;
        audit::record(state, &by, AuditAction::PasswordSet, None, &subject, serde_json::json!({})).await?;
        new_password = Some(pw);
    }
    Ok((target, new_password))
}
