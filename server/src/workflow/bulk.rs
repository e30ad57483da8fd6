//! A lead's bulk actions on selected episodes (`POST /api/v1/projects/{id}/bulk`, the batch
//! review page): accept their pre-labels as tier 1 (`approve`), send them to tier 2, exclude
//! them with a reason (handed to nobody, never exported) or include them again. Every action
//! is validated whole before anything changes and recorded in the audit log.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::BulkItem;
use crate::domain::status::AuditAction;
use crate::domain::text::EXCLUDE_REASON;
use crate::error::{Error, Result};
use crate::state::AppState;
use crate::workflow::audit;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The most episodes one bulk action takes.
pub const MAX_EPISODES: usize = 1000;

/// What a bulk action does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum BulkAction {
    /// Accept each episode on its most confident pre-label (tier 1): nobody annotates it.
    Approve,
    /// The protocol's full overlap of annotators, whatever tier 1 decided.
    SendToTier2,
    /// Out of assignments and exports, with a reason.
    Exclude,
    /// Lift an exclusion, a lead's or an episode check's (the override is recorded).
    Include,
}

impl BulkAction {
    fn audit(self) -> AuditAction {
        match self {
            BulkAction::Approve => AuditAction::EpisodesApproved,
            BulkAction::SendToTier2 => AuditAction::EpisodesSentToTier2,
            BulkAction::Exclude => AuditAction::EpisodesExcluded,
            BulkAction::Include => AuditAction::EpisodesIncluded,
        }
    }

    /// In words, for the page's notice ("accepted on their pre-labels").
    pub fn done_words(self) -> &'static str {
        match self {
            BulkAction::Approve => "accepted on their pre-labels",
            BulkAction::SendToTier2 => "sent to tier 2",
            BulkAction::Exclude => "excluded",
            BulkAction::Include => "included again",
        }
    }
}

/// What a bulk action did, episode by episode.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct BulkReport {
    pub action: BulkAction,
    /// Episodes it changed.
    pub changed: usize,
    /// Per episode, in the order asked.
    pub items: Vec<BulkItem>,
}

/// Applies `action` to `episode_ids` of the project (leads, admins). 422 naming the value for
/// an empty or oversized list, an id outside the project, or an exclusion without a reason;
/// nothing changes then.
pub async fn apply(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    action: BulkAction,
    episode_ids: &[i64],
    reason: Option<&str>,
) -> Result<BulkReport> {
    let project = authz::project(state, user, project_id, ProjectAction::Triage).await?;
    let mut ids = episode_ids.to_vec();
    ids.sort_unstable();
    ids.dedup();
    if ids.is_empty() || ids.len() > MAX_EPISODES {
        return Err(Error::invalid("episode_ids", format!("choose 1 to {MAX_EPISODES} episodes")));
    }
    let foreign = state.store.foreign_episodes(project.id, &ids).await?;
    if !foreign.is_empty() {
        let list: Vec<String> = foreign.iter().map(i64::to_string).collect();
        return Err(Error::invalid("episode_ids", format!("not episodes of this project: {}", list.join(", "))));
    }
    let now = state.clock.now_ms();
    let reason = match action {
        BulkAction::Exclude => Some(EXCLUDE_REASON.check(reason.unwrap_or(""))?),
        _ => None,
    };
    let items = match action {
        BulkAction::Approve | BulkAction::SendToTier2 => {
            let version = state.store.current_protocol(project.id, project.task_type, now).await?.version;
            state.store.route_episodes(project.id, &ids, action == BulkAction::Approve, version, now).await?
        }
        BulkAction::Exclude => {
            state.store.exclude_episodes(project.id, &ids, reason.unwrap_or_default(), user.user.id, now).await?
        }
        BulkAction::Include => state.store.include_episodes(project.id, &ids, user.user.id, now).await?,
    };
    let changed: Vec<i64> = items.iter().filter(|i| i.changed).map(|i| i.episode_id).collect();
    tracing::info!(project = project.id, ?action, changed = changed.len(), asked = ids.len(), by = %user.user.username, "bulk action");
    let detail =
        serde_json::json!({ "episode_ids": changed, "unchanged": ids.len() - changed.len(), "reason": reason });
    let subject = format!("{} episode(s) {}", changed.len(), action.done_words());
    audit::record(state, &audit::by(user), action.audit(), Some(project.id), &subject, detail).await?;
    Ok(BulkReport { action, changed: changed.len(), items })
}
