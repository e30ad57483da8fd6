//! Running the episode checks (`domain::checks`) on an episode's media and storing the flags:
//! in the background of every `cairn serve` (a worker that claims episodes without a result at
//! the current check version, so an ingest by the CLI next to a running server is checked by
//! it), and on demand (`cairn check`).

use crate::domain::EpisodeDetail;
use crate::domain::check_signals::Samples;
use crate::domain::checks::{self, CHECK_VERSION, CheckThresholds, Flag, ToFrame};
use crate::error::{Error, Result};
use crate::media::EpisodeMedia;
use crate::state::AppState;
use std::sync::Arc;
use std::time::Duration;

/// Episodes one claim takes.
const BATCH: i64 = 8;
/// A claim older than this is taken over (its worker died).
const STALE_MS: i64 = 10 * 60_000;
/// How often an idle worker looks for new episodes.
const IDLE: Duration = Duration::from_secs(2);

/// Every check on one episode's media (blocking: reads frame packs and stream files).
pub fn run(media: &EpisodeMedia, t: &CheckThresholds) -> std::io::Result<Vec<Flag>> {
    let e = media.detail().clone();
    let reference: Vec<i64> = e
        .cameras
        .iter()
        .position(|c| c.name == e.episode.reference_camera)
        .map(|c| media.frame_times(c).to_vec())
        .unwrap_or_default();
    let mut out = Vec::new();
    for (c, cam) in e.cameras.iter().enumerate() {
        let times = media.frame_times(c);
        out.extend(checks::dropped_frames(&cam.name, times, &reference, t));
        out.extend(checks::frozen_frames(&cam.name, &same_as_previous(media, c)?, &ref_frames(times, &reference), t));
    }
    for (s, stream) in e.streams.iter().enumerate() {
        if !(stream.kind.starts_with("joint_position") || stream.kind == "wrench") {
            continue;
        }
        let n = media.sample_count(s);
        let times = media.sample_times(s, 0, n)?;
        let values: Vec<Vec<f64>> = (0..n).map(|i| media.sample_values(s, i)).collect::<std::io::Result<_>>()?;
        let samples = Samples { name: &stream.name, channels: &stream.channel_names, times: &times, values: &values };
        if let (Some(lo), Some(hi)) = (&stream.lower, &stream.upper) {
            out.extend(checks::joint_limit_flags(&samples, lo, hi, &reference, t));
        }
        if stream.kind == "wrench" {
            out.extend(checks::ft_flags(&samples, &reference, t));
        }
    }
    out.sort_by_key(|f| (f.start_frame, f.end_frame));
    Ok(out)
}

/// Per camera frame, whether it is byte-identical to the one before (read in runs of 64).
fn same_as_previous(media: &EpisodeMedia, c: usize) -> std::io::Result<Vec<bool>> {
    let n = media.frame_count(c);
    let mut out = Vec::with_capacity(n);
    let mut last: Option<bytes::Bytes> = None;
    let mut start = 0;
    while start < n {
        for f in media.frames(c, start, 64.min(n - start))? {
            out.push(last.as_ref().is_some_and(|l| *l == f));
            last = Some(f);
        }
        start += 64;
    }
    Ok(out)
}

fn ref_frames(times: &[i64], reference: &[i64]) -> Vec<i64> {
    times.iter().map(|&t| reference.frame_at(t)).collect()
}

/// Checks episode `id` under its project's current protocol and stores the result; returns
/// its flags. A failure to read the media is stored as the episode's failed check.
pub async fn check_episode(state: &AppState, id: i64) -> Result<Vec<Flag>> {
    let detail: Arc<EpisodeDetail> = state.episode(id).await?;
    let project = state.store.project(detail.episode.project_id).await?;
    let now = state.clock.now_ms();
    let thresholds = state.store.current_protocol(project.id, project.task_type, now).await?.protocol.checks;
    let media = state.episodes.media(&detail).await.map_err(|e| Error::internal_msg("episode media", e));
    let result = match media {
        Ok(m) => tokio::task::spawn_blocking(move || run(&m, &thresholds))
            .await
            .map_err(|e| Error::Internal(e.into()))?
            .map_err(|e| format!("reading the media: {e}")),
        Err(e) => Err(e.public_message()),
    };
    let stored = result.as_ref().map(Vec::as_slice).map_err(String::as_str);
    state.store.store_check(id, CHECK_VERSION, stored, state.clock.now_ms()).await?;
    match result {
        Ok(flags) => Ok(flags),
        Err(why) => Err(Error::Conflict(format!("episode {id}: {why}"))),
    }
}

/// One pass of the background worker: claims up to a batch of episodes and checks them.
/// Returns how many it took.
pub async fn work_once(state: &AppState, project: Option<i64>) -> Result<usize> {
    let now = state.clock.now_ms();
    let ids = state.store.claim_checks(CHECK_VERSION, BATCH, now, now - STALE_MS, project).await?;
    for &id in &ids {
        match check_episode(state, id).await {
            Ok(flags) => tracing::info!(episode = id, flags = flags.len(), "episode checked"),
            Err(e) => tracing::warn!(episode = id, error = %e, "episode check failed"),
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
                tracing::warn!(error = %e, "episode checks: claiming work failed");
                tokio::time::sleep(IDLE).await;
            }
        }
    }
}
