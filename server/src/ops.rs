//! Operations shared by the JSON API and the pages: each checks authorization, validates its
//! input and calls the store, so the two front ends cannot drift apart in what they allow.

use crate::auth::{AuthMethod, CurrentUser, password, secret};
use crate::authz::{self, GlobalAction, ProjectAction};
use crate::domain::{ApiToken, Member, Project, TaskType, validate_password, validate_project_name};
use crate::error::{Error, OrNotFound};
use crate::state::AppState;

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
    state.store.add_member(project_id, member.id, state.clock.now_ms()).await?;
    Ok(state.store.members(project_id).await?)
}

/// Removes a member from a project (lead or admin).
pub async fn remove_member(state: &AppState, user: &CurrentUser, project_id: i64, member_id: i64) -> Result<(), Error> {
    authz::project(state, user, project_id, ProjectAction::ManageMembers).await?;
    state
        .store
        .remove_member(project_id, member_id)
        .await
        .or_not_found(|| Error::NotFound(format!("user {member_id} is not a member of project {project_id}")))
}

/// Changes the user's own password after checking the current one. Every other session of the
/// user ends; the one making the change stays.
pub async fn change_password(state: &AppState, user: &CurrentUser, current: &str, new: &str) -> Result<(), Error> {
    let stored = state.store.password_hash(user.user.id).await?;
    if !password::verify(current.to_owned(), Some(stored)).await {
        return Err(Error::invalid("current_password", "is not your current password"));
    }
    validate_password(new).map_err(|e| Error::invalid("new_password", e.message))?;
    let hash = password::hash(new.to_owned()).await?;
    let keep = match &user.method {
        AuthMethod::Session { id_hash } => Some(id_hash.as_str()),
        AuthMethod::Token { .. } => None,
    };
    state.store.set_password_hash(user.user.id, &hash, keep).await?;
    tracing::info!(user = %user.user.username, "password changed");
    Ok(())
}

/// Creates an API token for the user; returns its metadata and the secret (shown once).
pub async fn create_token(state: &AppState, user: &CurrentUser, label: &str) -> Result<(ApiToken, String), Error> {
    let label = label.trim();
    if label.chars().count() > 100 || label.chars().any(char::is_control) {
        return Err(Error::invalid("label", "must be at most 100 characters, without control characters"));
    }
    let token = secret::new_api_token();
    let meta =
        state.store.create_token(user.user.id, &secret::storage_hash(&token), label, state.clock.now_ms()).await?;
    Ok((meta, token))
}

/// Imports automated pre-labels from `source` into a project (leads): each label names its
/// episode by id or source name; the first problem is a 422 naming `labels[i].<field>`, and
/// then nothing is stored.
pub async fn import_prelabels(
    state: &AppState,
    project_id: i64,
    source: &str,
    labels: &[crate::domain::prelabel::Prelabel],
) -> Result<(usize, usize), Error> {
    let source = source.trim();
    if source.is_empty() || source.chars().count() > 100 {
        return Err(Error::invalid("source", "name the automation, 1 to 100 characters"));
    }
    let mut resolved = Vec::new();
    for (i, l) in labels.iter().enumerate() {
        let at = format!("labels[{i}]");
        l.check(&at)?;
        let id = match (l.episode_id, &l.episode) {
            (Some(id), _) => (state.store.episode_project(id).await.ok() == Some(project_id)).then_some(id),
            (None, Some(name)) => state.store.episode_by_source(project_id, name.trim()).await?,
            (None, None) => None,
        };
        let Some(id) = id else {
            return Err(Error::invalid(format!("{at}.episode"), "no such episode in this project"));
        };
        resolved.push((id, l.success, l.confidence, l.extra().to_string()));
    }
    let rows: Vec<crate::db::NewPrelabel<'_>> = resolved
        .iter()
        .map(|(episode_id, success, confidence, extra)| crate::db::NewPrelabel {
            episode_id: *episode_id,
            success: *success,
            confidence: *confidence,
            extra,
        })
        .collect();
    let stored = state.store.upsert_prelabels(project_id, source, &rows, state.clock.now_ms()).await?;
    let routed = crate::workflow::tier1::route(state, &state.store.project(project_id).await?).await?;
    Ok((stored, routed))
}

/// Saves a new protocol version (leads): validated, stored, then tier 1 routes the episodes a
/// newly enabled tier 1 applies to and every batch is measured against the new thresholds.
/// Returns the version.
pub async fn save_protocol(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    p: &crate::domain::protocol_spec::Protocol,
) -> Result<i64, Error> {
    let project = authz::project(state, user, project_id, ProjectAction::ManageProtocol).await?;
    p.validate()?;
    let v = state.store.save_protocol(project_id, project.task_type, p, user.user.id, state.clock.now_ms()).await?;
    tracing::info!(project = project_id, version = v, by = %user.user.username, "protocol saved");
    crate::workflow::tier1::route(state, &project).await?;
    // New thresholds apply to the batches' agreement at once, not only from the next submit.
    for b in state.store.batches(project_id).await? {
        crate::workflow::holds::check_batch(state, b.id, v, p).await?;
    }
    Ok(v)
}

/// Attaches an edge-case note to a protocol version (reviewers, leads); `None`: the current one.
pub async fn add_protocol_note(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    version: Option<i64>,
    text: &str,
) -> Result<crate::db::ProtocolNote, Error> {
    let project = authz::project(state, user, project_id, ProjectAction::NoteProtocol).await?;
    let text = text.trim();
    if text.is_empty() || text.chars().count() > 4000 {
        return Err(Error::invalid("text", "must be 1 to 4000 characters"));
    }
    let now = state.clock.now_ms();
    let (current, _) = state.store.current_protocol(project_id, project.task_type, now).await?;
    let version = version.unwrap_or(current);
    if !(1..=current).contains(&version) {
        return Err(Error::invalid("version", format!("must be a version of this protocol, 1 to {current}")));
    }
    Ok(state.store.add_protocol_note(project_id, version, text, user.user.id, now).await?)
}
