//! The admins' user page (`/admin/users`): every account with its role, state and the actions
//! on it (role, disable or enable, password reset), and a form to add one. A generated
//! password is shown once, on the page that answers the form (never in a URL).

use super::{Nav, VERSION, fmt_ms, render};
use crate::auth::CurrentUser;
use crate::domain::Role;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::json::ApiForm;
use crate::http::pages::PageError;
use crate::state::AppState;
use crate::workflow::users::{self, UserChange};
use askama::Template;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;

struct Row {
    id: i64,
    username: String,
    role: &'static str,
    disabled: bool,
    created: String,
    own: bool,
}

#[derive(Template)]
#[template(path = "users.html")]
struct UsersPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    rows: Vec<Row>,
    roles: Vec<&'static str>,
    /// "user NAME: password …", once.
    password: Option<(String, String)>,
    notice: Option<String>,
    error: Option<String>,
}

async fn page(
    state: &AppState,
    user: &CurrentUser,
    status: StatusCode,
    password: Option<(String, String)>,
    notice: Option<String>,
    error: Option<String>,
) -> Result<Response, PageError> {
    let rows = users::list(state, user)
        .await?
        .into_iter()
        .map(|u| Row {
            own: u.id == user.user.id,
            id: u.id,
            username: u.username,
            role: u.role.as_str(),
            disabled: u.disabled,
            created: fmt_ms(u.created_ms),
        })
        .collect();
    let roles = Role::ALL.iter().map(|r| r.as_str()).collect();
    let p = UsersPage { nav: Nav::of(user), section: "users", version: VERSION, rows, roles, password, notice, error };
    Ok(render(status, &p))
}

/// `GET /admin/users`.
pub async fn show(State(state): State<AppState>, PageUser(user): PageUser) -> Result<Response, PageError> {
    page(&state, &user, StatusCode::OK, None, None, None).await
}

/// The add-a-user form.
#[derive(Deserialize)]
pub struct NewUserForm {
    username: String,
    role: String,
}

fn refused(e: Error) -> Result<(StatusCode, String), PageError> {
    match e {
        e @ (Error::Invalid { .. } | Error::Conflict(_) | Error::NotFound(_)) => {
            let (status, _) = e.status_and_code();
            Ok((status, e.public_message()))
        }
        other => Err(other.into()),
    }
}

/// `POST /admin/users`: creates the account; the page shows its password once.
pub async fn create(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    ApiForm(f): ApiForm<NewUserForm>,
) -> Result<Response, PageError> {
    let role: Result<Role, Error> = f.role.parse().map_err(|m: String| Error::invalid("role", m));
    match async { users::create(&state, &user, f.username.trim(), role?).await }.await {
        Ok((u, pw)) => page(&state, &user, StatusCode::CREATED, Some((u.username, pw)), None, None).await,
        Err(e) => {
            let (status, msg) = refused(e)?;
            page(&state, &user, status, None, None, Some(msg)).await
        }
    }
}

/// One account's action: `role`, `disable`, `enable` or `reset`.
#[derive(Deserialize)]
pub struct ChangeForm {
    action: String,
    #[serde(default)]
    role: String,
}

/// `POST /admin/users/{id}`: applies one action; a reset shows the new password once.
pub async fn change(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    ApiForm(f): ApiForm<ChangeForm>,
) -> Result<Response, PageError> {
    let change = match f.action.as_str() {
        "role" => match f.role.parse::<Role>() {
            Ok(r) => UserChange { role: Some(r), ..Default::default() },
            Err(m) => return page(&state, &user, StatusCode::UNPROCESSABLE_ENTITY, None, None, Some(m)).await,
        },
        "disable" => UserChange { disabled: Some(true), ..Default::default() },
        "enable" => UserChange { disabled: Some(false), ..Default::default() },
        "reset" => UserChange { reset_password: Some(true), ..Default::default() },
        other => {
            let msg = format!("unknown action {other:?}");
            return page(&state, &user, StatusCode::UNPROCESSABLE_ENTITY, None, None, Some(msg)).await;
        }
    };
    match users::update(&state, &user, id, &change).await {
        Ok((u, Some(pw))) => page(&state, &user, StatusCode::OK, Some((u.username, pw)), None, None).await,
        Ok((u, None)) => {
            let what = match f.action.as_str() {
                "role" => format!("{} is now {}", u.username, u.role),
                "disable" => format!("{} is disabled; their sessions were ended", u.username),
                _ => format!("{} is enabled again", u.username),
            };
            page(&state, &user, StatusCode::OK, None, Some(what), None).await
        }
        Err(e) => {
            let (status, msg) = refused(e)?;
            page(&state, &user, status, None, None, Some(msg)).await
        }
    }
}
