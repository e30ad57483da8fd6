//! The login form and logout.

use super::{Nav, VERSION, render, safe_next, see_other};
use crate::auth::{AuthMethod, login, secret, session};
use crate::error::Error;
use crate::http::ClientAddr;
use crate::http::extract;
use crate::http::json::ApiForm;
use crate::state::AppState;
use askama::Template;
use axum::extract::{Query, Request, State};
use axum::http::header::SET_COOKIE;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;

#[derive(Template)]
#[template(path = "login.html")]
struct LoginPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    next: String,
    username: String,
    error: Option<String>,
}

/// `?next=` on the login page.
#[derive(Deserialize)]
pub struct NextQuery {
    #[serde(default)]
    next: String,
}

/// `GET /login`: the form, or straight on when already logged in.
pub async fn form(State(state): State<AppState>, Query(q): Query<NextQuery>, req: Request) -> Response {
    let next = safe_next(&q.next).to_owned();
    let (parts, _) = req.into_parts();
    if let Ok(Some(_)) = extract::authenticate(&parts, &state).await {
        return see_other(&next);
    }
    let page = LoginPage { nav: None, section: "", version: VERSION, next, username: String::new(), error: None };
    render(StatusCode::OK, &page)
}

/// The login form's fields.
#[derive(Deserialize)]
pub struct LoginForm {
    username: String,
    password: String,
    #[serde(default)]
    next: String,
}

/// `POST /login`.
pub async fn submit(
    State(state): State<AppState>,
    ClientAddr(addr): ClientAddr,
    headers: HeaderMap,
    ApiForm(f): ApiForm<LoginForm>,
) -> Response {
    let next = safe_next(&f.next).to_owned();
    match login::login(&state, &f.username, &f.password, &addr).await {
        Ok(done) => {
            if let Some(old) = session::session_id_from(&headers, &state.config) {
                let _ = state.store.delete_session(&secret::storage_hash(&old)).await;
            }
            let mut resp = see_other(&next);
            if let Ok(v) = session::set_cookie(&state.config, &done.session_id).parse() {
                resp.headers_mut().insert(SET_COOKIE, v);
            }
            resp
        }
        Err(e @ (Error::Unauthorized(_) | Error::RateLimited { .. })) => {
            let (status, _) = e.status_and_code();
            let page = LoginPage {
                nav: None,
                section: "",
                version: VERSION,
                next,
                username: f.username,
                error: Some(e.public_message()),
            };
            render(status, &page)
        }
        Err(e) => super::error_page(e),
    }
}

/// `POST /logout`: ends the session and returns to the login page.
pub async fn logout(State(state): State<AppState>, req: Request) -> Response {
    let (parts, _) = req.into_parts();
    if let Ok(Some(u)) = extract::authenticate(&parts, &state).await
        && let AuthMethod::Session { id_hash } = &u.method
        && let Err(e) = state.store.delete_session(id_hash).await
    {
        return super::error_page(e.into());
    }
    let mut resp = see_other("/login");
    if let Ok(v) = session::clear_cookie(&state.config).parse() {
        resp.headers_mut().insert(SET_COOKIE, v);
    }
    resp.into_response()
}
