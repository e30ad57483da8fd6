//! The closed vocabularies of the workflow as types: assignment and submit statuses, agreement
//! statuses and kinds, gate codes. The store stores them as text and decodes them once
//! (`TryFrom<String>`), the API serialises them in `snake_case` exactly as the text columns
//! hold them, so a misspelled status is a compile error, not a silent mismatch.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Declares a text-backed enum: `as_str`, `ALL`, `Display`, and `TryFrom<String>` for the
/// store's decoding.
macro_rules! text_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $variant:ident = $text:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, ToSchema)]
        #[serde(rename_all = "snake_case")]
        pub enum $name { $($(#[$vm])* $variant),+ }

        impl $name {
            /// Every value, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// As stored and serialised.
            pub fn as_str(self) -> &'static str {
                match self { $($name::$variant => $text),+ }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl TryFrom<String> for $name {
            type Error = String;

            fn try_from(s: String) -> Result<$name, String> {
                match s.as_str() {
                    $($text => Ok($name::$variant),)+
                    other => Err(format!(concat!("unknown ", stringify!($name), " {:?}"), other)),
                }
            }
        }
    };
}

text_enum! {
    /// Where an assignment stands.
    AssignmentStatus {
        /// Handed out; drafts and heartbeats go to it.
        InProgress = "in_progress",
        /// Its record was accepted.
        Submitted = "submitted",
        /// Flagged and skipped by its annotator (with a reason): released, nothing to submit.
        Skipped = "skipped",
    }
}

text_enum! {
    /// What the quality gates made of a submit.
    SubmitStatus {
        /// Every gate passed: the record is stored.
        Accepted = "accepted",
        /// A gate failed: kept for the rejection rates, the assignment stays in progress.
        Rejected = "rejected",
    }
}

text_enum! {
    /// What a batch's agreement on one annotation type says to do (`shared/domain.md`).
    AgreementStatus {
        /// Strong agreement: the labels can ship.
        Ship = "ship",
        /// Reconcile the disagreements and clarify the protocol before shipping.
        Reconcile = "reconcile",
        /// Too low: stop annotating the batch, revise the protocol.
        Halt = "halt",
        /// Not enough double-annotated items to say.
        Insufficient = "insufficient",
    }
}

text_enum! {
    /// The rows of an agreement report: one statistic over one aspect of the labels.
    AgreementKind {
        /// Success (binary), Cohen's or Fleiss' kappa.
        Success = "success",
        /// The failure cause where both called it a failure.
        FailureCause = "failure_cause",
        /// Partial credit 0–100, an interval statistic.
        PartialCredit = "partial_credit",
        /// Phase labels frame by frame.
        Segments = "segments",
        /// Boundaries matched within the tolerance.
        SegmentBoundaries = "segment_boundaries",
        /// Contact events matched within the tolerance.
        Events = "events",
        /// Instruction similarity between annotators.
        Instruction = "instruction",
        /// Unique instructions in the batch.
        InstructionUniqueness = "instruction_uniqueness",
    }
}

impl AgreementKind {
    /// The protocol annotation type this row measures (`success` for the failure cause,
    /// `segments` for boundaries, `language` for instruction similarity and uniqueness).
    pub fn required_type(self) -> &'static str {
        match self {
            AgreementKind::Success | AgreementKind::FailureCause => "success",
            AgreementKind::PartialCredit => "partial_credit",
            AgreementKind::Segments | AgreementKind::SegmentBoundaries => "segments",
            AgreementKind::Events => "events",
            AgreementKind::Instruction | AgreementKind::InstructionUniqueness => "language",
        }
    }
}

text_enum! {
    /// The quality gates, in the order they run (`docs/gates.md`).
    GateCode {
        /// The annotator displayed too few of the episode's frames.
        ViewCoverage = "view_coverage",
        /// Active time far below the protocol's expected minimum.
        SpeedRun = "speed_run",
        /// Success disagrees with the automated pre-label, not flagged borderline.
        PrelabelDisagreement = "prelabel_disagreement",
        /// A required phase is missing.
        MissingPhase = "missing_phase",
        /// The instruction does not match the task vocabulary.
        InstructionVocabulary = "instruction_vocabulary",
        /// A generic or copy-pasted instruction.
        InstructionCopyPaste = "instruction_copy_paste",
    }
}

text_enum! {
    /// Where a reconciliation item stands.
    ItemStatus {
        /// Waiting for a reviewer.
        Open = "open",
        /// A reviewer decided the final record.
        Resolved = "resolved",
    }
}

text_enum! {
    /// Where an export job stands.
    ExportState {
        /// Being written.
        Running = "running",
        /// Written; its archive can be downloaded.
        Done = "done",
        /// Stopped with an error; nothing of it is kept.
        Failed = "failed",
    }
}

text_enum! {
    /// What the one human of a tier-1 spot-check made of the pre-label.
    SpotCheckOutcome {
        /// Their success call equals the pre-label's.
        Agreed = "agreed",
        /// It differs: the episode goes to full tier-2 overlap.
        Disagreed = "disagreed",
    }
}

text_enum! {
    /// What an audit-log entry records (`docs/operations.md`, "Audit log").
    AuditAction {
        /// A user account was created.
        UserCreated = "user_created",
        /// A user's global role changed.
        RoleChanged = "role_changed",
        /// A user's password was set by an operator.
        PasswordSet = "password_set",
        /// A user account was disabled.
        UserDisabled = "user_disabled",
        /// A disabled user account was enabled again.
        UserEnabled = "user_enabled",
        /// A project was created.
        ProjectCreated = "project_created",
        /// A member was added to a project.
        MemberAdded = "member_added",
        /// A member was removed from a project.
        MemberRemoved = "member_removed",
        /// A new protocol version was saved.
        ProtocolSaved = "protocol_saved",
        /// A halted batch was re-opened.
        BatchReopened = "batch_reopened",
        /// Automated pre-labels were imported (a bulk action).
        PrelabelsImported = "prelabels_imported",
        /// An export was started.
        ExportStarted = "export_started",
        /// A lead accepted episodes on their pre-labels (batch review, a bulk action).
        EpisodesApproved = "episodes_approved",
        /// A lead sent episodes to tier 2 (batch review, a bulk action).
        EpisodesSentToTier2 = "episodes_sent_to_tier2",
        /// A lead excluded episodes with a reason (batch review, a bulk action).
        EpisodesExcluded = "episodes_excluded",
        /// A lead included excluded episodes again (batch review, a bulk action).
        EpisodesIncluded = "episodes_included",
        /// A lead applied (or reverted, with 0) a clock offset to an episode's camera or stream.
        ClockOffsetSet = "clock_offset_set",
        /// A lead saved the project's joint limits per robot.
        RobotLimitsSaved = "robot_limits_saved",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_and_unknown_text_is_refused() {
        for s in AgreementKind::ALL {
            assert_eq!(AgreementKind::try_from(s.as_str().to_owned()), Ok(*s));
            assert_eq!(serde_json::to_value(s).ok(), Some(serde_json::Value::from(s.as_str())));
        }
        for s in GateCode::ALL {
            assert_eq!(GateCode::try_from(s.as_str().to_owned()), Ok(*s));
        }
        assert!(AssignmentStatus::try_from("submited".to_owned()).is_err());
        assert!(AgreementStatus::try_from("Halt".to_owned()).is_err());
    }

    #[test]
    fn every_kind_governs_a_protocol_type() {
        let types = ["success", "partial_credit", "segments", "events", "language"];
        assert!(AgreementKind::ALL.iter().all(|k| types.contains(&k.required_type())));
        assert_eq!(AgreementKind::SegmentBoundaries.required_type(), "segments");
    }
}
