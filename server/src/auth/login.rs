//! Checking credentials, with rate limits per account and per client address.
//!
//! Failures are counted in the database over a sliding window, so every server process behind
//! a load balancer sees the same counts. A blocked login is refused before the password is
//! checked, so an attacker learns nothing from a correct guess while blocked.
//!
//! The check and the record are one atomic step: each attempt first reserves a failure row
//! under the limits (`Store::reserve_login_attempt`), then the password is checked; a wrong
//! password keeps the row, a success clears the account's rows. So a burst of concurrent
//! attempts cannot all pass on the same low count: at most the limit are ever checked.

use super::{password, secret};
use crate::domain::User;
use crate::error::Error;
use crate::state::AppState;

/// A successful login: the user and the new session id (to put in the cookie).
pub struct LoggedIn {
    /// Who logged in.
    pub user: User,
    /// The new session's id (only its hash is stored).
    pub session_id: String,
}

/// Checks `username`/`password` from `client_addr` and opens a new session.
pub async fn login(state: &AppState, username: &str, password: &str, client_addr: &str) -> Result<LoggedIn, Error> {
    let store = &state.store;
    let config = &state.config;
    let now = state.clock.now_ms();
    let window_ms = i64::try_from(config.login_window.as_millis()).unwrap_or(i64::MAX);
    let limited = store
        .reserve_login_attempt(
            username,
            client_addr,
            now,
            now - window_ms,
            i64::from(config.login_failures_per_account),
            i64::from(config.login_failures_per_address),
        )
        .await?;
    if let Some(crate::db::LoginFailures { by_account, by_address }) = limited {
        tracing::warn!(username, client_addr, by_account, by_address, "login rate limit reached");
        return Err(Error::RateLimited { retry_after_secs: config.login_window.as_secs() });
    }

    let found = store.user_with_hash(username).await?;
    let (user, hash) = match found {
        Some(c) => (Some(c.user), Some(c.password_hash)),
        None => (None, None),
    };
    let ok = password::verify(password.to_owned(), hash).await;
    let user = match user {
        Some(user) if ok && !user.disabled => user,
        _ => {
            // The reservation made above is the failure's record.
            tracing::info!(username, client_addr, "failed login");
            return Err(Error::Unauthorized("invalid username or password".into()));
        }
    };

    store.clear_login_failures(username, now - window_ms).await?;
    let session_id = secret::new_session_id();
    store.create_session(&secret::storage_hash(&session_id), user.id, now).await?;
    tracing::info!(user = %user.username, client_addr, "logged in");
    Ok(LoggedIn { user, session_id })
}
