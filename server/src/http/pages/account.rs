//! The account page: who you are, password change, API tokens.

use super::{Nav, NoticeQuery, VERSION, render, see_other};
use crate::auth::CurrentUser;
use crate::domain::{Project, User};
use crate::error::Error;
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::json::ApiForm;
use crate::http::pages::PageError;
use crate::state::AppState;
use askama::Template;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;

struct TokenView {
    id: i64,
    label: String,
    created: String,
    last_used: String,
}

#[derive(Template)]
#[template(path = "account.html")]
struct AccountPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    user: User,
    projects: Vec<Project>,
    tokens: Vec<TokenView>,
    new_token: Option<String>,
    notice: Option<&'static str>,
    error: Option<String>,
}

#[derive(Default)]
struct Extras {
    new_token: Option<String>,
    notice: Option<&'static str>,
    error: Option<Error>,
}

async fn account_page(
    state: &AppState,
    user: &CurrentUser,
    status: StatusCode,
    extras: Extras,
) -> Result<Response, PageError> {
    let projects = state.store.projects_visible_to(&user.user).await?;
    let tokens = state
        .store
        .list_tokens(user.user.id)
        .await?
        .into_iter()
        .map(|t| TokenView {
            id: t.id,
            label: t.label,
            created: super::fmt_ms(t.created_ms),
            last_used: t.last_used_ms.map_or_else(|| "never".to_owned(), super::fmt_ms),
        })
        .collect();
    let page = AccountPage {
        nav: Nav::of(user),
        section: "account",
        version: VERSION,
        user: user.user.clone(),
        projects,
        tokens,
        new_token: extras.new_token,
        notice: extras.notice,
        error: extras.error.map(|e| e.public_message()),
    };
    Ok(render(status, &page))
}

/// `GET /account`.
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    Query(q): Query<NoticeQuery>,
) -> Result<Response, PageError> {
    let notice = match q.notice.as_str() {
        "password" => Some("Password changed. Your other sessions have been logged out."),
        "revoked" => Some("Token revoked."),
        _ => None,
    };
    account_page(&state, &user, StatusCode::OK, Extras { notice, ..Default::default() }).await
}

/// The password form.
#[derive(Deserialize)]
pub struct PasswordForm {
    current_password: String,
    new_password: String,
}

/// `POST /account/password`.
pub async fn change_password(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    ApiForm(f): ApiForm<PasswordForm>,
) -> Result<Response, PageError> {
    match crate::workflow::accounts::change_password(&state, &user, &f.current_password, &f.new_password).await {
        Ok(()) => Ok(see_other("/account?notice=password")),
        Err(e @ Error::Invalid { .. }) => {
            account_page(
                &state,
                &user,
                StatusCode::UNPROCESSABLE_ENTITY,
                Extras { error: Some(e), ..Default::default() },
            )
            .await
        }
        Err(e) => Err(e.into()),
    }
}

/// The new-token form.
#[derive(Deserialize)]
pub struct TokenForm {
    #[serde(default)]
    label: String,
}

/// `POST /account/tokens`: shows the new token once, on the page itself (no redirect, so the
/// secret never lands in a URL or the history).
pub async fn create_token(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    ApiForm(f): ApiForm<TokenForm>,
) -> Result<Response, PageError> {
    match crate::workflow::accounts::create_token(&state, &user, &f.label).await {
        Ok((_, token)) => {
            account_page(&state, &user, StatusCode::CREATED, Extras { new_token: Some(token), ..Default::default() })
                .await
        }
        Err(e @ Error::Invalid { .. }) => {
            account_page(
                &state,
                &user,
                StatusCode::UNPROCESSABLE_ENTITY,
                Extras { error: Some(e), ..Default::default() },
            )
            .await
        }
        Err(e) => Err(e.into()),
    }
}

/// `POST /account/tokens/{id}/delete`.
pub async fn delete_token(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
) -> Result<Response, PageError> {
    state.store.delete_token(user.user.id, id).await?;
    Ok(see_other("/account?notice=revoked"))
}
