//! Where two annotations of one episode differ, mark by mark: the reviewer's player shows each
//! difference as a marker on the timeline to jump to, and the page lists them.
//!
//! Per lane (one per arm for bimanual protocols), the marks of the two sides are matched one to
//! one within the protocol's tolerance, nearest first, exactly as agreement and the queue's
//! reasons match them ([`match_pairs`]). What is left over is a difference: the leftovers of A
//! and B are paired nearest first ("A at 40, B at 48", a mark placed differently), and a mark
//! with no partner at all is one only one side made (missing on the other). Segment boundaries
//! and events (per type) are compared so; a stretch of frames whose phase differs between
//! bounds both sides agree on is a `phase` difference (the same cuts, another label), which
//! boundary matching cannot see.

use super::agreement::{Span, boundaries, frame_labels, match_pairs};
use super::annotation::{Record, Segment};
use serde::Serialize;
use std::collections::BTreeSet;

/// One difference between annotation A and annotation B.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Difference {
    /// `boundary`, `event` or `phase`.
    pub kind: &'static str,
    /// The field of the reviewer's form it belongs to: `segments` or `events`.
    pub field: &'static str,
    /// The lane: `left` or `right` for bimanual protocols, else null.
    pub arm: Option<String>,
    /// Where the player jumps to: the first frame at which the two disagree.
    pub frame: i64,
    /// A's frame of the mark (a phase difference: its first frame), or null when A has none.
    pub a: Option<i64>,
    /// B's frame of the mark, or null when B has none (a phase difference: its end, exclusive).
    pub b: Option<i64>,
    /// The event type; for a boundary the phases meeting there; for a phase difference, A's and B's.
    pub what: String,
    /// In words, for the list and the marker's title.
    pub detail: String,
}

/// The differences between `a` and `b` over an episode of `frames` frames, in frame order.
pub fn differences(a: &Record, b: &Record, frames: i64, boundary_tol: i64, event_tol: i64) -> Vec<Difference> {
    let arms: BTreeSet<Option<String>> = [a, b]
        .iter()
        .flat_map(|r| r.segments.iter().map(|s| s.arm.clone()).chain(r.events.iter().map(|e| e.arm.clone())))
        .collect();
    let mut out = Vec::new();
    for arm in &arms {
        let (sa, sb) = (spans(a, arm), spans(b, arm));
        let (ba, bb) = (boundaries(&sa, frames), boundaries(&sb, frames));
        let mut loose = BTreeSet::new();
        // A boundary placed differently is paired with the other side's boundary between the
        // same phases first ("reach → grasp" with "reach → grasp"), then nearest.
        let same = |x: i64, y: i64| meeting(&sa, x) == meeting(&sb, y);
        for (fa, fb) in leftovers(&ba, &bb, boundary_tol, same) {
            loose.extend(fa.into_iter().chain(fb));
            let what = meeting(if fa.is_some() { &sa } else { &sb }, fa.or(fb).unwrap_or_default());
            let detail = match (fa, fb) {
                (Some(x), Some(y)) => format!(
                    "boundary {what}: A at {x}, B at {y}, {} frames apart (tolerance ±{boundary_tol})",
                    (x - y).abs()
                ),
                (Some(x), None) => format!("boundary {what} at {x}: only A has it"),
                (_, y) => format!("boundary {what} at {}: only B has it", y.unwrap_or_default()),
            };
            out.push(diff("boundary", "segments", arm, fa, fb, what, detail));
        }
        out.extend(phase_runs(&sa, &sb, frames, (&loose, boundary_tol), arm));
        let kinds: BTreeSet<&str> =
            [a, b].iter().flat_map(|r| r.events.iter().filter(|e| e.arm == *arm).map(|e| e.kind.as_str())).collect();
        for kind in kinds {
            let frames_of = |r: &Record| {
                let mut v: Vec<i64> =
                    r.events.iter().filter(|e| e.arm == *arm && e.kind == kind).map(|e| e.frame).collect();
                v.sort_unstable();
                v
            };
            let name = kind.replace('_', " ");
            for (fa, fb) in leftovers(&frames_of(a), &frames_of(b), event_tol, |_, _| true) {
                let detail = match (fa, fb) {
                    (Some(x), Some(y)) => {
                        format!("{name}: A at {x}, B at {y}, {} frames apart (tolerance ±{event_tol})", (x - y).abs())
                    }
                    (Some(x), None) => format!("{name} at {x}: only A marks it"),
                    (_, y) => format!("{name} at {}: only B marks it", y.unwrap_or_default()),
                };
                out.push(diff("event", "events", arm, fa, fb, kind.to_owned(), detail));
            }
        }
    }
    out.sort_by(|x, y| (x.frame, &x.arm, x.kind).cmp(&(y.frame, &y.arm, y.kind)));
    out
}

