//! Correction rates (issue 11, part 3): how much of what an automation proposed the humans
//! changed. For every accepted or reconciled annotation of an episode with a pre-label, the
//! pre-label's proposal is compared with the human record: events moved beyond the event
//! tolerance (±5 frames), phase boundaries moved beyond the boundary tolerance (±3), events
//! and boundaries added or removed, success flipped. The annotation "is corrected" when any of
//! these is non-zero; a source's rate is corrected / compared (`docs/detectors.md`).
//!
//! **Matching.** Events match within a lane (same type and arm), boundaries within a lane
//! (same arm) and phase, where a boundary is the start of every segment but a lane's first
//! (as `detect::evaluate` counts them). Within a lane the pairs are taken nearest first: of
//! all (pre-label, human) pairs, the closest is matched, then the closest of what is left,
//! and so on (ties to the earlier human frame, then the earlier pre-label frame), each frame
//! at most once. A matched pair further apart than the tolerance is a move; what is left
//! unmatched is an addition (human only) or a removal (pre-label only). So the same number of
//! events of a type is never "added and removed": a wrong frame is a move, however far.
//!
//! **What is compared.** A built-in detector is judged on what it detects: `cairn.contact` on
//! its events, `cairn.phases` on its segments, `cairn.success` on its success call (its row
//! also carries the fused segments and events, which are the other two detectors' work).
//! An imported source is judged on everything it proposes. A success call counts only when
//! the row judges success. Events (segments) are compared only when the human record speaks
//! for them: the protocol requires them or the annotator gave some; otherwise an annotator
//! who was not asked for events would "remove" every detected one. A pair that compares
//! nothing is not counted at all.

use super::annotation::{Event, Record, Segment};
use super::detect::{SOURCE_CONTACT, SOURCE_PHASES, SOURCE_SUCCESS};
use super::final_label::Tolerances;
use super::prelabel::PrelabelExtra;
use serde::Serialize;
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// What one pre-label proposes, as far as its source is judged on it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Proposal {
    /// The success call, when the row judges success.
    pub success: Option<bool>,
    /// Proposed segments.
    pub segments: Option<Vec<Segment>>,
    /// Proposed events.
    pub events: Option<Vec<Event>>,
}

impl Proposal {
    /// The proposal of a stored pre-label row (see the module header for the built-in
    /// sources' parts).
    pub fn of(source: &str, success: bool, judges_success: bool, extra: PrelabelExtra) -> Proposal {
        let call = judges_success.then_some(success);
        match source {
            SOURCE_CONTACT => Proposal { events: extra.events, ..Proposal::default() },
            SOURCE_PHASES => Proposal { segments: extra.segments, ..Proposal::default() },
            SOURCE_SUCCESS => Proposal { success: call, ..Proposal::default() },
            _ => Proposal { success: call, segments: extra.segments, events: extra.events },
        }
    }
}

/// What the protocol requires of a human record (the parts it must speak for even when empty).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Required {
    pub events: bool,
    pub segments: bool,
}

/// The differences of one comparison, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, ToSchema)]
pub struct Counts {
    /// Matched events further apart than the event tolerance.
    pub events_moved: usize,
    /// Human events without a pre-label event.
    pub events_added: usize,
    /// Pre-label events the human did not keep.
    pub events_removed: usize,
    /// Matched boundaries further apart than the boundary tolerance.
    pub boundaries_moved: usize,
    /// Human boundaries (phase starts) without a pre-label one.
    pub boundaries_added: usize,
    /// Pre-label boundaries the human did not keep.
    pub boundaries_removed: usize,
    /// 1 when the human's success differs from the call.
    pub success_flipped: usize,
}

impl Counts {
    /// Whether anything was corrected.
    pub fn any(&self) -> bool {
        *self != Counts::default()
    }

    /// Adds another comparison's counts.
    pub fn add(&mut self, o: Counts) {
        self.events_moved += o.events_moved;
        self.events_added += o.events_added;
        self.events_removed += o.events_removed;
        self.boundaries_moved += o.boundaries_moved;
        self.boundaries_added += o.boundaries_added;
        self.boundaries_removed += o.boundaries_removed;
        self.success_flipped += o.success_flipped;
    }
}

/// Nearest-first one-to-one matching of two frame lists: (moved beyond `tol`, unmatched
/// proposed, unmatched human).
fn match_frames(proposed: &[i64], human: &[i64], tol: i64) -> (usize, usize, usize) {
    let mut p = proposed.to_vec();
    let mut h = human.to_vec();
    p.sort_unstable();
    h.sort_unstable();
    let mut pairs: Vec<(i64, usize, usize)> = h
        .iter()
        .enumerate()
        .flat_map(|(j, &hf)| p.iter().enumerate().map(move |(i, &pf)| ((pf - hf).abs(), j, i)))
        .collect();
    pairs.sort_unstable();
    let (mut p_used, mut h_used) = (vec![false; p.len()], vec![false; h.len()]);
    let mut moved = 0;
    for (d, j, i) in pairs {
        if !p_used[i] && !h_used[j] {
            p_used[i] = true;
            h_used[j] = true;
            moved += usize::from(d > tol);
        }
    }
    let left = |v: &[bool]| v.iter().filter(|u| !**u).count();
    (moved, left(&p_used), left(&h_used))
}

