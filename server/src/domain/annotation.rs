//! The annotation record: the contract between the annotate page, the API, the quality
//! gates and export, and its validation. Frames count on the episode's reference camera;
//! `start_frame` is inclusive, `end_frame` exclusive.

use super::protocol::FAILURE_CAUSES;
use super::protocol_spec::Protocol;
use super::validate::FieldError;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A phase segment.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// A phase of the protocol's vocabulary.
    pub phase: String,
    /// First frame (inclusive).
    pub start_frame: i64,
    /// End frame (exclusive).
    pub end_frame: i64,
    /// `left` or `right` for bimanual lanes, else null.
    #[serde(default)]
    pub arm: Option<String>,
}

/// A contact event.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Event {
    /// `first_contact`, `stable_grasp` or `release`.
    #[serde(rename = "type")]
    pub kind: String,
    pub frame: i64,
    /// `left` or `right` for bimanual lanes, else null.
    #[serde(default)]
    pub arm: Option<String>,
}

/// One annotator's labels of one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// Whether the task succeeded.
    pub success: bool,
    /// Partial credit, 0–100.
    #[schema(minimum = 0, maximum = 100)]
    pub score: i64,
    /// Why it failed (`perception`, `grasp`, `transport`, `placement`, `timeout`); only when failed.
    #[serde(default)]
    pub failure_cause: Option<String>,
    /// The annotator thinks the call is close.
    #[serde(default)]
    pub borderline: bool,
    /// The annotator's certainty, 0–1.
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub confidence: f64,
    /// How hard the episode was, 0–1.
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub difficulty: f64,
    /// The language instruction, at most 2000 characters.
    #[serde(default)]
    #[schema(max_length = 2000)]
    pub instruction: String,
    /// Phase segments.
    #[serde(default)]
    pub segments: Vec<Segment>,
    /// Contact events.
    #[serde(default)]
    pub events: Vec<Event>,
    /// Protocol-defined fields.
    #[serde(default)]
    pub metadata: serde_json::Map<String, serde_json::Value>,
}

/// The partial-credit band of a score and its training weight (`shared/domain.md`).
pub fn score_band(score: i64) -> (&'static str, f64) {
    match score {
        ..=20 => ("0–20 complete failure (excluded)", 0.0),
        21..=40 => ("21–40 approach ok, grasp failed (excluded from full-task training)", 0.0),
        41..=60 => ("41–60 grasp ok, task failed", 0.4),
        61..=80 => ("61–80 mostly complete, imprecise", 0.7),
        _ => ("81–100 success", 1.0),
    }
}

fn err(field: impl Into<String>, msg: impl Into<String>) -> FieldError {
    FieldError { field: std::borrow::Cow::Owned(field.into()), message: msg.into() }
}

