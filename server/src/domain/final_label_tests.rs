//! Unit tests of the final-label rule.

use super::*;

const TOL: Tolerances = Tolerances { boundary_frames: 3, event_frames: 5 };

fn rec(success: bool, score: i64, cuts: &[i64], contact: i64, instruction: &str) -> Record {
    let mut segs = Vec::new();
    let mut start = 0;
    for (i, c) in cuts.iter().chain(std::iter::once(&100)).enumerate() {
        let phase = ["reach", "grasp", "transport", "place"][i.min(3)];
        segs.push(serde_json::json!({"phase": phase, "start_frame": start, "end_frame": c}));
        start = *c;
    }
    serde_json::from_value(serde_json::json!({
        "success": success, "score": score, "confidence": 0.8, "difficulty": 0.2,
        "failure_cause": if success { None } else { Some("grasp") },
        "instruction": instruction, "segments": segs,
        "events": [{"type": "first_contact", "frame": contact}]}))
    .expect("record")
}

fn stored(annotations: Vec<Record>) -> Stored {
    Stored { reconciled: None, open_item: false, route: Route::Tier2, annotations, overlap: 2 }
}

#[test]
fn agreeing_annotators_give_the_rounded_mean() {
    let a = rec(true, 85, &[20, 40, 60], 30, "pick up the red cup");
    let mut b = rec(true, 70, &[22, 38, 63], 34, "grasp the red cup");
    b.confidence = 0.6;
    b.borderline = true;
    let d = decide(&stored(vec![a, b]), TOL).expect("consensus");
    assert_eq!(d.tier, Tier::Consensus);
    assert_eq!(d.from, [0, 1]);
    // (85 + 70) / 2 = 77.5 → 78; boundaries 21, 39, 61.5 → 62; contact 32.
    assert_eq!(d.record.score, 78);
    let cuts: Vec<(i64, i64)> = d.record.segments.iter().map(|s| (s.start_frame, s.end_frame)).collect();
    assert_eq!(cuts, [(0, 21), (21, 39), (39, 62), (62, 100)]);
    assert_eq!(d.record.events[0].frame, 32);
    assert!((d.record.confidence - 0.7).abs() < 1e-12);
    assert!(d.record.borderline, "one annotator's doubt is kept");
    assert_eq!(d.record.instruction, "pick up the red cup", "the first instruction is the main one");
    assert_eq!(d.instructions, ["pick up the red cup", "grasp the red cup"]);
}

#[test]
fn each_disagreement_excludes_the_episode_with_its_reason() {
    let base = rec(true, 85, &[20, 40, 60], 30, "x");
    let detail = |b: Record| decide(&stored(vec![base.clone(), b]), TOL).expect_err("refused");
    let e = detail(rec(false, 85, &[20, 40, 60], 30, "x"));
    assert_eq!((e.code, e.detail.as_str()), ("disagreement", "success differs"));
    assert_eq!(detail(rec(true, 55, &[20, 40, 60], 30, "x")).detail, "partial credit more than one band apart");
    assert_eq!(detail(rec(true, 85, &[20, 44, 60], 30, "x")).detail, "grasp boundary more than ±3 frames apart");
    assert_eq!(detail(rec(true, 85, &[20, 40, 60], 36, "x")).detail, "first_contact more than ±5 frames apart");
    assert_eq!(detail(rec(true, 85, &[20, 40], 30, "x")).detail, "phase sequences differ");
    let mut no_event = base.clone();
    no_event.events.clear();
    assert_eq!(detail(no_event).detail, "first_contact events differ in number");
    // Exactly at the tolerances still agrees.
    assert!(decide(&stored(vec![base.clone(), rec(true, 65, &[23, 37, 63], 35, "y")]), TOL).is_ok());
}

#[test]
fn reconciled_beats_tier1_beats_consensus_and_open_items_exclude() {
    let a = rec(true, 85, &[20, 40, 60], 30, "a");
    let b = rec(false, 10, &[20, 40, 60], 30, "b");
    let mut s = stored(vec![a.clone(), b.clone()]);
    s.open_item = true;
    assert_eq!(decide(&s, TOL).expect_err("refused").code, "unresolved_disagreement");
    let mut r = b.clone();
    r.instruction = "final".into();
    s.reconciled = Some(r.clone());
    let d = decide(&s, TOL).expect("reconciled");
    assert_eq!((d.tier, d.record.clone()), (Tier::Reconciled, r));
    assert_eq!(d.instructions, ["final", "a", "b"]);

    let pre = rec(true, 100, &[], 0, "pre");
    let auto = Stored { route: Route::AutoAccepted(pre.clone()), ..stored(vec![]) };
    let d = decide(&auto, TOL).expect("tier 1");
    assert_eq!((d.tier, d.record, d.from.len()), (Tier::Tier1, pre, 0));

    let pending = Stored { route: Route::SpotCheck(None), ..stored(vec![]) };
    assert_eq!(decide(&pending, TOL).expect_err("refused").code, "spot_check_pending");
    let checked = Stored { route: Route::SpotCheck(Some(true)), overlap: 2, ..stored(vec![a.clone()]) };
    let d = decide(&checked, TOL).expect("spot-checked");
    assert_eq!((d.tier, d.record), (Tier::Tier1, a.clone()));
}

