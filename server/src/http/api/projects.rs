//! Projects and their members.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::{Member, Project};
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use axum::Json;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The projects the caller can see.
#[utoipa::path(get, path = "/api/v1/projects", tag = "projects",
    responses((status = 200, body = [Project]), (status = 401, body = ErrorBody)))]
pub async fn list(State(state): State<AppState>, user: CurrentUser) -> Result<Json<Vec<Project>>, Error> {
    Ok(Json(state.store.projects_visible_to(&user.user).await?))
}

/// A new project.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewProject {
    /// Unique name, 1–100 characters, not blank, without control characters.
    #[schema(
        max_length = 100,
        pattern = r"^[^\u0000-\u001f\u007f-\u009f]*[^\u0000-\u0020\u007f-\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000][^\u0000-\u001f\u007f-\u009f]*$"
    )]
    pub name: String,
    /// `pick-place`, `assembly`, `insertion`, `drawer`, `cloth` or `bimanual`.
    #[schema(value_type = crate::domain::TaskType)]
    pub task_type: String,
}

/// Creates a project (lead or admin); the creator becomes a member.
#[utoipa::path(post, path = "/api/v1/projects", tag = "projects", request_body = NewProject,
    responses((status = 201, body = Project), (status = 400, body = ErrorBody), (status = 401, body = ErrorBody),
        (status = 403, body = ErrorBody), (status = 409, description = "Name taken", body = ErrorBody),
        (status = 413, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn create(
    State(state): State<AppState>,
    user: CurrentUser,
    ApiJson(req): ApiJson<NewProject>,
) -> Result<(StatusCode, Json<Project>), Error> {
    let project = crate::workflow::projects::create_project(&state, &user, &req.name, &req.task_type).await?;
    Ok((StatusCode::CREATED, Json(project)))
}

/// A project with its members.
#[derive(Serialize, ToSchema)]
pub struct ProjectDetail {
    #[serde(flatten)]
    pub project: Project,
    pub members: Vec<Member>,
}

/// One project (members and admins only; others get 404).
#[utoipa::path(get, path = "/api/v1/projects/{id}", tag = "projects", params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = ProjectDetail), (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn show(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<ProjectDetail>, Error> {
    let project = authz::project(&state, &user, id, ProjectAction::View).await?;
    let members = state.store.members(id).await?;
    Ok(Json(ProjectDetail { project, members }))
}

/// A project's members.
#[utoipa::path(get, path = "/api/v1/projects/{id}/members", tag = "projects", params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = [Member]), (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn members(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<Vec<Member>>, Error> {
    authz::project(&state, &user, id, ProjectAction::View).await?;
    Ok(Json(state.store.members(id).await?))
}

/// A user to add.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewMember {
    /// The user's login name (the user must exist).
    #[schema(min_length = 1, max_length = 64, pattern = r"^[A-Za-z0-9][A-Za-z0-9._-]*$")]
    pub username: String,
}

/// Adds a member (lead or admin); adding an existing member changes nothing.
#[utoipa::path(post, path = "/api/v1/projects/{id}/members", tag = "projects", request_body = NewMember,
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, description = "The member list", body = [Member]), (status = 403, body = ErrorBody),
        (status = 404, body = ErrorBody), (status = 422, description = "No such user", body = ErrorBody)))]
pub async fn add_member(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(req): ApiJson<NewMember>,
) -> Result<Json<Vec<Member>>, Error> {
    Ok(Json(crate::workflow::projects::add_member(&state, &user, id, &req.username).await?))
}

/// Removes a member (lead or admin).
#[utoipa::path(delete, path = "/api/v1/projects/{id}/members/{user_id}", tag = "projects",
    params(("id" = i64, Path, description = "Project id"), ("user_id" = i64, Path, description = "User id")),
    responses((status = 204, description = "Removed"), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn remove_member(
    State(state): State<AppState>,
    user: CurrentUser,
    Path((id, user_id)): Path<(i64, i64)>,
) -> Result<StatusCode, Error> {
    crate::workflow::projects::remove_member(&state, &user, id, user_id).await?;
    Ok(StatusCode::NO_CONTENT)
}
