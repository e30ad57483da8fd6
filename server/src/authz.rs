//! Authorization, decided in one place: project → membership → role.
//!
//! Every handler that touches a project-scoped resource calls [`project`] with the action it
//! is about to perform; nothing else decides access. The rules:
//!
//! 1. The project must exist, and the user must be a member of it (an admin is a member of
//!    every project). Otherwise the answer is **404**, the same as for a project that does not
//!    exist, so an outsider cannot even learn which projects exist.
//! 2. The user's role must be at least the action's minimum role. Otherwise **403**: a member
//!    already knows the project exists.
//!
//! Actions that are not project-scoped (creating a project) go through [`global`].

use crate::auth::CurrentUser;
use crate::domain::{Project, Role};
use crate::error::{Error, OrNotFound};
use crate::state::AppState;
use std::sync::Arc;

/// What a request wants to do to a project.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProjectAction {
    /// Read the project, its members and its episodes.
    View,
    /// Add or remove members.
    ManageMembers,
    /// Ingest episodes (upload, import from a server folder).
    Ingest,
    /// Read agreement and quality figures (aggregates over annotators).
    ViewAgreement,
    /// Attach an edge-case note to a protocol version.
    NoteProtocol,
    /// Work the reconciliation queue: see both annotators' labels, decide the final record.
    Reconcile,
    /// Save a new protocol version.
    ManageProtocol,
    /// Export training datasets, list and download exports (issue 10).
    Export,
    /// See the episodes annotators flagged and skipped, and return them to the pool.
    Triage,
    /// Read an episode's pre-labels (imported and the built-in detectors'): not annotators,
    /// so that tier-2 annotation stays blind to the automation.
    ViewPrelabels,
    /// Apply a clock offset to an episode's camera or stream (issue 11: a lead's recorded
    /// choice that changes the alignment every reader sees).
    AlignClocks,
}

impl ProjectAction {
    /// The lowest role allowed to perform the action.
    pub fn min_role(self) -> Role {
        match self {
            ProjectAction::View => Role::Annotator,
            ProjectAction::ViewAgreement
            | ProjectAction::NoteProtocol
            | ProjectAction::Reconcile
            | ProjectAction::ViewPrelabels => Role::Reviewer,
            ProjectAction::ManageMembers
            | ProjectAction::Ingest
            | ProjectAction::ManageProtocol
            | ProjectAction::Export
            | ProjectAction::Triage
            | ProjectAction::AlignClocks => Role::Lead,
        }
    }
}

/// Actions that do not belong to one project.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GlobalAction {
    /// Create a new project.
    CreateProject,
    /// Read the audit log.
    ReadAudit,
    /// Create users, change their roles, disable them, reset their passwords.
    ManageUsers,
}

impl GlobalAction {
    /// The lowest role allowed to perform the action.
    pub fn min_role(self) -> Role {
        match self {
            GlobalAction::CreateProject => Role::Lead,
            GlobalAction::ReadAudit | GlobalAction::ManageUsers => Role::Admin,
        }
    }
}

/// Loads project `id` for `user` if they may perform `action` on it.
pub async fn project(state: &AppState, user: &CurrentUser, id: i64, action: ProjectAction) -> Result<Project, Error> {
    Ok(check(state, user, id, action).await?.project.clone())
}

/// The decision of [`project`], on the cached access (no copy of the project).
async fn check(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    action: ProjectAction,
) -> Result<Arc<crate::db::ProjectAccess>, Error> {
    let not_found = || Error::NotFound(format!("project {id} not found"));
    // At most a second old (see `state::Access`): a membership removed by another instance
    // stops working here within that second, one removed here at once.
    let access =
        state.access.project(&state.store, id, user.user.id, state.clock.now_ms()).await.or_not_found(not_found)?;
    let user = &user.user;
    if user.role != Role::Admin && !access.member {
        return Err(not_found());
    }
    if user.role < action.min_role() {
        return Err(Error::Forbidden(format!("{action:?} needs the {} role", action.min_role())));
    }
    Ok(access)
}

/// Whether `user` may also perform `action` on a project that [`project`] already loaded for
/// them (membership is checked there; what is left is the role): for pages that show a form
/// only to those allowed to post it, without another round trip.
pub fn may(user: &CurrentUser, action: ProjectAction) -> bool {
    user.user.role >= action.min_role()
}

/// Loads episode `id` (from the episode cache) for `user` if they may perform `action` on its
/// project. An episode of a project the user is not in is a 404, exactly like a missing one.
pub async fn episode(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    action: ProjectAction,
) -> Result<std::sync::Arc<crate::domain::EpisodeDetail>, Error> {
    let not_found = || Error::NotFound(format!("episode {id} not found"));
    let detail = state.episodes.detail(id).await.or_not_found(not_found)?;
    check(state, user, detail.episode.project_id, action).await.or_not_found(not_found)?;
    Ok(detail)
}

/// What a request wants to do with an assignment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AssignmentAction {
    /// Save drafts, send heartbeats, submit: the assignee only.
    Work,
    /// Read it: the assignee, or a lead of the project (annotators never see each other's).
    View,
}

/// Loads assignment `id` with its episode for `user` if they may perform `action`. Anything
/// else is a 404: an assignment is nobody else's business.
pub async fn assignment(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    action: AssignmentAction,
) -> Result<(crate::db::Assignment, std::sync::Arc<crate::domain::EpisodeDetail>, Project), Error> {
    let not_found = || Error::NotFound(format!("assignment {id} not found"));
    let a = state.store.assignment(id).await.or_not_found(not_found)?;
    let own = a.user_id == user.user.id;
    let allowed = match action {
        AssignmentAction::Work => own,
        AssignmentAction::View => own || user.user.role >= Role::Lead,
    };
    if !allowed {
        return Err(not_found());
    }
    let project = project(state, user, a.project_id, ProjectAction::View).await.or_not_found(not_found)?;
    let episode = state.episode(a.episode_id).await?;
    Ok((a, episode, project))
}

/// Checks that `user` may perform a global `action`.
pub fn global(user: &CurrentUser, action: GlobalAction) -> Result<(), Error> {
    if user.user.role < action.min_role() {
        return Err(Error::Forbidden(format!("{action:?} needs the {} role", action.min_role())));
    }
    Ok(())
}
