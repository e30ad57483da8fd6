//! Extractors that authenticate a request (a bearer token or a session cookie) and find the
//! client's address. Who the caller is ([`CurrentUser`]) is an `auth` type; reading it from a
//! request is HTTP's business.

use crate::auth::{AuthMethod, CurrentUser, session};
use crate::error::Error;
use crate::http::pages::PageError;
use crate::state::{AppState, claim_write};
use axum::extract::FromRequestParts;
use axum::http::HeaderMap;
use axum::http::header::AUTHORIZATION;
use axum::http::request::Parts;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;

/// The authenticated user of a page request; without one the browser is sent to the login page.
#[derive(Clone, Debug)]
pub struct PageUser(pub CurrentUser);

/// Authenticates from the request head. `Ok(None)` means no credentials were presented.
/// Credentials are looked up through the access cache ([`crate::state::Access`]: at most 1 s
/// old, dropped at once by this instance's own revocations); expiry is checked every time.
pub async fn authenticate(parts: &Parts, state: &AppState) -> Result<Option<CurrentUser>, Error> {
    let now = state.clock.now_ms();
    if let Some(value) = parts.headers.get(AUTHORIZATION) {
        let token = value
            .to_str()
            .ok()
            .and_then(|v| v.strip_prefix("Bearer "))
            .ok_or_else(|| Error::Unauthorized("the Authorization header must be `Bearer <token>`".into()))?;
        let Some(tok) = state.access.token(&state.store, token.trim(), now).await? else {
            return Err(Error::Unauthorized("invalid or revoked API token".into()));
        };
        if claim_write(&tok.last_used_ms, now, session::TOUCH_AFTER_MS) {
            state.store.touch_token(tok.token_id, now).await?;
        }
        return Ok(Some(CurrentUser { user: tok.user.clone(), method: AuthMethod::Token { id: tok.token_id } }));
    }
    let Some(id) = session::session_id_from(&parts.headers, &state.config) else {
        return Ok(None);
    };
    let Some(rec) = state.access.session(&state.store, &id, now).await? else {
        return Ok(None);
    };
    let last_seen = rec.last_seen_ms.load(Ordering::Relaxed);
    if rec.user.disabled || !session::is_live(&state.config, rec.created_ms, last_seen, now) {
        state.store.delete_session(&rec.id_hash).await?;
        return Ok(None);
    }
    if claim_write(&rec.last_seen_ms, now, session::TOUCH_AFTER_MS) {
        state.store.touch_session(&rec.id_hash, now).await?;
    }
    Ok(Some(CurrentUser { user: rec.user.clone(), method: AuthMethod::Session { id_hash: rec.id_hash.clone() } }))
}

impl FromRequestParts<AppState> for CurrentUser {
    type Rejection = Error;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, Self::Rejection> {
        if let Some(u) = parts.extensions.get::<CurrentUser>() {
            return Ok(u.clone());
        }
        let user = authenticate(parts, state)
            .await?
            .ok_or_else(|| Error::Unauthorized("log in first: no valid session or token".into()))?;
        parts.extensions.insert(user.clone());
        Ok(user)
    }
}

impl FromRequestParts<AppState> for PageUser {
    type Rejection = PageError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, Self::Rejection> {
        match authenticate(parts, state).await {
            Ok(Some(user)) => Ok(PageUser(user)),
            Ok(None) | Err(Error::Unauthorized(_)) => {
                let next = parts.uri.path_and_query().map(|p| p.as_str()).unwrap_or("/");
                Err(PageError::Login { next: next.to_owned() })
            }
            Err(e) => Err(PageError::App(e)),
        }
    }
}

/// The client's address: the TCP peer, or the last `X-Forwarded-For` hop when the config says
/// a proxy in front sets it (the last hop is the one the proxy itself appended).
pub fn client_addr(parts: &Parts, state: &AppState) -> String {
    if state.config.trust_forwarded_for
        && let Some(addr) = forwarded_for(&parts.headers)
    {
        return addr;
    }
    parts
        .extensions
        .get::<axum::extract::ConnectInfo<SocketAddr>>()
        .map(|ci| ci.0.ip().to_string())
        .unwrap_or_else(|| "unknown".to_owned())
}

fn forwarded_for(headers: &HeaderMap) -> Option<String> {
    let value = headers.get("x-forwarded-for")?.to_str().ok()?;
    let last = value.rsplit(',').next()?.trim();
    (!last.is_empty()).then(|| last.to_owned())
}
