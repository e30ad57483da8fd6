//! The project list and the project page.

use super::{Nav, VERSION, is_lead, render, see_other};
use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::robot_limits;
use crate::domain::{Member, Project, TaskType};
use crate::error::Error;
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::json::ApiForm;
use crate::http::pages::PageError;
use crate::state::AppState;
use askama::Template;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;

/// A project as the list shows it.
struct ProjectView {
    id: i64,
    name: String,
    task_label: &'static str,
    created: String,
}

#[derive(Template)]
#[template(path = "projects.html")]
struct ProjectsPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    projects: Vec<ProjectView>,
    can_create: bool,
    task_types: [TaskType; 6],
    form_name: String,
    error: Option<String>,
}

async fn projects_page(
    state: &AppState,
    user: &CurrentUser,
    status: StatusCode,
    error: Option<Error>,
    form_name: String,
) -> Result<Response, PageError> {
    let projects = state.store.projects_visible_to(&user.user).await?;
    let projects = projects
        .into_iter()
        .map(|p| ProjectView {
            id: p.id,
            name: p.name,
            task_label: p.task_type.label(),
            created: super::fmt_ms(p.created_ms),
        })
        .collect();
    let page = ProjectsPage {
        nav: Nav::of(user),
        section: "projects",
        version: VERSION,
        projects,
        can_create: is_lead(user),
        task_types: TaskType::ALL,
        form_name,
        error: error.map(|e| e.public_message()),
    };
    Ok(render(status, &page))
}

/// `GET /projects`.
pub async fn list(State(state): State<AppState>, PageUser(user): PageUser) -> Result<Response, PageError> {
    projects_page(&state, &user, StatusCode::OK, None, String::new()).await
}

/// The new-project form.
#[derive(Deserialize)]
pub struct NewProjectForm {
    name: String,
    task_type: String,
}

/// `POST /projects`.
pub async fn create(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    ApiForm(f): ApiForm<NewProjectForm>,
) -> Result<Response, PageError> {
    match crate::workflow::projects::create_project(&state, &user, &f.name, &f.task_type).await {
        Ok(p) => Ok(see_other(&format!("/projects/{}", p.id))),
        Err(e @ (Error::Invalid { .. } | Error::Conflict(_) | Error::Forbidden(_))) => {
            let (status, _) = e.status_and_code();
            projects_page(&state, &user, status, Some(e), f.name).await
        }
        Err(e) => Err(e.into()),
    }
}

/// An episode row on the project page.
struct EpisodeRow {
    id: i64,
    batch: String,
    source_name: String,
    format: String,
    frame_count: i64,
    length: String,
    task: String,
}

#[derive(Template)]
#[template(path = "project.html")]
struct ProjectPage {
    batches: Vec<crate::domain::Batch>,
    episodes: Vec<EpisodeRow>,
    episode_total: i64,
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project: Project,
    members: Vec<Member>,
    can_manage: bool,
    can_review: bool,
    /// Leads: the active accounts not yet members, for the add-member picker.
    candidates: Vec<String>,
    error: Option<String>,
    /// The joint limits per robot as the form's lines (`robot joint lower upper`).
    limits_text: String,
}

async fn project_page(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    status: StatusCode,
    error: Option<Error>,
    limits_typed: Option<String>,
) -> Result<Response, PageError> {
    let project = authz::project(state, user, id, ProjectAction::View).await?;
    let limits_text = match limits_typed {
        Some(text) => text,
        None => robot_limits::to_lines(&state.store.robot_limits(id).await?),
    };
    let members = state.store.members(id).await?;
    let batches = state.store.batches(id).await?;
    let crate::db::EpisodeList { episodes: list, total: episode_total } =
        state.store.list_episodes(id, None, 100, 0).await?;
    let episodes = list
        .into_iter()
        .map(|e| EpisodeRow {
            id: e.id,
            batch: e.batch,
            source_name: e.source_name,
            format: e.format,
            frame_count: e.frame_count,
            length: format!("{:.1} s", e.duration_ns as f64 / 1e9),
            task: e.task.unwrap_or_default(),
        })
        .collect();
    // The picker lists names only, and only to those who may add members.
    let candidates = if is_lead(user) {
        state
            .store
            .list_users()
            .await?
            .into_iter()
            .filter(|u| !u.disabled && !members.iter().any(|m| m.user_id == u.id))
            .map(|u| u.username)
            .collect()
    } else {
        Vec::new()
    };
    let page = ProjectPage {
        candidates,
        batches,
        episodes,
        episode_total,
        nav: Nav::of(user),
        section: "projects",
        version: VERSION,
        project,
        members,
        can_manage: is_lead(user),
        can_review: user.user.role >= crate::domain::Role::Reviewer,
        error: error.map(|e| e.public_message()),
        limits_text,
    };
    Ok(render(status, &page))
}

/// `GET /projects/{id}`.
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
) -> Result<Response, PageError> {
    project_page(&state, &user, id, StatusCode::OK, None, None).await
}

/// The add-member form.
#[derive(Deserialize)]
pub struct MemberForm {
    username: String,
}

/// `POST /projects/{id}/members`.
pub async fn add_member(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    ApiForm(f): ApiForm<MemberForm>,
) -> Result<Response, PageError> {
    match crate::workflow::projects::add_member(&state, &user, id, &f.username).await {
        Ok(_) => Ok(see_other(&format!("/projects/{id}"))),
        Err(e @ Error::Invalid { .. }) => {
            project_page(&state, &user, id, StatusCode::UNPROCESSABLE_ENTITY, Some(e), None).await
        }
        Err(e) => Err(e.into()),
    }
}

/// `POST /projects/{id}/members/{user_id}/remove`.
pub async fn remove_member(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    Path((id, member)): Path<(i64, i64)>,
) -> Result<Response, PageError> {
    crate::workflow::projects::remove_member(&state, &user, id, member).await?;
    Ok(see_other(&format!("/projects/{id}")))
}

/// The joint-limits form.
#[derive(Deserialize)]
pub struct LimitsForm {
    limits: String,
}

/// `POST /projects/{id}/robot-limits`: replaces the project's joint limits per robot with the
/// form's lines; a bad line is shown on the page with the text as typed.
pub async fn save_limits(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    ApiForm(f): ApiForm<LimitsForm>,
) -> Result<Response, PageError> {
    let saved = match robot_limits::parse_lines(&f.limits) {
        Ok(robots) => {
            let set = crate::workflow::timing::RobotLimitSet { robots };
            crate::workflow::timing::save_robot_limits(&state, &user, id, &set).await.map(|_| ())
        }
        Err(e) => Err(e.into()),
    };
    match saved {
        Ok(()) => Ok(see_other(&format!("/projects/{id}#robot-limits"))),
        Err(e @ Error::Invalid { .. }) => {
            project_page(&state, &user, id, StatusCode::UNPROCESSABLE_ENTITY, Some(e), Some(f.limits)).await
        }
        Err(e) => Err(e.into()),
    }
}
