//! Whether a batch is ready to export (`docs/export.md`, "Ready batches"): not halted, and
//! every annotation type the protocol requires has agreement status `ship`, or `reconcile`
//! with every reconciliation item of the batch resolved. A batch whose episodes all went
//! through tier 1 has no double annotation to measure, so the `insufficient` status does not
//! hold it back; anywhere else an `insufficient` success row means "not measured yet" and
//! does. Other types are `insufficient` when there is nothing of theirs to compare (no
//! failure cause because nothing failed, no events): that is not a disagreement, and they do
//! not hold a batch back.

use super::batch_agreement::TypeAgreement;
use super::status::{AgreementKind, AgreementStatus};
use serde::Serialize;
use utoipa::ToSchema;

/// A batch's readiness, with every reason it is not ready.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, ToSchema)]
pub struct Readiness {
    /// `ready`, `reconcile` (items to reconcile), `halted` or `not_ready`.
    pub state: &'static str,
    /// Why it is not ready (empty when ready).
    pub reasons: Vec<String>,
}

impl Readiness {
    /// Whether the batch may be exported without `include_unready`.
    pub fn ready(&self) -> bool {
        self.state == "ready"
    }
}

/// What readiness is decided on.
#[derive(Clone, Copy, Debug)]
pub struct BatchFacts<'a> {
    /// The open halt's reason, when the batch is halted.
    pub halted: Option<&'a str>,
    /// The batch's agreement per type.
    pub types: &'a [TypeAgreement],
    /// The protocol's required annotation types.
    pub required: &'a [String],
    /// Open reconciliation items of the batch.
    pub open_items: usize,
    /// Whether any episode of the batch goes through tier 2 (needs two or more annotators).
    pub tier2: bool,
}

/// Decides one batch.
pub fn readiness(f: BatchFacts<'_>) -> Readiness {
    if let Some(reason) = f.halted {
        return Readiness { state: "halted", reasons: vec![format!("halted: {reason}")] };
    }
    let mut reasons = Vec::new();
    let mut reconcile = false;
    for t in f.types.iter().filter(|t| f.required.iter().any(|r| r == t.kind.required_type())) {
        let value = t.value.or(t.raw_agreement).map_or_else(|| "undefined".to_owned(), |v| format!("{v:.3}"));
        let kind = t.kind.as_str();
        match t.status {
            AgreementStatus::Ship => {}
            AgreementStatus::Reconcile => reconcile = true,
            AgreementStatus::Insufficient if !f.tier2 || t.kind != AgreementKind::Success => {}
            AgreementStatus::Insufficient => {
                reasons.push(format!("{kind}: agreement not measured yet ({})", t.note.unwrap_or("too few items")))
            }
            other => reasons.push(format!("{kind}: {} {value} is {}", t.statistic, other.as_str())),
        }
    }
    if !reasons.is_empty() {
        return Readiness { state: "not_ready", reasons };
    }
    if reconcile && f.open_items > 0 {
        let s = if f.open_items == 1 { "" } else { "s" };
        return Readiness { state: "reconcile", reasons: vec![format!("{} item{s} to reconcile", f.open_items)] };
    }
    Readiness { state: "ready", reasons }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(kind: &'static str, status: &'static str) -> TypeAgreement {
        let kind = *AgreementKind::ALL.iter().find(|k| k.as_str() == kind).expect("kind");
        let status =
            [AgreementStatus::Ship, AgreementStatus::Reconcile, AgreementStatus::Halt, AgreementStatus::Insufficient]
                .into_iter()
                .find(|s| s.as_str() == status)
                .expect("status");
        TypeAgreement {
            kind,
            statistic: "cohen_kappa",
            value: Some(0.7),
            raw_agreement: None,
            items: 12,
            raters: 2,
            status,
            note: None,
            mean_abs_error_frames: None,
        }
    }

    fn facts<'a>(types: &'a [TypeAgreement], required: &'a [String], open: usize) -> BatchFacts<'a> {
        BatchFacts { halted: None, types, required, open_items: open, tier2: true }
    }

    #[test]
    fn ship_is_ready_reconcile_waits_for_its_items_halt_never() {
        let req = vec!["success".to_owned(), "segments".to_owned()];
        let ship = [row("success", "ship"), row("segments", "ship"), row("events", "halt")];
        assert!(readiness(facts(&ship, &req, 3)).ready(), "types not required do not count");
        let rec = [row("success", "ship"), row("segment_boundaries", "reconcile")];
        let r = readiness(facts(&rec, &req, 2));
        assert_eq!((r.state, r.reasons.clone()), ("reconcile", vec!["2 items to reconcile".to_owned()]));
        assert!(readiness(facts(&rec, &req, 0)).ready());
        let halt = [row("success", "halt")];
        let r = readiness(facts(&halt, &req, 0));
        assert_eq!((r.state, r.reasons[0].as_str()), ("not_ready", "success: cohen_kappa 0.700 is halt"));
        let held = BatchFacts { halted: Some("success: kappa 0.4 < 0.6"), ..facts(&ship, &req, 0) };
        assert_eq!(readiness(held).reasons, ["halted: success: kappa 0.4 < 0.6"]);
    }

    #[test]
    fn insufficient_holds_tier2_batches_only() {
        let req = vec!["success".to_owned()];
        let none = [row("success", "insufficient")];
        let r = readiness(facts(&none, &req, 0));
        assert_eq!(
            (r.state, r.reasons[0].as_str()),
            ("not_ready", "success: agreement not measured yet (too few items)")
        );
        assert!(readiness(BatchFacts { tier2: false, ..facts(&none, &req, 0) }).ready());
        let nothing_failed = [row("success", "ship"), row("failure_cause", "insufficient")];
        assert!(readiness(facts(&nothing_failed, &req, 0)).ready());
    }
}
