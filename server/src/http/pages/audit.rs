//! The audit-log page for admins (`GET /admin/audit`): the newest entries, 100 a page.

use super::{Nav, VERSION, render};
use crate::http::extract::PageUser;
use crate::http::pages::PageError;
use crate::state::AppState;
use askama::Template;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;

struct Row {
    id: i64,
    when: String,
    actor: String,
    action: &'static str,
    project: String,
    subject: String,
    detail: String,
}

#[derive(Template)]
#[template(path = "audit.html")]
struct AuditPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    rows: Vec<Row>,
    /// The id to page on from (`?before=`), when there may be more.
    older: Option<i64>,
}

/// `?before=<entry id>`.
#[derive(Deserialize)]
pub struct PageQuery {
    before: Option<i64>,
}

const PER_PAGE: i64 = 100;

/// `GET /admin/audit`.
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    Query(q): Query<PageQuery>,
) -> Result<Response, PageError> {
    let entries = crate::workflow::audit::list(&state, &user, PER_PAGE, q.before).await?;
    let names: std::collections::HashMap<i64, String> =
        state.store.list_projects().await?.into_iter().map(|p| (p.id, p.name)).collect();
    let older = (entries.len() as i64 == PER_PAGE).then(|| entries.last().map(|e| e.id)).flatten();
    let rows = entries
        .into_iter()
        .map(|e| Row {
            id: e.id,
            when: super::fmt_ms(e.at_ms),
            actor: e.actor,
            action: e.action.as_str(),
            project: e
                .project_id
                .map(|p| names.get(&p).cloned().unwrap_or_else(|| format!("#{p}")))
                .unwrap_or_default(),
            subject: e.subject,
            detail: e.detail.0.to_string(),
        })
        .collect();
    let page = AuditPage { nav: Nav::of(&user), section: "audit", version: VERSION, rows, older };
    Ok(render(StatusCode::OK, &page))
}