/// Checks a record against the episode (its reference-camera frame count) and the protocol.
/// The first problem found is returned, naming its field (`segments[2].end_frame`).
pub fn validate(r: &Record, frames: i64, protocol: &Protocol) -> Result<(), FieldError> {
    if !(0..=100).contains(&r.score) {
        return Err(err("score", "must be between 0 and 100"));
    }
    match (&r.failure_cause, r.success) {
        (Some(_), true) => return Err(err("failure_cause", "only a failed episode has a failure cause")),
        (None, false) => {
            return Err(err("failure_cause", format!("a failed episode needs one of {}", FAILURE_CAUSES.join(", "))));
        }
        (Some(c), false) if !FAILURE_CAUSES.contains(&c.as_str()) => {
            return Err(err("failure_cause", format!("{c:?} is not one of {}", FAILURE_CAUSES.join(", "))));
        }
        _ => {}
    }
    for (name, v) in [("confidence", r.confidence), ("difficulty", r.difficulty)] {
        if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
            return Err(err(name, "must be between 0 and 1"));
        }
    }
    if r.instruction.chars().count() > 2000 {
        return Err(err("instruction", "must be at most 2000 characters"));
    }
    if protocol.language && r.instruction.trim().is_empty() {
        return Err(err("instruction", "this protocol requires a language instruction"));
    }
    let arm_ok = |arm: &Option<String>, field: String| -> Result<(), FieldError> {
        match (arm.as_deref(), protocol.bimanual) {
            (None, false) | (Some("left" | "right"), true) => Ok(()),
            (None, true) => Err(err(field, "bimanual protocols need arm \"left\" or \"right\"")),
            (Some(a), true) => Err(err(field, format!("{a:?} is not an arm; expected \"left\" or \"right\""))),
            (Some(_), false) => Err(err(field, "must be null: this protocol has one lane")),
        }
    };
    for (i, s) in r.segments.iter().enumerate() {
        let f = |name: &str| format!("segments[{i}].{name}");
        if !protocol.phases.contains(&s.phase) {
            return Err(err(
                f("phase"),
                format!("{:?} is not a phase of this protocol ({})", s.phase, protocol.phases.join(", ")),
            ));
        }
        if s.start_frame < 0 || s.start_frame >= frames {
            return Err(err(f("start_frame"), format!("must be a frame of the episode, 0 to {}", frames - 1)));
        }
        if s.end_frame <= s.start_frame || s.end_frame > frames {
            return Err(err(f("end_frame"), format!("must be after start_frame and at most {frames} (exclusive)")));
        }
        arm_ok(&s.arm, f("arm"))?;
    }
    for arm in [None, Some("left"), Some("right")] {
        let lane: Vec<(usize, &Segment)> =
            r.segments.iter().enumerate().filter(|(_, s)| s.arm.as_deref() == arm).collect();
        for w in lane.windows(2) {
            let ((_, a), (j, b)) = (w[0], w[1]);
            if b.start_frame < a.start_frame {
                return Err(err(format!("segments[{j}].start_frame"), "segments must be in order of start_frame"));
            }
            if b.start_frame < a.end_frame {
                return Err(err(
                    format!("segments[{j}].start_frame"),
                    format!("overlaps the previous segment, which ends at {}", a.end_frame),
                ));
            }
        }
    }
    for (i, e) in r.events.iter().enumerate() {
        if !protocol.events.contains(&e.kind) {
            return Err(err(
                format!("events[{i}].type"),
                format!("{:?} is not an event type ({})", e.kind, protocol.events.join(", ")),
            ));
        }
        if e.frame < 0 || e.frame >= frames {
            return Err(err(
                format!("events[{i}].frame"),
                format!("must be a frame of the episode, 0 to {}", frames - 1),
            ));
        }
        arm_ok(&e.arm, format!("events[{i}].arm"))?;
    }
    if serde_json::to_string(&r.metadata).map_or(0, |s| s.len()) > 16 * 1024 {
        return Err(err("metadata", "must be at most 16 kB"));
    }
    protocol.check_metadata(&r.metadata)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::TaskType;
    use crate::domain::protocol_spec::Protocol;

    fn good() -> Record {
        serde_json::from_value(serde_json::json!({
            "success": true, "score": 85, "failure_cause": null, "borderline": false,
            "confidence": 0.9, "difficulty": 0.3, "instruction": "pick up the red cup",
            "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 42, "arm": null},
                         {"phase": "grasp", "start_frame": 42, "end_frame": 60}],
            "events": [{"type": "first_contact", "frame": 57, "arm": null}],
            "metadata": {}
        }))
        .expect("record")
    }

    fn field(r: &Record) -> Option<String> {
        validate(r, 100, &Protocol::for_task(TaskType::PickPlace)).err().map(|e| e.field.into_owned())
    }

    #[test]
    fn a_good_record_passes() {
        assert_eq!(field(&good()), None);
    }

    #[test]
    fn each_rule_names_its_field() {
        let mut r = good();
        r.score = 101;
        assert_eq!(field(&r).as_deref(), Some("score"));
        let mut r = good();
        r.failure_cause = Some("grasp".into());
        assert_eq!(field(&r).as_deref(), Some("failure_cause"), "cause only when failed");
        let mut r = good();
        r.success = false;
        assert_eq!(field(&r).as_deref(), Some("failure_cause"), "a failure needs a cause");
        r.failure_cause = Some("gravity".into());
        assert_eq!(field(&r).as_deref(), Some("failure_cause"));
        r.failure_cause = Some("grasp".into());
        assert_eq!(field(&r), None);
        let mut r = good();
        r.confidence = 1.5;
        assert_eq!(field(&r).as_deref(), Some("confidence"));
        let mut r = good();
        r.instruction = " ".into();
        assert_eq!(field(&r).as_deref(), Some("instruction"));
        let mut r = good();
        r.segments[1].end_frame = 101;
        assert_eq!(field(&r).as_deref(), Some("segments[1].end_frame"), "inside the episode");
        let mut r = good();
        r.segments[1].start_frame = 40;
        assert_eq!(field(&r).as_deref(), Some("segments[1].start_frame"), "no overlap");
        let mut r = good();
        r.segments.swap(0, 1);
        assert_eq!(field(&r).as_deref(), Some("segments[1].start_frame"), "ordered");
        let mut r = good();
        r.segments[0].phase = "dance".into();
        assert_eq!(field(&r).as_deref(), Some("segments[0].phase"));
        let mut r = good();
        r.segments[0].arm = Some("left".into());
        assert_eq!(field(&r).as_deref(), Some("segments[0].arm"), "no arms on a single lane");
        let mut r = good();
        r.events[0].frame = 100;
        assert_eq!(field(&r).as_deref(), Some("events[0].frame"));
        let mut r = good();
        r.events[0].kind = "sneeze".into();
        assert_eq!(field(&r).as_deref(), Some("events[0].type"));
    }

    #[test]
    fn bimanual_lanes_overlap_across_arms_only() {
        let p = Protocol::for_task(TaskType::Bimanual);
        let mut r = good();
        r.segments = vec![
            Segment { phase: "reach".into(), start_frame: 0, end_frame: 50, arm: Some("left".into()) },
            Segment { phase: "reach".into(), start_frame: 10, end_frame: 40, arm: Some("right".into()) },
        ];
        r.events[0].arm = Some("right".into());
        assert!(validate(&r, 100, &p).is_ok());
        r.segments[1].arm = Some("left".into());
        assert_eq!(
            validate(&r, 100, &p).err().map(|e| e.field.into_owned()).as_deref(),
            Some("segments[1].start_frame")
        );
        r.segments[1].arm = None;
        assert_eq!(validate(&r, 100, &p).err().map(|e| e.field.into_owned()).as_deref(), Some("segments[1].arm"));
    }

    #[test]
    fn bands_follow_the_taxonomy() {
        assert_eq!(score_band(20).1, 0.0);
        assert_eq!(score_band(50).1, 0.4);
        assert_eq!(score_band(61).1, 0.7);
        assert_eq!(score_band(81).1, 1.0);
    }
}
