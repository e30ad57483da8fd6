//! Flag and skip: an annotator who cannot label an episode (a dead camera, the wrong task)
//! releases the assignment with a reason instead of guessing, and the episode waits on the
//! lead's list, handed to nobody, until a lead returns it to the pool.

use crate::auth::CurrentUser;
use crate::authz::{self, AssignmentAction, ProjectAction};
use crate::db::SkippedEpisode;
use crate::domain::text::SKIP_REASON;
use crate::error::{Error, OrNotFound, Result};
use crate::state::AppState;

/// Skips the caller's in-progress assignment `id` with `reason`; returns its project. 409 once
/// it is submitted or skipped.
pub async fn skip(state: &AppState, user: &CurrentUser, id: i64, reason: &str) -> Result<i64> {
    let (a, _, project) = authz::assignment(state, user, id, AssignmentAction::Work).await?;
    let reason = SKIP_REASON.check(reason)?;
    state.store.skip_assignment(a.id, reason, state.clock.now_ms()).await?;
    tracing::info!(assignment = a.id, episode = a.episode_id, by = %user.user.username, "episode flagged and skipped");
    Ok(project.id)
}

/// The project's flagged episodes waiting for a lead (leads, admins).
pub async fn list(state: &AppState, user: &CurrentUser, project_id: i64) -> Result<Vec<SkippedEpisode>> {
    let project = authz::project(state, user, project_id, ProjectAction::Triage).await?;
    Ok(state.store.open_skips(project.id).await?)
}

/// Returns a flagged episode to the pool (leads, admins): `next` hands it out again, to anyone
/// but the annotator who skipped it. 404 when the episode has no open flag in the project.
pub async fn return_to_pool(state: &AppState, user: &CurrentUser, project_id: i64, episode_id: i64) -> Result<()> {
    let project = authz::project(state, user, project_id, ProjectAction::Triage).await?;
    state
        .store
        .return_skipped(project.id, episode_id, user.user.id, state.clock.now_ms())
        .await
        .or_not_found(|| Error::NotFound(format!("episode {episode_id} is not flagged in this project")))?;
    tracing::info!(project = project.id, episode = episode_id, by = %user.user.username, "flagged episode returned");
    Ok(())
}