#[test]
fn too_few_annotations_are_named() {
    assert_eq!(decide(&stored(vec![]), TOL).expect_err("refused").code, "not_annotated");
    let e = decide(&stored(vec![rec(true, 90, &[20, 40, 60], 30, "a")]), TOL).expect_err("refused");
    assert_eq!((e.code, e.detail.as_str()), ("incomplete", "1 of 2 annotations submitted"));
}

#[test]
fn three_annotators_and_bimanual_lanes() {
    let lane =
        |arm: &str, cut: i64| serde_json::json!({"phase": "reach", "start_frame": 0, "end_frame": cut, "arm": arm});
    let r = |l: i64, rgt: i64, f: i64| -> Record {
        serde_json::from_value(serde_json::json!({
            "success": true, "score": 90, "confidence": 1.0, "difficulty": 0.0,
            "segments": [lane("left", l), lane("right", rgt)],
            "events": [{"type": "release", "frame": f, "arm": "right"}, {"type": "release", "frame": f + 1, "arm": "left"}]}))
        .expect("record")
    };
    let d = consensus(&[r(10, 50, 70), r(12, 51, 72), r(11, 53, 74)], TOL).expect("agree");
    let ends: Vec<(Option<&str>, i64)> = d.segments.iter().map(|s| (s.arm.as_deref(), s.end_frame)).collect();
    assert_eq!(ends, [(Some("left"), 11), (Some("right"), 51)]);
    let ev: Vec<(Option<&str>, i64)> = d.events.iter().map(|e| (e.arm.as_deref(), e.frame)).collect();
    assert_eq!(ev, [(Some("right"), 72), (Some("left"), 73)]);
    assert!(consensus(&[r(10, 50, 70), r(14, 50, 70), r(11, 50, 70)], TOL).is_err(), "10 and 14 are 4 apart");
}

/// The rule's lanes as first written (a map of lanes per record), kept as the reference for
/// the sorted-runs version the export runs.
mod reference {
    use super::super::{mean_round, spread};
    use crate::domain::annotation::{Event, Record, Segment};
    use std::collections::BTreeMap;

