//! Protocol defaults per task type (`shared/domain.md`, "Task types"): the phase vocabulary,
//! the event types, whether arms get lanes of their own, and which annotation types are
//! required. Versioned, editable protocols build on these.

use super::TaskType;
use serde::Serialize;
use utoipa::ToSchema;

/// The contact events every protocol knows.
pub const EVENT_TYPES: [&str; 3] = ["first_contact", "stable_grasp", "release"];

/// Failure causes.
pub const FAILURE_CAUSES: [&str; 5] = ["perception", "grasp", "transport", "placement", "timeout"];

/// What an annotator works with for one task type.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct ProtocolDefaults {
    /// Phases, in their usual order (number keys pick them).
    pub phases: Vec<&'static str>,
    /// Fewest and most segments expected per lane.
    pub segment_count: (usize, usize),
    /// Event types.
    pub events: Vec<&'static str>,
    /// Per-arm lanes (`left`, `right`) instead of one lane.
    pub bimanual: bool,
    /// Whether a language instruction is required.
    pub language: bool,
    /// Expected annotation time per episode, seconds (min, max).
    pub expected_secs: (u32, u32),
}

/// The defaults of a task type.
pub fn defaults(t: TaskType) -> ProtocolDefaults {
    let events = EVENT_TYPES.to_vec();
    match t {
        TaskType::PickPlace => ProtocolDefaults {
            phases: vec!["reach", "grasp", "transport", "place"],
            segment_count: (4, 6),
            events,
            bimanual: false,
            language: true,
            expected_secs: (30, 60),
        },
        TaskType::Assembly => ProtocolDefaults {
            phases: vec!["reach", "grasp", "transport", "align", "insert", "fasten", "release", "retract"],
            segment_count: (8, 12),
            events,
            bimanual: false,
            language: true,
            expected_secs: (180, 300),
        },
        TaskType::Insertion => ProtocolDefaults {
            phases: vec!["approach", "align", "insert", "release"],
            segment_count: (0, 6),
            events,
            bimanual: false,
            language: false,
            expected_secs: (120, 240),
        },
        TaskType::Drawer => ProtocolDefaults {
            phases: vec!["reach", "grasp", "pull", "release", "retract"],
            segment_count: (4, 6),
            events,
            bimanual: false,
            language: true,
            expected_secs: (60, 120),
        },
        TaskType::Cloth => ProtocolDefaults {
            phases: vec!["reach", "grasp", "fold", "smooth", "release"],
            segment_count: (3, 10),
            events,
            bimanual: false,
            language: true,
            expected_secs: (180, 360),
        },
        TaskType::Bimanual => ProtocolDefaults {
            phases: vec!["reach", "grasp", "handover", "transport", "place"],
            segment_count: (2, 10),
            events,
            bimanual: true,
            language: true,
            expected_secs: (240, 480),
        },
    }
}
