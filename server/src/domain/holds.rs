//! When low agreement stops a batch. A batch halts when an annotation type the protocol
//! requires has status `halt` over at least `thresholds.min_items` double-annotated episodes;
//! no new assignments are handed out until a lead re-opens it under a later protocol version.

use super::batch_agreement::{TypeAgreement, UNIQUENESS_FLOOR};
use super::status::{AgreementKind, AgreementStatus};

/// Why the batch must halt, if it must: the first governing type whose status is `halt`, with
/// enough evidence. `double` is the number of episodes with two or more annotations.
pub fn halt_reason(
    types: &[TypeAgreement],
    required: &[String],
    double: usize,
    min_items: usize,
    reconcile: f64,
) -> Option<String> {
    types
        .iter()
        .filter(|t| t.status == AgreementStatus::Halt && required.iter().any(|r| r == t.kind.required_type()))
        .find(
            |t| if t.kind == AgreementKind::InstructionUniqueness { t.items >= min_items } else { double >= min_items },
        )
        .map(|t| {
            let value = t.value.or(t.raw_agreement).map(|v| format!("{v:.3}")).unwrap_or_else(|| "undefined".into());
            if t.kind == AgreementKind::InstructionUniqueness {
                format!("{}: {} {} < {} over {} instructions", t.kind, t.statistic, value, UNIQUENESS_FLOOR, t.items)
            } else {
                format!("{}: {} {} < {} over {} episodes", t.kind, t.statistic, value, reconcile, double)
            }
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(kind: &str, status: &str, items: usize) -> TypeAgreement {
        TypeAgreement {
            kind: AgreementKind::try_from(kind.to_owned()).expect("kind"),
            statistic: "cohen_kappa",
            value: Some(0.4),
            raw_agreement: None,
            items,
            raters: 2,
            status: AgreementStatus::try_from(status.to_owned()).expect("status"),
            note: None,
            mean_abs_error_frames: None,
        }
    }

    #[test]
    fn halts_on_a_required_type_with_enough_episodes() {
        let req = vec!["success".to_owned(), "segments".to_owned()];
        let types = [row("success", "ship", 12), row("segment_boundaries", "halt", 12)];
        let r = halt_reason(&types, &req, 12, 10, 0.6).expect("halts");
        assert!(r == "segment_boundaries: cohen_kappa 0.400 < 0.6 over 12 episodes", "{r}");
    }

    #[test]
    fn does_not_halt_on_too_few_episodes_or_types_not_required() {
        let req = vec!["success".to_owned()];
        assert_eq!(halt_reason(&[row("success", "halt", 4)], &req, 4, 10, 0.6), None);
        assert_eq!(halt_reason(&[row("events", "halt", 12)], &req, 12, 10, 0.6), None);
        assert_eq!(halt_reason(&[row("success", "reconcile", 12)], &req, 12, 10, 0.6), None);
        assert!(halt_reason(&[row("failure_cause", "halt", 12)], &req, 12, 10, 0.6).is_some());
    }

    #[test]
    fn uniqueness_counts_instructions() {
        let req = vec!["language".to_owned()];
        // Few double-annotated episodes, but 30 instructions of which under 20% distinct.
        assert_eq!(
            halt_reason(&[row("instruction_uniqueness", "halt", 30)], &req, 0, 10, 0.6).as_deref(),
            Some("instruction_uniqueness: cohen_kappa 0.400 < 0.2 over 30 instructions")
        );
        assert_eq!(halt_reason(&[row("instruction_uniqueness", "halt", 6)], &req, 0, 10, 0.6), None);
    }
}
