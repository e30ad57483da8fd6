//! One episode as every export format receives it: the final label and its provenance, the
//! training weight, the batch's agreement, and the episode's opened media.

use crate::domain::EpisodeDetail;
use crate::domain::annotation::Record;
use crate::media::EpisodeMedia;
use serde::Serialize;
use std::sync::Arc;

/// Where an exported episode's final label came from (`docs/export.md`, "Which label is final").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Tier {
    /// A senior reviewer's reconciled record.
    Reconciled,
    /// A confident pre-label accepted automatically (tier 1).
    Tier1,
    /// The tier-2 consensus of annotators who agreed within the protocol's tolerances.
    Consensus,
}

/// The final label of an episode and where it came from.
#[derive(Clone, Debug)]
pub struct FinalLabel {
    /// The final record (segments and events in reference-camera frames).
    pub record: Record,
    /// Its origin.
    pub tier: Tier,
    /// Login names of the annotators whose accepted annotations it rests on (empty for tier 1),
    /// and of the reviewer for a reconciled record.
    pub annotators: Vec<String>,
    /// Active annotation time summed over those annotations, ms.
    pub annotation_ms: i64,
    /// Every accepted instruction, the main one (`record.instruction`) first.
    pub instructions: Vec<String>,
    /// The protocol version the label was made under.
    pub protocol_version: i64,
}

/// One batch's agreement as exports carry it: per annotation type, its statistic, value and
/// status.
#[derive(Clone, Debug, Serialize)]
pub struct TypeAgreementSummary {
    /// Annotation type (`success`, `score`, `segments`, …).
    pub kind: String,
    /// The statistic (`cohen_kappa`, …).
    pub statistic: String,
    /// Its value, when there were enough items.
    pub value: Option<f64>,
    /// `ship`, `reconcile`, `halt` or `insufficient`.
    pub status: String,
}

/// One episode to export.
#[derive(Clone)]
pub struct ExportEpisode {
    /// Position in the export, 0-based (LeRobot's `episode_index`).
    pub index: usize,
    /// The episode, its cameras and streams.
    pub detail: Arc<EpisodeDetail>,
    /// Its opened media (frames, streams, alignments to the reference camera's frames).
    pub media: Arc<EpisodeMedia>,
    /// The final label.
    pub label: FinalLabel,
    /// Training weight from the partial credit under the protocol's weights.
    pub weight: f64,
    /// The batch's name.
    pub batch: String,
    /// The batch's agreement per annotation type.
    pub agreement: Arc<[TypeAgreementSummary]>,
}

/// What is common to every episode of one export.
#[derive(Clone, Debug)]
pub struct ExportContext {
    /// The protocol's phase names, in order (`annotation.phase` indexes into them).
    pub phase_names: Vec<String>,
    /// Arms for bimanual protocols (`["left", "right"]`), empty for one lane.
    pub arms: Vec<String>,
}