    fn lanes<'a, T, K: Ord>(items: &'a [T], key: impl Fn(&'a T) -> K) -> BTreeMap<K, Vec<&'a T>> {
        let mut m: BTreeMap<K, Vec<&'a T>> = BTreeMap::new();
        for i in items {
            m.entry(key(i)).or_default().push(i);
        }
        m
    }

    pub fn segments(rs: &[Record], tol: i64) -> Result<Vec<Segment>, String> {
        let per: Vec<BTreeMap<Option<&str>, Vec<&Segment>>> =
            rs.iter().map(|r| lanes(&r.segments, |s: &Segment| s.arm.as_deref())).collect();
        let empty = Vec::new();
        let mut out = Vec::new();
        for (arm, lane) in &per[0] {
            let all: Vec<&Vec<&Segment>> = per.iter().map(|p| p.get(arm).unwrap_or(&empty)).collect();
            let same_phases =
                |l: &Vec<&Segment>| l.len() == lane.len() && l.iter().zip(lane).all(|(a, b)| a.phase == b.phase);
            if !all.iter().all(|l| same_phases(l)) {
                return Err("phase sequences differ".into());
            }
            for (i, s) in lane.iter().enumerate() {
                let starts = all.iter().map(|l| l[i].start_frame);
                let ends = all.iter().map(|l| l[i].end_frame);
                if spread(starts.clone()) > tol || spread(ends.clone()) > tol {
                    return Err(format!("{} boundary more than ±{tol} frames apart", s.phase));
                }
                let start = mean_round(starts);
                let end = mean_round(ends).max(start + 1);
                out.push(Segment {
                    phase: s.phase.clone(),
                    start_frame: start,
                    end_frame: end,
                    arm: arm.map(str::to_owned),
                });
            }
        }
        if per.iter().any(|p| p.keys().any(|k| !per[0].contains_key(k))) {
            return Err("phase sequences differ".into());
        }
        Ok(out)
    }

    pub fn events(rs: &[Record], tol: i64) -> Result<Vec<Event>, String> {
        let per: Vec<BTreeMap<(&str, &str), Vec<&Event>>> = rs
            .iter()
            .map(|r| {
                let mut m = lanes(&r.events, |e: &Event| (e.kind.as_str(), e.arm.as_deref().unwrap_or("")));
                m.values_mut().for_each(|v| v.sort_by_key(|e| e.frame));
                m
            })
            .collect();
        let keys: std::collections::BTreeSet<&(&str, &str)> = per.iter().flat_map(|p| p.keys()).collect();
        let empty = Vec::new();
        let mut out = Vec::new();
        for k in keys {
            let all: Vec<&Vec<&Event>> = per.iter().map(|p| p.get(k).unwrap_or(&empty)).collect();
            let proto = all.iter().find(|l| !l.is_empty()).map_or(&empty, |l| *l);
            if all.iter().any(|l| l.len() != proto.len()) {
                return Err(format!("{} events differ in number", proto[0].kind));
            }
            for (i, e) in proto.iter().enumerate() {
                let frames = all.iter().map(|l| l[i].frame);
                if spread(frames.clone()) > tol {
                    return Err(format!("{} more than ±{tol} frames apart", e.kind));
                }
                out.push(Event { kind: e.kind.clone(), frame: mean_round(frames), arm: e.arm.clone() });
            }
        }
        out.sort_by(|a, b| (a.frame, &a.kind, &a.arm).cmp(&(b.frame, &b.kind, &b.arm)));
        Ok(out)
    }
}

/// On random records (2–3 annotators, now and then 9–11 so that lanes are walked from the heap
/// as well as inline; lanes by arm, including an empty arm; event types
/// with and without arms; frames close enough that about half agree), the lanes give exactly
/// what the reference gives: the same consensus, or the same reason.
#[test]
fn sorted_lanes_equal_the_reference_on_random_records() {
    let state = std::cell::Cell::new(0x9e37_79b9_7f4a_7c15u64);
    let next = |n: u64| {
        state.set(state.get().wrapping_add(0x9e37_79b9_7f4a_7c15));
        let mut z = state.get();
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (z ^ (z >> 31)) % n
    };
    let arms = [None, Some(""), Some("left"), Some("right")];
    let (mut agreed, mut differed) = (0, 0);
    for _ in 0..20_000 {
        let base: Vec<(usize, usize, i64)> =
            (0..next(4)).map(|_| (next(2) as usize, next(4) as usize, next(100) as i64)).collect();
        let kinds: Vec<(usize, usize, i64)> =
            (0..next(4)).map(|_| (next(3) as usize, next(3) as usize, next(100) as i64)).collect();
        let annotators = if next(10) == 0 { 9 + next(3) } else { 2 + next(2) };
        let records: Vec<Record> = (0..annotators)
            .map(|_| {
                let mut r = rec(true, 80, &[], 0, "");
                // Mostly the same items with jittered frames; now and then one dropped or changed.
                r.segments = base
                    .iter()
                    .filter(|_| next(12) != 0)
                    .map(|&(p, a, f)| Segment {
                        phase: ["reach", "grasp"][if next(15) == 0 { 1 - p } else { p }].into(),
                        start_frame: f + next(5) as i64,
                        end_frame: f + 10 + next(5) as i64,
                        arm: arms[a].map(str::to_owned),
                    })
                    .collect();
                r.events = kinds
                    .iter()
                    .filter(|_| next(12) != 0)
                    .map(|&(k, a, f)| Event {
                        kind: ["first_contact", "release", "stable_grasp"][k].into(),
                        frame: f + next(7) as i64,
                        arm: arms[a].map(str::to_owned),
                    })
                    .collect();
                r
            })
            .collect();
        for tol in [2, 5] {
            let got = (segments(&records, tol), events(&records, tol));
            let want = (reference::segments(&records, tol), reference::events(&records, tol));
            assert_eq!(got, want, "{records:?}");
            if got.0.is_ok() && got.1.is_ok() {
                agreed += 1;
            } else {
                differed += 1;
            }
        }
    }
    assert!(agreed > 5_000 && differed > 5_000, "both outcomes exercised: {agreed} agreed, {differed} differed");
}