fn diff(
    kind: &'static str,
    field: &'static str,
    arm: &Option<String>,
    a: Option<i64>,
    b: Option<i64>,
    what: String,
    detail: String,
) -> Difference {
    let frame = a.into_iter().chain(b).min().unwrap_or_default();
    let detail = match arm {
        Some(arm) => format!("{arm} arm: {detail}"),
        None => detail,
    };
    Difference { kind, field, arm: arm.clone(), frame, a, b, what, detail }
}

fn spans(r: &Record, arm: &Option<String>) -> Vec<Span> {
    r.segments
        .iter()
        .filter(|s| s.arm == *arm)
        .map(|s: &Segment| Span { phase: s.phase.clone(), start: s.start_frame, end: s.end_frame })
        .collect()
}

/// The marks of two sorted lists that found no partner within `tol`: the leftovers of both
/// sides paired nearest first, those that `alike` says belong together before the rest, then
/// each side's unpaired ones alone.
fn leftovers(a: &[i64], b: &[i64], tol: i64, alike: impl Fn(i64, i64) -> bool) -> Vec<(Option<i64>, Option<i64>)> {
    let matched = match_pairs(a, b, tol);
    let rest = |xs: &[i64], taken: BTreeSet<usize>| -> Vec<i64> {
        xs.iter().enumerate().filter(|(i, _)| !taken.contains(i)).map(|(_, x)| *x).collect()
    };
    let ra = rest(a, matched.iter().map(|p| p.0).collect());
    let rb = rest(b, matched.iter().map(|p| p.1).collect());
    // Candidate pairs: alike ones first, each group nearest first.
    let mut candidates: Vec<(bool, i64, usize, usize)> = Vec::new();
    for (i, x) in ra.iter().enumerate() {
        for (j, y) in rb.iter().enumerate() {
            candidates.push((!alike(*x, *y), (x - y).abs(), i, j));
        }
    }
    candidates.sort_unstable();
    let (mut pa, mut pb) = (BTreeSet::new(), BTreeSet::new());
    let mut out: Vec<(Option<i64>, Option<i64>)> = Vec::new();
    for (_, _, i, j) in candidates {
        if !pa.contains(&i) && !pb.contains(&j) {
            pa.insert(i);
            pb.insert(j);
            out.push((Some(ra[i]), Some(rb[j])));
        }
    }
    out.extend(ra.iter().enumerate().filter(|(i, _)| !pa.contains(i)).map(|(_, x)| (Some(*x), None)));
    out.extend(rb.iter().enumerate().filter(|(j, _)| !pb.contains(j)).map(|(_, y)| (None, Some(*y))));
    out
}

/// The phases meeting at boundary `f` of a lane: "reach → grasp" (— for no segment).
fn meeting(spans: &[Span], f: i64) -> String {
    let ending = spans.iter().find(|s| s.end == f).map_or("—", |s| s.phase.as_str());
    let starting = spans.iter().find(|s| s.start == f).map_or("—", |s| s.phase.as_str());
    format!("{ending} → {starting}")
}

