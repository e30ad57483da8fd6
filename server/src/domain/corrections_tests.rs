//! Hand-worked comparisons of pre-labels with human records.

use super::*;

const TOL: Tolerances = Tolerances { boundary_frames: 3, event_frames: 5 };
const BOTH: Required = Required { events: true, segments: true };

fn ev(kind: &str, frame: i64) -> Event {
    Event { kind: kind.into(), frame, arm: None }
}

fn arm_ev(kind: &str, frame: i64, arm: &str) -> Event {
    Event { kind: kind.into(), frame, arm: Some(arm.into()) }
}

fn seg(phase: &str, a: i64, b: i64) -> Segment {
    Segment { phase: phase.into(), start_frame: a, end_frame: b, arm: None }
}

fn human(success: bool, segments: Vec<Segment>, events: Vec<Event>) -> Record {
    Record {
        success,
        score: if success { 90 } else { 10 },
        failure_cause: None,
        borderline: false,
        confidence: 0.9,
        difficulty: 0.5,
        instruction: String::new(),
        segments,
        events,
        metadata: serde_json::Map::new(),
    }
}

fn events_only(events: Vec<Event>) -> Proposal {
    Proposal { events: Some(events), ..Proposal::default() }
}

#[test]
fn the_same_labels_are_not_a_correction_and_the_tolerances_are_inclusive() {
    let p = events_only(vec![ev("first_contact", 10), ev("release", 50)]);
    // 15 is 5 from 10 (within), 45 is 5 from 50 (within).
    let h = human(true, vec![], vec![ev("first_contact", 15), ev("release", 45)]);
    let c = compare(&p, &h, BOTH, TOL).expect("compared");
    assert_eq!(c, Counts::default());
    assert!(!c.any());
    // 16 is 6 from 10: moved.
    let h = human(true, vec![], vec![ev("first_contact", 16), ev("release", 45)]);
    assert_eq!(compare(&p, &h, BOTH, TOL), Some(Counts { events_moved: 1, ..Counts::default() }));
}

#[test]
fn a_missing_event_is_added_a_spurious_one_removed_one_to_one() {
    let p = events_only(vec![ev("first_contact", 10), ev("release", 50), ev("release", 52)]);
    // stable_grasp is new; one release matches 51 (50 is nearer first: |50-51| = |52-51|, the
    // earlier pre-label frame wins the tie), the other release was removed.
    let h = human(true, vec![], vec![ev("first_contact", 12), ev("stable_grasp", 20), ev("release", 51)]);
    let c = compare(&p, &h, BOTH, TOL).expect("compared");
    assert_eq!(c, Counts { events_added: 1, events_removed: 1, ..Counts::default() });
}

#[test]
fn nearest_pairs_are_matched_first_and_a_far_one_is_a_move_not_add_and_remove() {
    // Pre-label 10 and 20; human 16 and 26. Nearest first: 16↔20 (4), then 26↔10 (16): one
    // move. Neither is added or removed: the counts per type are equal.
    let p = events_only(vec![ev("release", 10), ev("release", 20)]);
    let h = human(true, vec![], vec![ev("release", 16), ev("release", 26)]);
    assert_eq!(compare(&p, &h, BOTH, TOL), Some(Counts { events_moved: 1, ..Counts::default() }));
}

#[test]
fn arms_are_lanes_of_their_own() {
    let p = events_only(vec![arm_ev("first_contact", 10, "left")]);
    let h = human(true, vec![], vec![arm_ev("first_contact", 10, "right")]);
    assert_eq!(compare(&p, &h, BOTH, TOL), Some(Counts { events_added: 1, events_removed: 1, ..Counts::default() }));
}

