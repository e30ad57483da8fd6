//! The annotator's queue page and the annotate page (a shell; the timeline is an ES module
//! that talks to the API).

use super::{Nav, NoticeQuery, VERSION, render, see_other};
use crate::auth::CurrentUser;
use crate::authz::{self, AssignmentAction, ProjectAction};
use crate::domain::Project;
use crate::domain::status::AssignmentStatus;
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::pages::PageError;
use crate::state::AppState;
use askama::Template;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::Response;

struct Row {
    id: i64,
    source: String,
    batch: String,
    when: String,
    /// A reviewer sent it back: who and what to look at.
    returned: Option<String>,
}

#[derive(Template)]
#[template(path = "queue.html")]
struct QueuePage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project: Project,
    drafts: Vec<Row>,
    done: Vec<Row>,
    notice: Option<&'static str>,
    /// Batches halted for a protocol revision (their episodes are not handed out).
    halted: Vec<String>,
    /// Per batch: done, in progress, left for me, my time per episode.
    progress: Vec<ProgressRow>,
    /// The protocol's expected time per episode, in words ("30–60 s").
    expected: String,
}

struct ProgressRow {
    batch: String,
    episodes: i64,
    done: i64,
    in_progress: i64,
    remaining: i64,
    /// My mean time per episode, and whether it is under 80% of the expected minimum (a hint of
    /// rushing or of an ambiguous protocol).
    mean: String,
    fast: bool,
}

async fn queue_page(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    notice: Option<&'static str>,
) -> Result<Response, PageError> {
    let project = authz::project(state, user, id, ProjectAction::View).await?;
    let mine = state.store.user_assignments(user.user.id, Some(id)).await?;
    let sent_back = state.store.open_send_backs(user.user.id, id).await?;
    let row = |a: &crate::db::AssignmentListed, ms: i64| Row {
        id: a.assignment.id,
        source: a.source_name.clone(),
        batch: a.batch.clone(),
        when: super::fmt_ms(ms),
        returned: sent_back
            .iter()
            .find(|s| s.assignment_id == a.assignment.id)
            .map(|s| format!("sent back by {}: {}", s.reviewer.as_deref().unwrap_or("a reviewer"), s.comment)),
    };
    let drafts = mine
        .iter()
        .filter(|a| a.assignment.status == AssignmentStatus::InProgress)
        .map(|a| row(a, a.assignment.draft_ms.unwrap_or(a.assignment.created_ms)))
        .collect();
    let done = mine
        .iter()
        .filter(|a| a.assignment.status == AssignmentStatus::Submitted)
        .map(|a| row(a, a.assignment.submitted_ms.unwrap_or(a.assignment.updated_ms)))
        .collect();
    let halted =
        state.store.project_holds(id).await?.into_iter().filter(|h| h.reopened_ms.is_none()).map(|h| h.batch).collect();
    let protocol = state.store.current_protocol(id, project.task_type, state.clock.now_ms()).await?.protocol;
    let min_ms = i64::from(protocol.expected_secs.min) * 1000;
    let progress = state
        .store
        .user_progress(id, user.user.id, protocol.overlap)
        .await?
        .into_iter()
        .map(|p| ProgressRow {
            mean: p.mean_active_ms.map_or_else(|| "–".into(), |ms| format!("{:.0} s", ms as f64 / 1000.0)),
            fast: p.mean_active_ms.is_some_and(|ms| ms * 10 < min_ms * 8),
            batch: p.batch,
            episodes: p.episodes,
            done: p.done,
            in_progress: p.in_progress,
            remaining: p.remaining,
        })
        .collect();
    let expected = format!("{}–{} s", protocol.expected_secs.min, protocol.expected_secs.max);
    let page = QueuePage {
        nav: Nav::of(user),
        section: "projects",
        version: VERSION,
        project,
        drafts,
        done,
        notice,
        halted,
        progress,
        expected,
    };
    Ok(render(StatusCode::OK, &page))
}

/// `GET /projects/{id}/queue`.
pub async fn queue(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    Query(q): Query<NoticeQuery>,
) -> Result<Response, PageError> {
    let notice = match q.notice.as_str() {
        "empty" => Some("Nothing left to annotate in this project for you. Well done."),
        "skipped" => Some("Flagged and skipped: the episode waits for a lead, with your reason."),
        _ => None,
    };
    queue_page(&state, &user, id, notice).await
}

/// `POST /projects/{id}/next`: the next assignment, then its annotate page.
pub async fn next(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
) -> Result<Response, PageError> {
    match crate::workflow::next::next(&state, &user, id).await?.assignment {
        Some(a) => Ok(see_other(&format!("/annotate/{}", a.id))),
        None => Ok(see_other(&format!("/projects/{id}/queue?notice=empty"))),
    }
}

#[derive(Template)]
#[template(path = "annotate.html")]
struct AnnotatePage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    assignment_id: i64,
    episode_id: i64,
    project_id: i64,
    source: String,
    batch: String,
    /// The recording's own task text, offered as the instruction.
    task: Option<String>,
}

/// `GET /annotate/{assignment}`: the annotate page of one of the caller's assignments.
pub async fn annotate(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
) -> Result<Response, PageError> {
    let (a, e, p) = authz::assignment(&state, &user, id, AssignmentAction::Work).await?;
    let page = AnnotatePage {
        nav: Nav::of(&user),
        section: "projects",
        version: VERSION,
        assignment_id: a.id,
        episode_id: e.episode.id,
        project_id: p.id,
        source: e.episode.source_name.clone(),
        batch: e.episode.batch.clone(),
        task: e.episode.task.clone().filter(|t| !t.trim().is_empty()),
    };
    Ok(render(StatusCode::OK, &page))
}
