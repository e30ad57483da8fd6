//! Handing out work: the caller's next assignment in a project, for the API and the queue page.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::{Assignment, CurrentProtocol};
use crate::domain::Project;
use crate::error::Result;
use crate::state::AppState;

/// What [`next`] hands out, with what it was decided under.
pub struct Next {
    /// The project (the caller may view it).
    pub project: Project,
    /// Its current protocol, as the pick read it (overlap, queue order).
    pub protocol: CurrentProtocol,
    /// The assignment; `None` when there is nothing for the caller.
    pub assignment: Option<Assignment>,
}

/// The caller's next assignment in the project: the one in progress, else a new one on an
/// episode they have not annotated (tier-2 overlap, halted batches and tier-1 routes applied
/// by the store), the least confident first when the protocol orders the queue by
/// uncertainty.
pub async fn next(state: &AppState, user: &CurrentUser, project_id: i64) -> Result<Next> {
    let project = authz::project(state, user, project_id, ProjectAction::View).await?;
    let now = state.clock.now_ms();
    let protocol = state.store.current_protocol(project_id, project.task_type, now).await?;
    let by_uncertainty = protocol.protocol.queue.by_uncertainty;
    let a = state
        .store
        .next_assignment_ordered(project_id, user.user.id, protocol.protocol.overlap, by_uncertainty, now)
        .await?;
    if let Some(a) = a.as_ref().filter(|a| a.created_ms == now) {
        // A new assignment: frames this user fetched of the episode before it do not count
        // for its view coverage.
        state.deliveries.forget(user.user.id, a.episode_id);
    }
    Ok(Next { project, protocol, assignment: a })
}