/// Frames by lane key.
fn by_lane<K: Ord>(items: impl Iterator<Item = (K, i64)>) -> BTreeMap<K, Vec<i64>> {
    let mut m: BTreeMap<K, Vec<i64>> = BTreeMap::new();
    for (k, f) in items {
        m.entry(k).or_default().push(f);
    }
    m
}

/// Boundaries of segments by (arm, phase): the start of every segment but each lane's first.
fn boundaries(segments: &[Segment]) -> BTreeMap<(String, String), Vec<i64>> {
    let mut lanes: BTreeMap<&str, Vec<&Segment>> = BTreeMap::new();
    for s in segments {
        lanes.entry(s.arm.as_deref().unwrap_or("")).or_default().push(s);
    }
    let starts = lanes.into_iter().flat_map(|(arm, mut l)| {
        l.sort_by_key(|s| s.start_frame);
        l.into_iter().skip(1).map(move |s| ((arm.to_owned(), s.phase.clone()), s.start_frame))
    });
    by_lane(starts)
}

fn events(events: &[Event]) -> BTreeMap<(String, String), Vec<i64>> {
    by_lane(events.iter().map(|e| ((e.kind.clone(), e.arm.clone().unwrap_or_default()), e.frame)))
}

/// (moved, removed, added) over the union of lanes.
fn lanes(p: &BTreeMap<(String, String), Vec<i64>>, h: &BTreeMap<(String, String), Vec<i64>>, tol: i64) -> [usize; 3] {
    let empty = Vec::new();
    let keys: std::collections::BTreeSet<&(String, String)> = p.keys().chain(h.keys()).collect();
    keys.into_iter().fold([0; 3], |acc, k| {
        let (m, r, a) = match_frames(p.get(k).unwrap_or(&empty), h.get(k).unwrap_or(&empty), tol);
        [acc[0] + m, acc[1] + r, acc[2] + a]
    })
}

/// Compares one pre-label's proposal with one human record. `None` when nothing of the
/// proposal is compared (see the module header), else the differences by kind.
pub fn compare(p: &Proposal, human: &Record, required: Required, tol: Tolerances) -> Option<Counts> {
    let mut c = Counts::default();
    let mut compared = false;
    if let Some(ev) = p.events.as_deref().filter(|_| required.events || !human.events.is_empty()) {
        compared = true;
        let [m, r, a] = lanes(&events(ev), &events(&human.events), tol.event_frames);
        (c.events_moved, c.events_removed, c.events_added) = (m, r, a);
    }
    if let Some(segs) = p.segments.as_deref().filter(|_| required.segments || !human.segments.is_empty()) {
        compared = true;
        let [m, r, a] = lanes(&boundaries(segs), &boundaries(&human.segments), tol.boundary_frames);
        (c.boundaries_moved, c.boundaries_removed, c.boundaries_added) = (m, r, a);
    }
    if let Some(call) = p.success {
        compared = true;
        c.success_flipped = usize::from(call != human.success);
    }
    compared.then_some(c)
}

/// What a correction rate means (`shared/domain.md`, "Automation").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Reading {
    /// Above 20%: the automation needs work.
    NeedsWork,
    /// 10–20%: keep reviewing every episode.
    FullReview,
    /// Below 10%: review can be sampled.
    SampleReview,
}

impl Reading {
    /// The reading of a rate (0–1): above 0.2 needs work, below 0.1 review can be sampled.
    pub fn of(rate: f64) -> Reading {
        if rate > 0.2 {
            Reading::NeedsWork
        } else if rate < 0.1 {
            Reading::SampleReview
        } else {
            Reading::FullReview
        }
    }

    /// The reading in words, as the dashboard shows it.
    pub fn text(self) -> &'static str {
        match self {
            Reading::NeedsWork => "above 20%: the automation needs work",
            Reading::FullReview => "10–20%: keep reviewing every episode",
            Reading::SampleReview => "below 10%: review can be sampled",
        }
    }
}

/// Comparisons of one source (in one batch, or overall).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    /// Human records compared with the source's pre-label.
    pub compared: usize,
    /// Of those, the corrected ones.
    pub corrected: usize,
    /// The differences summed over the compared records.
    pub counts: Counts,
}

impl Tally {
    /// Counts one comparison.
    pub fn add(&mut self, c: Counts) {
        self.compared += 1;
        self.corrected += usize::from(c.any());
        self.counts.add(c);
    }

    /// corrected / compared; none before anything is compared.
    pub fn rate(&self) -> Option<f64> {
        (self.compared > 0).then(|| self.corrected as f64 / self.compared as f64)
    }
}

#[cfg(test)]
#[path = "corrections_tests.rs"]
mod tests;
