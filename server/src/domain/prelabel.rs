//! Automated pre-labels as they are imported (API body or JSON lines).

use super::FieldError;
use super::annotation::{Event, Segment};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One automated label of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Prelabel {
    /// The episode's id…
    #[serde(default)]
    pub episode_id: Option<i64>,
    /// …or its source file name as ingested (`demo-a/episode_0.hdf5`).
    #[serde(default)]
    pub episode: Option<String>,
    /// The classifier's success call.
    pub success: bool,
    /// Its confidence, 0–1.
    pub confidence: f64,
    /// A proposed instruction.
    #[serde(default)]
    pub instruction: Option<String>,
    /// Proposed segments.
    #[serde(default)]
    pub segments: Option<Vec<Segment>>,
    /// Proposed events (a contact detector's).
    #[serde(default)]
    pub events: Option<Vec<Event>>,
}

/// A pre-label's optional parts, as stored beside its success call (`extra`).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
pub struct PrelabelExtra {
    /// A proposed instruction.
    pub instruction: Option<String>,
    /// Proposed segments.
    pub segments: Option<Vec<Segment>>,
    /// Proposed events.
    pub events: Option<Vec<Event>>,
}

impl Prelabel {
    /// Checks one label; `at` names it in errors (`labels[3]`).
    pub fn check(&self, at: &str) -> Result<(), FieldError> {
        if self.episode_id.is_none() && self.episode.as_deref().is_none_or(|e| e.trim().is_empty()) {
            return Err(FieldError {
                field: format!("{at}.episode").into(),
                message: "give episode_id or episode (the source name)".into(),
            });
        }
        if !(self.confidence.is_finite() && (0.0..=1.0).contains(&self.confidence)) {
            return Err(FieldError {
                field: format!("{at}.confidence").into(),
                message: "must be between 0 and 1".into(),
            });
        }
        Ok(())
    }

    /// The optional parts, as stored.
    pub fn extra(&self) -> serde_json::Value {
        serde_json::json!({"instruction": self.instruction, "segments": self.segments, "events": self.events})
    }
}
