//! The lead's list of flagged episodes (`/projects/{id}/skipped`): what annotators could not
//! label and why, each with its return to the pool.

use super::{Nav, NoticeQuery, VERSION, fmt_ms, render, see_other};
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::pages::PageError;
use crate::state::AppState;
use crate::workflow::skips;
use askama::Template;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::response::Response;

struct Row {
    episode_id: i64,
    source_name: String,
    batch: String,
    username: String,
    when: String,
    reason: String,
}

#[derive(Template)]
#[template(path = "skipped.html")]
struct SkippedPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project: crate::domain::Project,
    items: Vec<Row>,
    notice: Option<&'static str>,
}

/// `GET /projects/{id}/skipped` (leads, admins).
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    Query(q): Query<NoticeQuery>,
) -> Result<Response, PageError> {
    let items = skips::list(&state, &user, id)
        .await?
        .into_iter()
        .map(|s| Row {
            episode_id: s.episode_id,
            source_name: s.source_name,
            batch: s.batch,
            username: s.username,
            when: fmt_ms(s.skipped_ms),
            reason: s.reason,
        })
        .collect();
    let project = state.store.project(id).await?;
    let notice = (q.notice == "returned").then_some("Returned to the pool: the episode is handed out again.");
    let page = SkippedPage { nav: Nav::of(&user), section: "projects", version: VERSION, project, items, notice };
    Ok(render(StatusCode::OK, &page))
}

/// `POST /projects/{id}/skipped/{episode}/return`.
pub async fn return_to_pool(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    Path((id, episode)): Path<(i64, i64)>,
) -> Result<Response, PageError> {
    skips::return_to_pool(&state, &user, id, episode).await?;
    Ok(see_other(&format!("/projects/{id}/skipped?notice=returned")))
}