/// Stretches of frames whose phase differs between A and B, except those that begin or end at
/// a boundary difference (`loose`: a boundary placed differently already is one difference,
/// the frames between its two places are not a second) and those no longer than the boundary
/// tolerance (the frames between two boundaries that match within it).
fn phase_runs(
    sa: &[Span],
    sb: &[Span],
    frames: i64,
    (loose, tol): (&BTreeSet<i64>, i64),
    arm: &Option<String>,
) -> Vec<Difference> {
    let (la, lb) = (frame_labels(sa, frames), frame_labels(sb, frames));
    let mut out = Vec::new();
    let mut f = 0;
    while f < la.len() {
        if la[f] == lb[f] {
            f += 1;
            continue;
        }
        let start = f;
        while f < la.len() && la[f] != lb[f] && la[f] == la[start] && lb[f] == lb[start] {
            f += 1;
        }
        let (s, e) = (i64::try_from(start).unwrap_or(0), i64::try_from(f).unwrap_or(0));
        if e - s <= tol || loose.contains(&s) || loose.contains(&e) {
            continue;
        }
        let name = |p: &str| if p.is_empty() { "no phase".to_owned() } else { p.to_owned() };
        let (pa, pb) = (name(&la[start]), name(&lb[start]));
        let detail = format!("phase over frames {s}–{}: A {pa}, B {pb}", e - 1);
        let mut d = diff("phase", "segments", arm, Some(s), None, format!("{pa} / {pb}"), detail);
        d.b = Some(e);
        out.push(d);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(segs: &[(&str, i64, i64)], events: &[(&str, i64)]) -> Record {
        let segs: Vec<_> =
            segs.iter().map(|(p, s, e)| serde_json::json!({"phase": p, "start_frame": s, "end_frame": e})).collect();
        let events: Vec<_> = events.iter().map(|(k, f)| serde_json::json!({"type": k, "frame": f})).collect();
        serde_json::from_value(serde_json::json!({"success": true, "score": 90, "confidence": 0.9, "difficulty": 0.1,
            "segments": segs, "events": events}))
        .expect("record")
    }

    fn summary(d: &[Difference]) -> Vec<(&'static str, i64, Option<i64>, Option<i64>)> {
        d.iter().map(|d| (d.kind, d.frame, d.a, d.b)).collect()
    }

    #[test]
    fn marks_within_the_tolerance_are_no_difference() {
        let a = rec(&[("reach", 0, 20), ("grasp", 20, 60)], &[("first_contact", 25)]);
        let b = rec(&[("reach", 0, 22), ("grasp", 22, 60)], &[("first_contact", 29)]);
        assert!(differences(&a, &b, 60, 3, 5).is_empty());
    }

    #[test]
    fn moved_missing_and_extra_marks_each_make_one_difference() {
        let a = rec(&[("reach", 0, 20), ("grasp", 20, 40), ("transport", 40, 60)], &[("first_contact", 25)]);
        let b = rec(&[("reach", 0, 28), ("grasp", 28, 60)], &[("first_contact", 40), ("release", 55)]);
        let d = differences(&a, &b, 60, 3, 5);
        assert_eq!(
            summary(&d),
            [
                ("boundary", 20, Some(20), Some(28)),
                ("event", 25, Some(25), Some(40)),
                ("boundary", 40, Some(40), None),
                ("event", 55, None, Some(55)),
            ]
        );
        assert_eq!(d[0].detail, "boundary reach → grasp: A at 20, B at 28, 8 frames apart (tolerance ±3)");
        assert_eq!(d[2].detail, "boundary grasp → transport at 40: only A has it");
        assert_eq!(d[3].detail, "release at 55: only B marks it");
        assert_eq!((d[0].field, d[1].field), ("segments", "events"));
    }

    #[test]
    fn a_boundary_pairs_with_the_one_between_the_same_phases() {
        // Every boundary of B is 6 frames later: nearest-first alone would pair A's
        // grasp → transport (24) with B's reach → grasp (20) and A's reach → grasp (14) with
        // B's grasp → transport (30).
        let a = rec(&[("reach", 0, 14), ("grasp", 14, 24), ("transport", 24, 60)], &[]);
        let b = rec(&[("reach", 0, 20), ("grasp", 20, 30), ("transport", 30, 60)], &[]);
        let d = differences(&a, &b, 60, 3, 5);
        assert_eq!(summary(&d), [("boundary", 14, Some(14), Some(20)), ("boundary", 24, Some(24), Some(30))]);
        assert_eq!(d[0].what, "reach → grasp");
    }

    #[test]
    fn the_same_cuts_with_another_phase_are_a_phase_difference() {
        let a = rec(&[("reach", 0, 20), ("grasp", 20, 60)], &[]);
        let b = rec(&[("reach", 0, 22), ("transport", 22, 60)], &[]);
        let d = differences(&a, &b, 60, 3, 5);
        // Frames 20–21 (A grasp, B reach) lie between two boundaries that match: no difference.
        assert_eq!(summary(&d), [("phase", 22, Some(22), Some(60))]);
        assert_eq!(d[0].detail, "phase over frames 22–59: A grasp, B transport");
    }

    #[test]
    fn bimanual_lanes_are_compared_arm_by_arm() {
        let mut a = rec(&[("reach", 0, 30)], &[("first_contact", 10)]);
        let mut b = a.clone();
        a.segments[0].arm = Some("left".into());
        a.events[0].arm = Some("left".into());
        b.segments[0].arm = Some("right".into());
        b.events[0].arm = Some("left".into());
        let d = differences(&a, &b, 60, 3, 5);
        // Left: A's boundary at 30 has no partner (B's is on the right arm), and the other way round.
        let lanes: Vec<_> = d.iter().map(|d| (d.kind, d.arm.as_deref(), d.a, d.b)).collect();
        assert_eq!(lanes, [("boundary", Some("left"), Some(30), None), ("boundary", Some("right"), None, Some(30))]);
        assert!(d[0].detail.starts_with("left arm: boundary reach → — at 30"), "{}", d[0].detail);
    }
}
