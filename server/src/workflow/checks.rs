//! Running the episode checks (`domain::checks`) on an episode's media and storing the flags:
//! in the background of every `cairn serve` (a worker that claims episodes without a result at
//! the current check version, so an ingest by the CLI next to a running server is checked by
//! it), and on demand (`cairn check`). After an episode is stored, its batch's outliers are
//! re-judged over every checked episode of the batch (`domain::check_outliers`).

use crate::domain::EpisodeDetail;
use crate::domain::check_outliers;
use crate::domain::checks::{CHECK_VERSION, Flag};
use crate::error::{Error, Result};
use crate::state::AppState;
use std::sync::Arc;
use std::time::Duration;

/// Episodes one claim takes.
const BATCH: i64 = 8;
/// A claim older than this is taken over (its worker died).
const STALE_MS: i64 = 10 * 60_000;
/// How often an idle worker looks for new episodes.
const IDLE: Duration = Duration::from_secs(2);

pub use super::check_media::{Checked, run, run_with};

/// Checks episode `id` under its project's current protocol and stores the result; returns
/// its flags. A failure to read the media is stored as the episode's failed check.
pub async fn check_episode(state: &AppState, id: i64) -> Result<Vec<Flag>> {
    let detail: Arc<EpisodeDetail> = state.episode(id).await?;
    let project = state.store.project(detail.episode.project_id).await?;
    let now = state.clock.now_ms();
    let thresholds = state.store.current_protocol(project.id, project.task_type, now).await?.protocol.checks;
    let robots = state.store.robot_limits(project.id).await?;
    let media = state.episodes.media(&detail).await.map_err(|e| Error::internal_msg("episode media", e));
    let result = match media {
        Ok(m) => tokio::task::spawn_blocking(move || run_with(&m, &thresholds, &robots))
            .await
            .map_err(|e| Error::Internal(e.into()))?
            .map_err(|e| format!("reading the media: {e}")),
        Err(e) => Err(e.public_message()),
    };
    let stored = result.as_ref().map(|c| (c.flags.as_slice(), &c.metrics)).map_err(String::as_str);
    state.store.store_check(id, CHECK_VERSION, stored, state.clock.now_ms()).await?;
    judge_batch(state, detail.episode.batch_id, &thresholds).await?;
    match result {
        Ok(c) => Ok(c.flags),
        Err(why) => Err(Error::Conflict(format!("episode {id}: {why}"))),
    }
}

/// Re-judges the `outlier` findings of a batch over its episodes checked at the current
/// version (none while fewer than the protocol's `outlier_min_batch` are).
pub async fn judge_batch(state: &AppState, batch_id: i64, t: &crate::domain::checks::CheckThresholds) -> Result<()> {
    let episodes = state.store.batch_metrics(batch_id, CHECK_VERSION).await?;
    let flags = check_outliers::outlier_flags(&episodes, t);
    state.store.replace_outliers(batch_id, &flags).await?;
    Ok(())
}

/// One pass of the background worker: claims up to a batch of episodes and checks them.
/// Returns how many it took.
pub async fn work_once(state: &AppState, project: Option<i64>) -> Result<usize> {
    let now = state.clock.now_ms();
    let ids = state.store.claim_checks(CHECK_VERSION, BATCH, now, now - STALE_MS, project).await?;
    for &id in &ids {
        match check_episode(state, id).await {
            Ok(flags) => tracing::info!(episode = id, flags = flags.len(), "episode checked"),
            Err(e) => tracing::warn!(episode = id, error = %e.detail(), "episode check failed"),
        }
    }
    Ok(ids.len())
}

/// The background worker of `cairn serve`: checks new episodes as they arrive, whichever
/// process ingested them.
pub async fn worker(state: AppState) {
    loop {
        match work_once(&state, None).await {
            Ok(0) => tokio::time::sleep(IDLE).await,
            Ok(_) => {}
            Err(e) => {
                tracing::warn!(error = %e.detail(), "episode checks: claiming work failed");
                tokio::time::sleep(IDLE).await;
            }
        }
    }
}
