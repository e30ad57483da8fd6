//! When two annotations of one episode need a reviewer: success differs, partial credit
//! differs by more than one band, a segment boundary or an event differs by more than the
//! tolerance.

use super::agreement::{Span, boundaries, match_within};
use super::annotation::Record;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// Why an episode is in the reconciliation queue.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct Reason {
    /// `success`, `partial_credit`, `segments`, `events` or `batch_reconcile`.
    pub code: String,
    /// What differs.
    pub detail: String,
}

/// The partial-credit band of a score: 0–20, 21–40, 41–60, 61–80, 81–100.
pub fn band(score: i64) -> i64 {
    match score {
        ..=20 => 0,
        21..=40 => 1,
        41..=60 => 2,
        61..=80 => 3,
        _ => 4,
    }
}

/// The disagreements between two annotations of an episode of `frames` frames.
pub fn reasons(a: &Record, b: &Record, frames: i64, boundary_tol: i64, event_tol: i64) -> Vec<Reason> {
    let mut out = Vec::new();
    let r = |code: &str, detail: String| Reason { code: code.to_owned(), detail };
    if a.success != b.success {
        out.push(r("success", format!("one says {}, the other {}", word(a.success), word(b.success))));
    }
    if (band(a.score) - band(b.score)).abs() > 1 {
        out.push(r("partial_credit", format!("scores {} and {} are more than one band apart", a.score, b.score)));
    }
    let spans = |x: &Record| {
        x.segments
            .iter()
            .map(|s| Span { phase: s.phase.clone(), start: s.start_frame, end: s.end_frame })
            .collect::<Vec<_>>()
    };
    let (ba, bb) = (boundaries(&spans(a), frames), boundaries(&spans(b), frames));
    let matched = match_within(&ba, &bb, boundary_tol).len();
    if matched < ba.len().max(bb.len()) {
        out.push(r(
            "segments",
            format!("{} of {} boundaries match within ±{boundary_tol} frames", matched, ba.len().max(bb.len())),
        ));
    }
    let mut types: BTreeMap<&str, (Vec<i64>, Vec<i64>)> = BTreeMap::new();
    for e in &a.events {
        types.entry(&e.kind).or_default().0.push(e.frame);
    }
    for e in &b.events {
        types.entry(&e.kind).or_default().1.push(e.frame);
    }
    for (kind, (x, y)) in types {
        let m = match_within(&x, &y, event_tol).len();
        if m < x.len().max(y.len()) {
            out.push(r("events", format!("{kind}: {m} of {} match within ±{event_tol} frames", x.len().max(y.len()))));
        }
    }
    out
}

fn word(success: bool) -> &'static str {
    if success { "success" } else { "failure" }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(success: bool, score: i64, cuts: &[i64], contact: i64) -> Record {
        let mut segs = Vec::new();
        let mut start = 0;
        for (i, c) in cuts.iter().chain(std::iter::once(&100)).enumerate() {
            let phase = ["reach", "grasp", "transport", "place"][i.min(3)];
            segs.push(serde_json::json!({"phase": phase, "start_frame": start, "end_frame": c}));
            start = *c;
        }
        serde_json::from_value(
            serde_json::json!({"success": success, "score": score, "confidence": 0.9, "difficulty": 0.1,
            "segments": segs, "events": [{"type": "first_contact", "frame": contact}]}),
        )
        .expect("record")
    }

    #[test]
    fn close_annotations_need_no_reviewer() {
        assert!(reasons(&rec(true, 85, &[20, 40, 60], 30), &rec(true, 70, &[22, 38, 63], 34), 100, 3, 5).is_empty());
    }

    #[test]
    fn each_disagreement_is_named() {
        let codes = |a: &Record, b: &Record| reasons(a, b, 100, 3, 5).into_iter().map(|r| r.code).collect::<Vec<_>>();
        let base = rec(true, 85, &[20, 40, 60], 30);
        assert_eq!(codes(&base, &rec(false, 85, &[20, 40, 60], 30)), ["success"]);
        assert_eq!(codes(&base, &rec(true, 55, &[20, 40, 60], 30)), ["partial_credit"], "81–100 vs 41–60");
        assert!(codes(&base, &rec(true, 65, &[20, 40, 60], 30)).is_empty(), "adjacent bands are fine");
        assert_eq!(codes(&base, &rec(true, 85, &[20, 44, 60], 30)), ["segments"], "4 frames off");
        assert_eq!(codes(&base, &rec(true, 85, &[20, 40, 60], 36)), ["events"], "6 frames off");
    }
}
