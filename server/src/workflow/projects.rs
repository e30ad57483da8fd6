//! Projects and their members: creating a project and managing who belongs to it. Shared by
//! the API, the pages and (through the store) the CLI; each operation checks `authz` itself.

use crate::auth::CurrentUser;
use crate::authz::{self, GlobalAction, ProjectAction};
use crate::domain::status::AuditAction;
use crate::domain::{Member, Project, TaskType, validate_project_name};
use crate::error::{Error, OrNotFound};
use crate::state::AppState;
use crate::workflow::audit;

/// Creates a project owned by `user` (lead or admin).
pub async fn create_project(
    state: &AppState,
    user: &CurrentUser,
    name: &str,
    task_type: &str,
) -> Result<Project, Error> {
    authz::global(user, GlobalAction::CreateProject)?;
    validate_project_name(name)?;
    let task_type: TaskType = task_type.parse().map_err(|m| Error::invalid("task_type", m))?;
    let project = state.store.create_project(name.trim(), task_type, Some(user.user.id), state.clock.now_ms()).await?;
    tracing::info!(project = project.id, by = %user.user.username, "project created");
    let detail = serde_json::json!({"task_type": project.task_type});
    audit::record(
        state,
        &audit::by(user),
        AuditAction::ProjectCreated,
        Some(project.id),
        &format!("project {}", project.name),
        detail,
    )
    .await?;
    Ok(project)
}

/// Adds the user named `username` to a project (lead or admin). Returns the member list.
pub async fn add_member(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    username: &str,
) -> Result<Vec<Member>, Error> {
    authz::project(state, user, project_id, ProjectAction::ManageMembers).await?;
    let member = state
        .store
        .user_by_name(username.trim())
        .await
        .or_not_found(|| Error::invalid("username", format!("no user named {:?}", username.trim())))?;
    if state.store.add_member(project_id, member.id, state.clock.now_ms()).await? {
        let subject = format!("user {}", member.username);
        let detail = serde_json::json!({"user_id": member.id});
        audit::record(state, &audit::by(user), AuditAction::MemberAdded, Some(project_id), &subject, detail).await?;
    }
    Ok(state.store.members(project_id).await?)
}

/// Removes a member from a project (lead or admin).
pub async fn remove_member(state: &AppState, user: &CurrentUser, project_id: i64, member_id: i64) -> Result<(), Error> {
    authz::project(state, user, project_id, ProjectAction::ManageMembers).await?;
    let name = state.store.members(project_id).await?.into_iter().find(|m| m.user_id == member_id).map(|m| m.username);
    state
        .store
        .remove_member(project_id, member_id)
        .await
        .or_not_found(|| Error::NotFound(format!("user {member_id} is not a member of project {project_id}")))?;
    let subject = format!("user {}", name.unwrap_or_else(|| member_id.to_string()));
    let detail = serde_json::json!({"user_id": member_id});
    audit::record(state, &audit::by(user), AuditAction::MemberRemoved, Some(project_id), &subject, detail).await
}