#[test]
fn boundaries_are_phase_starts_after_a_lanes_first_segment() {
    let p = Proposal {
        segments: Some(vec![seg("reach", 0, 10), seg("grasp", 10, 30), seg("place", 30, 60)]),
        ..Proposal::default()
    };
    // reach's start is no boundary (first of the lane). grasp 10 → 14: 4 > 3, moved;
    // transport is new (added); place 30 → 40: moved.
    let h = human(
        true,
        vec![seg("reach", 0, 14), seg("grasp", 14, 30), seg("transport", 30, 40), seg("place", 40, 60)],
        vec![],
    );
    let c = compare(&p, &h, BOTH, TOL).expect("compared");
    assert_eq!(c, Counts { boundaries_moved: 2, boundaries_added: 1, ..Counts::default() });
    // 13 is within 3 of 10; 33 within 3 of 30.
    let h = human(true, vec![seg("reach", 0, 13), seg("grasp", 13, 33), seg("place", 33, 60)], vec![]);
    assert_eq!(compare(&p, &h, BOTH, TOL), Some(Counts::default()));
}

#[test]
fn success_flips_only_count_when_the_row_judges_success() {
    let h = human(false, vec![], vec![]);
    let judged = Proposal::of("vlm-1", true, true, PrelabelExtra::default());
    assert_eq!(compare(&judged, &h, BOTH, TOL), Some(Counts { success_flipped: 1, ..Counts::default() }));
    let unjudged = Proposal::of(SOURCE_SUCCESS, true, false, PrelabelExtra::default());
    assert_eq!(compare(&unjudged, &h, BOTH, TOL), None, "nothing to compare");
}

#[test]
fn parts_the_human_was_not_asked_for_and_did_not_give_are_not_compared() {
    let p = events_only(vec![ev("first_contact", 10)]);
    let none = human(true, vec![], vec![]);
    assert_eq!(compare(&p, &none, Required::default(), TOL), None);
    assert_eq!(
        compare(&p, &none, Required { events: true, segments: false }, TOL),
        Some(Counts { events_removed: 1, ..Counts::default() }),
        "required: an empty list says there were none"
    );
    let some = human(true, vec![], vec![ev("first_contact", 30)]);
    assert_eq!(
        compare(&p, &some, Required::default(), TOL),
        Some(Counts { events_moved: 1, ..Counts::default() }),
        "given although not required"
    );
}

#[test]
fn built_in_sources_are_judged_on_their_own_part_imported_ones_on_all() {
    let extra = PrelabelExtra {
        instruction: None,
        segments: Some(vec![seg("reach", 0, 10), seg("grasp", 10, 20)]),
        events: Some(vec![ev("release", 15)]),
    };
    let contact = Proposal::of(SOURCE_CONTACT, true, false, extra.clone());
    assert_eq!((contact.success, contact.segments.is_some(), contact.events.is_some()), (None, false, true));
    let phases = Proposal::of(SOURCE_PHASES, true, false, extra.clone());
    assert_eq!((phases.success, phases.segments.is_some(), phases.events.is_some()), (None, true, false));
    let success = Proposal::of(SOURCE_SUCCESS, true, true, extra.clone());
    assert_eq!((success.success, success.segments.is_some(), success.events.is_some()), (Some(true), false, false));
    let imported = Proposal::of("classifier", false, true, extra);
    assert_eq!((imported.success, imported.segments.is_some(), imported.events.is_some()), (Some(false), true, true));
    // One imported row corrected in two parts is one corrected annotation.
    let h = human(true, vec![seg("reach", 0, 10), seg("grasp", 10, 20)], vec![ev("release", 30)]);
    let mut t = Tally::default();
    t.add(compare(&imported, &h, BOTH, TOL).expect("compared"));
    t.add(Counts::default());
    assert_eq!((t.compared, t.corrected, t.counts.events_moved, t.counts.success_flipped), (2, 1, 1, 1));
    assert_eq!(t.rate(), Some(0.5));
    assert_eq!(Tally::default().rate(), None);
}

#[test]
fn the_readings_follow_the_domain_thresholds() {
    assert_eq!(Reading::of(0.21), Reading::NeedsWork);
    assert_eq!(Reading::of(0.2), Reading::FullReview, "more than 20% needs work");
    assert_eq!(Reading::of(0.1), Reading::FullReview, "less than 10% is sampled");
    assert_eq!(Reading::of(0.099), Reading::SampleReview);
    assert_eq!(Reading::of(0.0), Reading::SampleReview);
}
