//! Success from signals: per arm, was the object held, was it let go by opening the gripper
//! (not lost) and where the protocol expects it (in the last phase), and is the gripper open
//! at the end. External classifiers and VLMs keep using pre-label import.

use super::contact::{Contacts, ReleaseKind};

/// The success call with its confidence and the reason, in one sentence.
#[derive(Clone, Debug, PartialEq)]
pub struct SuccessCall {
    pub success: bool,
    /// 0–1.
    pub confidence: f64,
    pub reason: String,
    /// Whether the signals could tell: without a grasp, a gripper whose fully-closed position
    /// is unknown (no command recorded) cannot tell a miss from a grasp of a small object, so
    /// the call is stored but does not count as the episode's success pre-label (it would
    /// otherwise gate every annotator who sees a success).
    pub judged: bool,
}

/// One arm's evidence: its contacts, the start of its last phase (ns) if phases were
/// decoded, and whether its gripper ends open (none without a gripper signal).
pub struct ArmOutcome<'a> {
    pub arm: Option<&'a str>,
    pub contacts: &'a Contacts,
    pub last_phase_ns: Option<i64>,
    pub ends_open: Option<bool>,
    /// Whether the gripper's fully-closed position is known (its command is recorded).
    pub closed_known: bool,
}

/// Success of the episode: every arm that grasped let go by opening, in its last phase; at
/// least one arm grasped.
pub fn call(arms: &[ArmOutcome]) -> SuccessCall {
    let name = |a: &ArmOutcome| a.arm.map_or_else(String::new, |s| format!("{s} arm: "));
    let grasped: Vec<&ArmOutcome> = arms.iter().filter(|a| a.contacts.held.is_some()).collect();
    if grasped.is_empty() {
        let gripper = arms.iter().any(|a| a.ends_open.is_some());
        let judged = arms.iter().any(|a| a.closed_known);
        return SuccessCall {
            success: false,
            confidence: if gripper && judged { 0.85 } else { 0.6 },
            reason: if judged {
                "no grasp found".into()
            } else {
                "no grasp found, but the gripper's fully-closed position is unknown (no command recorded): not judged"
                    .into()
            },
            judged,
        };
    }
    let mut confidence: f64 = 1.0;
    // Without a command, a release by opening is judged only when the force saw the load go
    // as the fingers opened: one gone before (the object dropped, or set down on a wrist
    // sensor) leaves "held, then released" unproven.
    let judged = grasped.iter().all(|a| a.closed_known || a.contacts.release_by_force);
    for a in grasped {
        let c = a.contacts;
        let released = c.held.and_then(|h| h.1);
        match (c.release, released) {
            (Some(ReleaseKind::Lost), _) => {
                return SuccessCall {
                    success: false,
                    confidence: 0.85,
                    reason: format!("{}the object slipped out", name(a)),
                    judged: true,
                };
            }
            (None, _) | (_, None) => {
                let conf = if a.ends_open == Some(false) { 0.8 } else { 0.65 };
                return SuccessCall {
                    success: false,
                    confidence: conf,
                    reason: format!("{}still holding at the end", name(a)),
                    judged: true,
                };
            }
            (Some(kind), Some(t)) => {
                let in_last = a.last_phase_ns.is_none_or(|p| t >= p);
                let mut c = if kind == ReleaseKind::ForceOnly { 0.6 } else { 0.9 };
                if !in_last {
                    c -= 0.25;
                }
                if a.ends_open == Some(false) {
                    c -= 0.2;
                }
                confidence = confidence.min(c);
            }
        }
    }
    let reason = if judged {
        "held, then released by opening".into()
    } else {
        "held, then released by opening, but the load left before the gripper opened and its command is not \
         recorded (a drop and a set-down look the same): not judged"
            .into()
    };
    SuccessCall {
        success: confidence >= 0.5,
        confidence: if confidence >= 0.5 { confidence } else { 1.0 - confidence },
        reason,
        judged,
    }
}
