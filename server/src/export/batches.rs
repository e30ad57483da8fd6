//! The first two stages of an export's pipeline: reading one batch (its episodes and what
//! their labels are decided from) and deciding its final labels. The job ([`super::job`])
//! keeps [`AHEAD`] batches in these stages while it writes the one before them, so reading
//! (the database's thread and a decode on a worker), deciding (the blocking pool) and writing
//! (another blocking thread, and a hashing thread) run at once.
//!
//! Why three stages and not two: for 100 000 annotations in 50 batches (`cairn bench
//! export-jsonl`, 2-core VM), a profile put about a third of the job's CPU in each of reading,
//! deciding and writing; with deciding and writing in one stage, that stage set the pace and
//! one core was idle for much of the job.

use super::episode::{ExportEpisode, FinalLabel, TypeAgreementSummary};
use super::manifest::{Excluded, Included};
use crate::domain::EpisodeDetail;
use crate::media::EpisodeMedia;
use crate::state::AppState;
use crate::workflow::export::{BatchPlan, Plan};
use crate::workflow::export_labels as labels;
use std::collections::{BTreeSet, HashMap};
use std::sync::Arc;
use tokio::task::JoinHandle;

/// Batches read and decided ahead of the one being written. Two keeps both cores busy; more
/// only holds more batches in memory (each is one batch's episode rows and labels).
pub const AHEAD: usize = 2;

/// One included batch as read: its episodes (in id order, the export order within a batch)
/// and what their labels are decided from.
struct BatchRead {
    ids: Vec<i64>,
    details: HashMap<i64, Arc<EpisodeDetail>>,
    labels: labels::BatchLabels,
}

/// A batch decided: the manifest's entries and the episodes to write, numbered from 0 within
/// the batch until [`Part::number_from`] places them in the export.
pub struct Part {
    /// Its episodes that are exported, for the manifest.
    pub included: Vec<Included>,
    /// Its episodes that are not, with the reason.
    pub excluded: Vec<Excluded>,
    /// The protocol versions of its labels.
    pub versions: BTreeSet<i64>,
    /// The episodes to write, in order.
    pub episodes: Vec<Pending>,
}

impl Part {
    /// Numbers the batch's episodes from `start` (the episodes exported before it).
    pub fn number_from(&mut self, start: usize) {
        self.included.iter_mut().for_each(|i| i.index += start);
        self.episodes.iter_mut().for_each(|e| e.index += start);
    }

    /// How many of the batch's episodes were decided (exported or not).
    pub fn decided(&self) -> u64 {
        (self.included.len() + self.excluded.len()) as u64
    }
}

/// An episode to write, before its media is opened (just before it is written).
pub struct Pending {
    index: usize,
    detail: Arc<EpisodeDetail>,
    label: FinalLabel,
    weight: f64,
    batch: String,
    agreement: Arc<[TypeAgreementSummary]>,
}

impl Pending {
    /// The episode with its media opened by `open`.
    pub fn open(
        self,
        open: impl FnOnce(&Arc<EpisodeDetail>) -> Result<Arc<EpisodeMedia>, String>,
    ) -> Result<ExportEpisode, String> {
        let media = open(&self.detail)?;
        Ok(ExportEpisode {
            index: self.index,
            detail: self.detail,
            media,
            label: self.label,
            weight: self.weight,
            batch: self.batch,
            agreement: self.agreement,
        })
    }
}

/// Starts reading and deciding batch `b`: the descriptions and the labels are read on two
/// tasks (so that both decodes can run at once), then decided on the blocking pool.
/// `media` reads each episode's cameras and streams too.
pub fn start(state: AppState, plan: Arc<Plan>, b: BatchPlan, media: bool) -> JoinHandle<Result<Part, String>> {
    tokio::spawn(async move {
        let st = state.clone();
        let batch_id = b.id;
        let episodes = tokio::spawn(async move {
            if media {
                st.store.batch_episodes(batch_id).await
            } else {
                st.store.batch_episodes_without_media(batch_id).await
            }
        });
        let labels = labels::read(&state, batch_id).await.map_err(|e| e.to_string())?;
        let read = episodes.await.map_err(|e| format!("reader task: {e}"))?.map_err(|e| e.to_string())?;
        let ids: Vec<i64> = read.iter().map(|d| d.episode.id).collect();
        let details = read.into_iter().map(|d| (d.episode.id, Arc::new(d))).collect();
        let read = BatchRead { ids, details, labels };
        let name = b.name.clone();
        tokio::task::spawn_blocking(move || assemble(&plan, &b, read))
            .await
            .map_err(|e| format!("batch {name}: decider task: {e}"))?
    })
}

/// Decides a batch's labels and lists its episodes to write, numbered from 0.
fn assemble(plan: &Plan, b: &BatchPlan, mut read: BatchRead) -> Result<Part, String> {
    let mut part = Part { included: Vec::new(), excluded: Vec::new(), versions: BTreeSet::new(), episodes: Vec::new() };
    let agreement: Arc<[TypeAgreementSummary]> = b.agreement.clone().into();
    for (id, outcome) in labels::decide(plan, read.labels, &read.ids) {
        let (label, weight) = match outcome {
            Ok(x) => x,
            Err(ex) => {
                part.excluded.push(Excluded {
                    episode_id: id,
                    batch: b.name.clone(),
                    reason: ex.code,
                    detail: ex.detail,
                });
                continue;
            }
        };
        let detail = read.details.remove(&id).ok_or_else(|| format!("episode {id}: not found"))?;
        part.versions.insert(label.protocol_version);
        let index = part.included.len();
        part.included.push(Included {
            index,
            episode_id: id,
            source: detail.episode.source_name.clone(),
            source_sha256: crate::ingest::identity::file_sha256(&detail.episode.content_hash).to_owned(),
            batch: b.name.clone(),
            tier: label.tier,
            weight,
        });
        part.episodes.push(Pending {
            index,
            detail,
            label,
            weight,
            batch: b.name.clone(),
            agreement: agreement.clone(),
        });
    }
    Ok(part)
}
