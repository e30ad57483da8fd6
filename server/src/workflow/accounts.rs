//! A user's own account: changing the password and creating API tokens.

use crate::auth::{AuthMethod, CurrentUser, password, secret};
use crate::domain::{ApiToken, validate_password};
use crate::error::Error;
use crate::state::AppState;

/// Changes the user's own password after checking the current one. Every other session of the
/// user ends; the one making the change stays.
pub async fn change_password(state: &AppState, user: &CurrentUser, current: &str, new: &str) -> Result<(), Error> {
    let stored = state.store.password_hash(user.user.id).await?;
    if !password::verify(current.to_owned(), Some(stored)).await {
        return Err(Error::invalid("current_password", "is not your current password"));
    }
    validate_password(new).map_err(|e| Error::invalid("new_password", e.message))?;
    let hash = password::hash(new.to_owned()).await?;
    let keep = match &user.method {
        AuthMethod::Session { id_hash } => Some(id_hash.as_str()),
        AuthMethod::Token { .. } => None,
    };
    state.store.set_password_hash(user.user.id, &hash, keep).await?;
    tracing::info!(user = %user.user.username, "password changed");
    Ok(())
}

/// Creates an API token for the user; returns its metadata and the secret (shown once).
pub async fn create_token(state: &AppState, user: &CurrentUser, label: &str) -> Result<(ApiToken, String), Error> {
    let label = crate::domain::text::TOKEN_LABEL.check(label)?;
    let token = secret::new_api_token();
    let meta =
        state.store.create_token(user.user.id, &secret::storage_hash(&token), label, state.clock.now_ms()).await?;
    Ok((meta, token))
}
