//! Running an export: episodes streamed one at a time through the format writer (blocking
//! work on tokio's blocking pool), the manifest, and the folder's life cycle. Everything is
//! written under a staging name beside the final folder and renamed into place only when
//! complete; any failure (a full disk, a killed encoder, a bug) removes the staging folder and
//! returns the reason, so nothing half-written is ever visible. A server start fails the jobs a
//! dead process left running and removes their folders ([`recover`]).

use super::batches;
use super::episode::{ExportContext, ExportEpisode};
use super::manifest::{self, Excluded, Manifest, ProjectRef, ProtocolVersions};
use super::writer::FormatWriter;
use crate::domain::EpisodeDetail;
use crate::media::EpisodeMedia;
use crate::state::AppState;
use crate::workflow::export::Plan;
use std::collections::{BTreeSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where progress goes: the export's row, a terminal progress bar, or nowhere.
pub trait Progress: Send {
    /// `done` of `total` episodes written.
    fn report(&mut self, done: u64, total: u64) -> impl Future<Output = ()> + Send;
}

/// No progress reporting.
pub struct Quiet;

impl Progress for Quiet {
    async fn report(&mut self, _: u64, _: u64) {}
}

/// Progress into an export's row, at most every 250 ms.
pub struct RowProgress {
    state: AppState,
    id: i64,
    last: std::time::Instant,
}

impl Progress for RowProgress {
    async fn report(&mut self, done: u64, total: u64) {
        if done < total && self.last.elapsed() < std::time::Duration::from_millis(250) {
            return;
        }
        self.last = std::time::Instant::now();
        let (d, t) = (i64::try_from(done).unwrap_or(i64::MAX), i64::try_from(total).unwrap_or(i64::MAX));
        if let Err(e) = self.state.store.export_progress(self.id, d, t).await {
            tracing::warn!(export = self.id, error = %e, "export progress not recorded");
        }
    }
}

/// `<data-dir>/exports`.
pub fn exports_root(data_dir: &Path) -> PathBuf {
    data_dir.join("exports")
}

/// The folder of export `id`.
pub fn folder(data_dir: &Path, id: i64) -> PathBuf {
    exports_root(data_dir).join(id.to_string())
}

/// The staging name of a final folder (a hidden sibling).
fn staging_of(dest: &Path) -> PathBuf {
    let name = dest.file_name().map_or_else(|| "export".into(), |n| n.to_string_lossy().into_owned());
    dest.with_file_name(format!(".{name}.partial"))
}

fn writer_for(plan: &Plan, dir: &Path) -> Result<Box<dyn FormatWriter>, String> {
    Ok(match plan.options.format.as_str() {
        "jsonl" => Box::new(super::jsonl::JsonlWriter::create(dir).map_err(|e| e.to_string())?),
        "hdf5" => Box::new(super::hdf5::AlohaWriter::create(dir).map_err(|e| e.to_string())?),
        "lerobot" => {
            let images = if plan.options.images == "inline" {
                super::lerobot::Images::Inline
            } else {
                super::lerobot::Images::Video
            };
            let opts = super::lerobot::LeRobotOptions { images, encoder: Default::default() };
            Box::new(super::lerobot::LeRobotWriter::new(dir, opts))
        }
        other => return Err(format!("format {other:?} has no writer")),
    })
}

/// Whether the format reads media (JSONL does not: its episodes are read without cameras and
/// streams, and their media opens nothing).
fn reads_media(plan: &Plan) -> bool {
    plan.options.format != "jsonl"
}

/// The media adapter: every media read of the pipeline is here.
fn media_for(state: &AppState, plan: &Plan, d: &Arc<EpisodeDetail>) -> Result<Arc<EpisodeMedia>, String> {
    let failed = |e: std::io::Error| format!("episode {}: media: {e}", d.episode.id);
    if !reads_media(plan) {
        return EpisodeMedia::open(&state.media.local().dir(&d.media_key), d.clone()).map(Arc::new).map_err(failed);
    }
    state.media.open(d.clone()).map(Arc::new).map_err(failed)
}

/// Writes the plan's dataset into `dest` (which must not exist) through a staging sibling;
/// returns the manifest. On failure nothing is left at `dest` or at the staging name.
pub async fn run_into(
    state: &AppState,
    plan: &Plan,
    dest: &Path,
    export_id: i64,
    who: &str,
    progress: &mut impl Progress,
) -> Result<Manifest, String> {
    if dest.exists() {
        return Err(format!("{} already exists", dest.display()));
    }
    let staging = staging_of(dest);
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).map_err(|e| format!("{}: {e}", staging.display()))?;
    let result = write(state, plan, &staging, export_id, who, progress).await;
    let result = result.and_then(|m| {
        std::fs::rename(&staging, dest).map_err(|e| format!("renaming into {}: {e}", dest.display()))?;
        if let Some(parent) = dest.parent()
            && let Ok(f) = std::fs::File::open(parent)
        {
            let _ = f.sync_all();
        }
        Ok(m)
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    result
}

async fn write(
    state: &AppState,
    plan: &Plan,
    dir: &Path,
    export_id: i64,
    who: &str,
    progress: &mut impl Progress,
) -> Result<Manifest, String> {
    let started = state.clock.now_ms();
    let ctx = ExportContext {
        phase_names: plan.protocol.phases.clone(),
        arms: if plan.protocol.bimanual { vec!["left".into(), "right".into()] } else { Vec::new() },
    };
    let mut writer = writer_for(plan, dir)?;
    let total: u64 = plan.batches.iter().filter(|b| b.included).map(|b| u64::try_from(b.episodes).unwrap_or(0)).sum();
    let (mut included, mut excluded, mut versions) = (Vec::new(), Vec::new(), BTreeSet::new());
    let mut seen = 0u64;
    let shared = Arc::new(plan.clone());
    let media = reads_media(plan);
    // Batches k + 1 … k + AHEAD are read and decided (by the database's threads, a worker and
    // the blocking pool) while batch k is written: see `batches`.
    let mut todo = plan.batches.iter().filter(|b| b.included).cloned();
    let mut ahead: VecDeque<_> = VecDeque::with_capacity(batches::AHEAD);
    ahead.extend(todo.by_ref().take(batches::AHEAD).map(|b| batches::start(state.clone(), shared.clone(), b, media)));
    for b in &plan.batches {
        if !b.included {
            let reason = if b.readiness.state == "halted" { "batch_halted" } else { "batch_not_ready" };
            for id in state.store.batch_episode_ids(b.id).await.map_err(|e| e.to_string())? {
                excluded.push(Excluded {
                    episode_id: id,
                    batch: b.name.clone(),
                    reason,
                    detail: b.readiness.reasons.join("; "),
                });
            }
            continue;
        }
        let next = ahead.pop_front().ok_or("export: a batch was not read")?;
        let mut part = next.await.map_err(|e| format!("batch {}: reader task: {e}", b.name))??;
        ahead.extend(todo.next().map(|b| batches::start(state.clone(), shared.clone(), b, media)));
        part.number_from(included.len());
        seen += part.decided();
        let episodes = std::mem::take(&mut part.episodes);
        if media {
            // One episode per blocking call, each episode's media opened just before it.
            let base = seen - part.decided();
            for (k, ep) in episodes.into_iter().enumerate() {
                let ep = ep.open(|d| media_for(state, plan, d))?;
                writer = write_episodes(writer, &ctx, vec![ep]).await?;
                progress.report(base + k as u64 + 1, total).await;
            }
        } else {
            // The whole batch in one blocking call (50 000 thread hops cost a second).
            let (c, st, p) = (ctx.clone(), state.clone(), shared.clone());
            let (w, written) = tokio::task::spawn_blocking(move || {
                let written = episodes.into_iter().try_for_each(|ep| {
                    let ep = ep.open(|d| media_for(&st, &p, d))?;
                    writer.episode(&c, &ep).map_err(|e| e.to_string())
                });
                (writer, written)
            })
            .await
            .map_err(|e| format!("writer task: {e}"))?;
            writer = w;
            written?;
        }
        included.extend(part.included);
        excluded.extend(part.excluded);
        versions.extend(part.versions);
        progress.report(seen, total).await;
    }
    if included.is_empty() {
        let mut by: std::collections::BTreeMap<&str, usize> = Default::default();
        excluded.iter().for_each(|e| *by.entry(e.reason).or_default() += 1);
        let why: Vec<String> = by.iter().map(|(k, n)| format!("{n} {k}")).collect();
        return Err(format!("nothing to export: every episode is excluded ({})", why.join(", ")));
    }
    let d = dir.to_path_buf();
    let files = tokio::task::spawn_blocking(move || {
        let files = writer.finish(&ctx).map_err(|e| e.to_string())?;
        manifest::file_entries(&d, &files).map_err(|e| e.to_string())
    })
    .await
    .map_err(|e| format!("writer task: {e}"))??;
    let m = Manifest {
        export_id,
        cairn_version: env!("CARGO_PKG_VERSION"),
        created_by: who.to_owned(),
        created_ms: started,
        project: ProjectRef { id: plan.project.id, name: plan.project.name.clone() },
        options: plan.options.clone(),
        includes_unready: plan.batches.iter().any(|b| b.included && !b.readiness.ready()),
        protocol: ProtocolVersions { current: plan.protocol_version, labels: versions.into_iter().collect() },
        batches: plan.batches.clone(),
        episodes: included,
        excluded,
        files,
    };
    let path = dir.join("manifest.json");
    let body = serde_json::to_vec_pretty(&m).map_err(|e| e.to_string())?;
    std::fs::write(&path, body).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(m)
}

/// Hands episodes to the writer on the blocking pool; returns the writer.
async fn write_episodes(
    mut writer: Box<dyn FormatWriter>,
    ctx: &ExportContext,
    episodes: Vec<ExportEpisode>,
) -> Result<Box<dyn FormatWriter>, String> {
    if episodes.is_empty() {
        return Ok(writer);
    }
    let c = ctx.clone();
    let (w, r) = tokio::task::spawn_blocking(move || {
        let r = episodes.iter().try_for_each(|ep| writer.episode(&c, ep));
        (writer, r)
    })
    .await
    .map_err(|e| format!("writer task: {e}"))?;
    r.map_err(|e| e.to_string())?;
    Ok(w)
}

/// Starts a server-side export job for a planned export recorded as row `id`.
pub fn spawn(state: AppState, plan: Plan, id: i64, who: String) {
    tokio::spawn(async move {
        let dest = folder(&state.config.data_dir, id);
        let mut progress = RowProgress { state: state.clone(), id, last: std::time::Instant::now() };
        let result = run_into(&state, &plan, &dest, id, &who, &mut progress).await;
        let now = state.clock.now_ms();
        let stored = match result {
            Ok(m) => {
                let mut by: std::collections::BTreeMap<&str, usize> = Default::default();
                m.excluded.iter().for_each(|e| *by.entry(e.reason).or_default() += 1);
                let bytes: u64 = m.files.iter().map(|f| f.bytes).sum();
                let excluded = serde_json::to_string(&by).unwrap_or_else(|_| "{}".into());
                let ids: Vec<i64> = m.episodes.iter().map(|e| e.episode_id).collect();
                state.store.finish_export(id, &ids, &excluded, i64::try_from(bytes).unwrap_or(i64::MAX), now).await
            }
            Err(reason) => {
                tracing::warn!(export = id, %reason, "export failed");
                state.store.fail_export(id, &reason, now).await
            }
        };
        if let Err(e) = stored {
            tracing::error!(export = id, error = %e, "export state not recorded; removing its folder");
            let _ = std::fs::remove_dir_all(&dest);
        }
    });
}

/// At start-up: fails exports a previous process left running, removes their folders and any
/// staging leftovers. Returns how many jobs it failed.
pub async fn recover(state: &AppState) -> Result<usize, String> {
    let root = exports_root(&state.config.data_dir);
    std::fs::create_dir_all(&root).map_err(|e| format!("{}: {e}", root.display()))?;
    let ids = state
        .store
        .fail_running_exports("interrupted: the server restarted while it ran", state.clock.now_ms())
        .await
        .map_err(|e| e.to_string())?;
    for id in &ids {
        let _ = std::fs::remove_dir_all(folder(&state.config.data_dir, *id));
    }
    for e in std::fs::read_dir(&root).map_err(|e| e.to_string())?.flatten() {
        if e.file_name().to_string_lossy().ends_with(".partial") {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
    Ok(ids.len())
}
