//! A project's protocol: the versioned, editable rules annotators work under. Version 1 of a
//! project's protocol comes from its task type's defaults ([`super::protocol::defaults`]);
//! a lead saves new versions; every annotation records the version it was made under.

use super::protocol::{EVENT_TYPES, defaults};
pub use super::vocabulary::{VocabObject, Vocabulary};
use super::{FieldError, TaskType};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Expected annotation time per episode, seconds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct Expected {
    /// Fewest seconds.
    pub min: u32,
    /// Most seconds.
    pub max: u32,
}

/// A protocol-defined field of the episode form.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MetadataField {
    /// Key in the record's `metadata`.
    pub name: String,
    /// `text`, `number`, `boolean` or `choice`.
    #[serde(rename = "type")]
    pub kind: String,
    /// Whether a submit needs it.
    #[serde(default)]
    pub required: bool,
    /// For `choice`: the allowed values.
    #[serde(default)]
    pub allowed: Vec<String>,
}

/// Thresholds of the gates and the agreement statuses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ProtocolThresholds {
    /// Minimum view coverage (0.8).
    pub coverage: f64,
    /// Minimum active time as a fraction of the expected minimum (0.6).
    pub speed: f64,
    /// Agreement above this ships (0.8).
    pub ship: f64,
    /// Agreement from this up to `ship` is reconciled; below halts (0.6).
    pub reconcile: f64,
    /// Boundary tolerance, frames (3).
    pub boundary_frames: i64,
    /// Event tolerance, frames (5).
    pub event_frames: i64,
    /// Fewest double-annotated episodes before a `halt` status stops a batch (10): a kappa
    /// over three episodes is noise, not evidence.
    #[serde(default = "default_min_items")]
    pub min_items: usize,
}

fn default_min_items() -> usize {
    10
}

impl Default for ProtocolThresholds {
    fn default() -> Self {
        ProtocolThresholds {
            coverage: 0.8,
            speed: 0.6,
            ship: 0.8,
            reconcile: 0.6,
            boundary_frames: 3,
            event_frames: 5,
            min_items: default_min_items(),
        }
    }
}

/// Tier 1: accepting confident pre-labels automatically, with a human spot-check.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Tier1 {
    /// Whether episodes with a confident pre-label skip tier 2 (off by default: turn it on
    /// only for simple tasks whose automation is known to be more than 90% accurate).
    pub enabled: bool,
    /// Lowest pre-label confidence that counts as confident (0.9).
    pub min_confidence: f64,
    /// Share of each batch's confident episodes sent to one human as a spot-check (0.1).
    pub spot_check: f64,
}

impl Default for Tier1 {
    fn default() -> Self {
        Tier1 { enabled: false, min_confidence: 0.9, spot_check: 0.1 }
    }
}

/// How `next` orders the episodes it hands out (`docs/detectors.md`, "Uncertainty first").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Queue {
    /// Active learning: hand out first the episodes whose pre-labels are least confident
    /// (the lowest confidence among an episode's pre-labels; episodes without a pre-label
    /// after them, in the usual order). Off (the default): the episode with the fewest
    /// assignments first, then ingest order.
    pub by_uncertainty: bool,
}

/// A protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// Required annotation types: `success`, `partial_credit`, `language`, `segments`, `events`, `quality`.
    pub required: Vec<String>,
    /// The phase vocabulary, in order (number keys pick them).
    pub phases: Vec<String>,
    /// Fewest and most segments per lane.
    #[schema(min_items = 2, max_items = 2)]
    pub segment_count: [usize; 2],
    /// Event types.
    pub events: Vec<String>,
    /// Per-arm lanes.
    pub bimanual: bool,
    /// Whether a language instruction is required (the `language` type).
    pub language: bool,
    /// Expected annotation time per episode.
    pub expected_secs: Expected,
    /// The language vocabulary.
    #[serde(default)]
    pub vocabulary: Vocabulary,
    /// Custom fields of the form.
    #[serde(default)]
    pub metadata_fields: Vec<MetadataField>,
    #[serde(default)]
    pub thresholds: ProtocolThresholds,
    /// Annotators per episode (tier 2).
    pub overlap: i64,
    /// Whether episodes differ, so that identical instructions are copy-paste.
    pub episodes_differ: bool,
    /// Tier-1 automatic acceptance.
    #[serde(default)]
    pub tier1: Tier1,
    /// Training weights from partial credit (versions saved before exports existed read as
    /// the defaults).
    #[serde(default)]
    pub weights: super::weights::Weights,
    /// The episode checks' thresholds (versions saved before checks existed read as the
    /// defaults).
    #[serde(default)]
    pub checks: super::checks::CheckThresholds,
    /// The built-in detectors' parameters (versions saved before detectors existed read as
    /// none: the defaults of the project's task type).
    #[serde(default)]
    pub detectors: Option<super::detect::DetectorParams>,
    /// The order of the annotators' queue (versions saved before it existed read as the
    /// usual order).
    #[serde(default)]
    pub queue: Queue,
}

const TYPES: [&str; 6] = ["success", "partial_credit", "language", "segments", "events", "quality"];

impl Protocol {
    /// Version 1 of a task type's protocol.
    pub fn for_task(t: TaskType) -> Protocol {
        let d = defaults(t);
        let mut required = vec!["success".to_owned()];
        if d.language {
            required.push("language".into());
        }
        if d.segment_count.0 > 0 {
            required.push("segments".into());
        }
        Protocol {
            required,
            phases: d.phases.iter().map(|p| (*p).to_owned()).collect(),
            segment_count: [d.segment_count.0, d.segment_count.1],
            events: d.events.iter().map(|e| (*e).to_owned()).collect(),
            bimanual: d.bimanual,
            language: d.language,
            expected_secs: Expected { min: d.expected_secs.0, max: d.expected_secs.1 },
            vocabulary: Vocabulary::default(),
            metadata_fields: Vec::new(),
            thresholds: ProtocolThresholds::default(),
            overlap: 2,
            episodes_differ: true,
            tier1: Tier1::default(),
            weights: super::weights::Weights::default(),
            checks: super::checks::CheckThresholds::default(),
            detectors: Some(super::detect::DetectorParams::for_task(t)),
            queue: Queue::default(),
        }
    }

    /// Checks a protocol a lead wants to save; the first problem names its field.
    pub fn validate(&self) -> Result<(), FieldError> {
        let err = |f: &str, m: String| Err(FieldError { field: f.to_owned().into(), message: m });
        if let Some(t) = self.required.iter().find(|t| !TYPES.contains(&t.as_str())) {
            return err("required", format!("{t:?} is not an annotation type ({})", TYPES.join(", ")));
        }
        if self.phases.is_empty() || self.phases.len() > 20 {
            return err("phases", "must list 1 to 20 phases".into());
        }
        let mut seen = std::collections::BTreeSet::new();
        if let Some(p) = self.phases.iter().find(|p| p.trim().is_empty() || !seen.insert(p.as_str())) {
            return err("phases", format!("{p:?} is empty or listed twice"));
        }
        if self.segment_count[0] > self.segment_count[1] {
            return err("segment_count", "the minimum is above the maximum".into());
        }
        if let Some(e) = self.events.iter().find(|e| !EVENT_TYPES.contains(&e.as_str())) {
            return err("events", format!("{e:?} is not an event type ({})", EVENT_TYPES.join(", ")));
        }
        if self.expected_secs.min == 0 || self.expected_secs.min > self.expected_secs.max {
            return err("expected_secs", "min must be positive and at most max".into());
        }
        for (i, f) in self.metadata_fields.iter().enumerate() {
            if !["text", "number", "boolean", "choice"].contains(&f.kind.as_str()) {
                return err(
                    &format!("metadata_fields[{i}].type"),
                    format!("{:?} is not text, number, boolean or choice", f.kind),
                );
            }
            if f.kind == "choice" && f.allowed.is_empty() {
                return err(&format!("metadata_fields[{i}].allowed"), "a choice needs allowed values".into());
            }
            if f.name.trim().is_empty() {
                return err(&format!("metadata_fields[{i}].name"), "must not be empty".into());
            }
        }
        let t = &self.thresholds;
        for (name, v) in [
            ("thresholds.coverage", t.coverage),
            ("thresholds.speed", t.speed),
            ("thresholds.ship", t.ship),
            ("thresholds.reconcile", t.reconcile),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return err(name, "must be between 0 and 1".into());
            }
        }
        if t.reconcile > t.ship {
            return err("thresholds.reconcile", "must not be above thresholds.ship".into());
        }
        if t.boundary_frames < 0 || t.event_frames < 0 {
            return err("thresholds.boundary_frames", "tolerances cannot be negative".into());
        }
        if !(1..=10_000).contains(&t.min_items) {
            return err("thresholds.min_items", "must be between 1 and 10000 episodes".into());
        }
        if !(0.5..=1.0).contains(&self.tier1.min_confidence) {
            return err("tier1.min_confidence", "must be between 0.5 and 1".into());
        }
        if !(self.tier1.spot_check > 0.0 && self.tier1.spot_check <= 1.0) {
            return err(
                "tier1.spot_check",
                "must be above 0 and at most 1 (a tier without a spot-check is unchecked)".into(),
            );
        }
        if !(1..=10).contains(&self.overlap) {
            return err("overlap", "must be between 1 and 10 annotators per episode".into());
        }
        if let Some(d) = &self.detectors {
            d.validate()?;
        }
        self.checks.validate()?;
        self.weights.validate()
    }

    /// Checks a record's `metadata` against the protocol's fields; names the field.
    pub fn check_metadata(&self, metadata: &serde_json::Map<String, serde_json::Value>) -> Result<(), FieldError> {
        let err = |f: &str, m: String| Err(FieldError { field: format!("metadata.{f}").into(), message: m });
        for f in &self.metadata_fields {
            match (metadata.get(&f.name), f.kind.as_str()) {
                (None | Some(serde_json::Value::Null), _) if f.required => {
                    return err(&f.name, "is required by the protocol".into());
                }
                (None | Some(serde_json::Value::Null), _) => {}
                (Some(v), "text") if !v.is_string() => return err(&f.name, "must be text".into()),
                (Some(v), "number") if !v.is_number() => return err(&f.name, "must be a number".into()),
                (Some(v), "boolean") if !v.is_boolean() => return err(&f.name, "must be true or false".into()),
                (Some(v), "choice") if !v.as_str().is_some_and(|s| f.allowed.iter().any(|a| a == s)) => {
                    return err(&f.name, format!("must be one of {}", f.allowed.join(", ")));
                }
                _ => {}
            }
        }
        if let Some(k) = metadata.keys().find(|k| !self.metadata_fields.iter().any(|f| &f.name == *k)) {
            return err(k, "is not a field of this protocol".into());
        }
        Ok(())
    }
}
