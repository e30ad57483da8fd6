//! Which label of an episode is final (`docs/export.md`, "Which label is final"), as a pure
//! function of what is stored about it. In this order:
//!
//! 1. a **reconciled** record (a senior reviewer resolved the episode's queue item);
//! 2. a **tier-1** label: a confident pre-label accepted automatically, or a spot-check whose
//!    human agreed with the pre-label (then the human's full record is the label);
//! 3. the **tier-2 consensus**, when every annotator agrees within the protocol's tolerances:
//!    success and failure cause equal, partial credit within one band (→ mean, rounded),
//!    per lane the same phases in the same order with every boundary within ±`boundary_frames`
//!    (→ mean, rounded), per event type and lane the same count with every event within
//!    ±`event_frames` (→ mean, rounded); every instruction kept, the first as the main one.
//!
//! Anything else (an open queue item, annotators outside the tolerances, too few annotations)
//! is not exported and says why.

use super::annotation::{Event, Record, Segment};
use super::reconcile::band;
use crate::export::episode::Tier;
use serde::Serialize;
use utoipa::ToSchema;

/// An episode's tier-1 route, as the rule needs it.
#[derive(Clone, Debug, PartialEq)]
pub enum Route {
    /// No tier-1 route: ordinary tier-2 episode.
    Tier2,
    /// Accepted automatically on this pre-label record.
    AutoAccepted(Record),
    /// Sent to one human; `Some(true)` when they agreed with the pre-label, `None` pending.
    SpotCheck(Option<bool>),
}

/// Everything stored about one episode's labels.
#[derive(Clone, Debug)]
pub struct Stored {
    /// The reviewer's record of a resolved queue item.
    pub reconciled: Option<Record>,
    /// Whether the episode has an open queue item.
    pub open_item: bool,
    /// The tier-1 route.
    pub route: Route,
    /// Accepted annotations, in slot order.
    pub annotations: Vec<Record>,
    /// Annotators a tier-2 episode needs (the protocol's overlap).
    pub overlap: usize,
}

/// Tolerances of the consensus (the protocol's thresholds).
#[derive(Clone, Copy, Debug)]
pub struct Tolerances {
    /// Boundaries, frames (±).
    pub boundary_frames: i64,
    /// Events, frames (±).
    pub event_frames: i64,
}

/// Why an episode is not exported.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, ToSchema)]
pub struct Exclusion {
    /// `unresolved_disagreement`, `disagreement`, `incomplete`, `not_annotated`,
    /// `spot_check_pending`, `batch_not_ready`, `below_min_weight` or `excluded` (by a lead).
    pub code: &'static str,
    /// What exactly.
    pub detail: String,
}

fn excl(code: &'static str, detail: impl Into<String>) -> Exclusion {
    Exclusion { code, detail: detail.into() }
}

/// The final label: record, origin, which annotations it rests on (indices into
/// `Stored::annotations`), and every accepted instruction (the main one first).
#[derive(Clone, Debug, PartialEq)]
pub struct Decided {
    /// The final record.
    pub record: Record,
    /// Its origin.
    pub tier: Tier,
    /// Indices of the annotations it rests on.
    pub from: Vec<usize>,
    /// Every accepted instruction, the main one first.
    pub instructions: Vec<String>,
}

/// Applies the rule to one episode.
pub fn decide(s: &Stored, tol: Tolerances) -> Result<Decided, Exclusion> {
    let all: Vec<usize> = (0..s.annotations.len()).collect();
    if let Some(r) = &s.reconciled {
        let instructions = instructions(std::iter::once(r).chain(&s.annotations));
        return Ok(Decided { record: r.clone(), tier: Tier::Reconciled, from: all, instructions });
    }
    if s.open_item {
        return Err(excl("unresolved_disagreement", "its reconciliation item is open"));
    }
    match &s.route {
        Route::AutoAccepted(r) => {
            return Ok(Decided {
                record: r.clone(),
                tier: Tier::Tier1,
                from: Vec::new(),
                instructions: instructions([r]),
            });
        }
        Route::SpotCheck(None) => return Err(excl("spot_check_pending", "its tier-1 spot-check is not annotated yet")),
        Route::SpotCheck(Some(true)) if !s.annotations.is_empty() => {
            let r = &s.annotations[0];
            return Ok(Decided {
                record: r.clone(),
                tier: Tier::Tier1,
                from: vec![0],
                instructions: instructions([r]),
            });
        }
        // A spot-check that disagreed escalates to tier 2 (the stored route says `escalated`,
        // but be safe if only the outcome is known).
        Route::SpotCheck(_) | Route::Tier2 => {}
    }
    match s.annotations.len() {
        0 => return Err(excl("not_annotated", "no accepted annotation yet")),
        n if n < s.overlap => {
            return Err(excl("incomplete", format!("{n} of {} annotations submitted", s.overlap)));
        }
        _ => {}
    }
    let record = consensus(&s.annotations, tol).map_err(|d| excl("disagreement", d))?;
    Ok(Decided { record, tier: Tier::Consensus, from: all, instructions: instructions(&s.annotations) })
}

/// Non-empty instructions in order, each once.
fn instructions<'a>(records: impl IntoIterator<Item = &'a Record>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in records {
        let t = r.instruction.trim();
        if !t.is_empty() && !out.iter().any(|o| o == t) {
            out.push(t.to_owned());
        }
    }
    out
}

fn mean_round(v: impl Iterator<Item = i64>) -> i64 {
    let (sum, n) = v.fold((0i64, 0usize), |(s, n), x| (s + x, n + 1));
    // Half away from zero, on exact integers: deterministic whatever the order.
    (sum as f64 / n.max(1) as f64).round() as i64
}

fn spread(v: impl Iterator<Item = i64> + Clone) -> i64 {
    v.clone().max().unwrap_or(0) - v.min().unwrap_or(0)
}

/// The consensus of annotations that agree within the tolerances, or what differs.
pub fn consensus(rs: &[Record], tol: Tolerances) -> Result<Record, String> {
    let first = rs.first().ok_or("no annotations")?;
    if rs.iter().any(|r| r.success != first.success) {
        return Err("success differs".into());
    }
    if rs.iter().any(|r| r.failure_cause != first.failure_cause) {
        return Err("failure cause differs".into());
    }
    if spread(rs.iter().map(|r| band(r.score))) > 1 {
        return Err("partial credit more than one band apart".into());
    }
    let n = rs.len() as f64;
    // Built field by field: cloning `first` would copy its segments and events only to
    // replace them (this runs for every episode of an export).
    Ok(Record {
        success: first.success,
        score: mean_round(rs.iter().map(|r| r.score)),
        failure_cause: first.failure_cause.clone(),
        borderline: rs.iter().any(|r| r.borderline),
        confidence: rs.iter().map(|r| r.confidence).sum::<f64>() / n,
        difficulty: rs.iter().map(|r| r.difficulty).sum::<f64>() / n,
        instruction: first.instruction.clone(),
        segments: segments(rs, tol.boundary_frames)?,
        events: events(rs, tol.event_frames)?,
        metadata: first.metadata.clone(),
    })
}

/// Each record's items sorted by lane (`key`; a stable sort, so a lane keeps its order, or
/// is further ordered by `then`), borrowed: one vector holding every record's items in turn,
/// and where each record's part ends.
///
/// Why sorted runs in one vector and not a map of lanes: this runs for every episode of an
/// export, and a map per record and a vector per lane were most of its allocations; lanes are
/// the runs of equal keys, walked in key order, and one allocation serves all records.
struct SortedLanes<'a, T> {
    items: Vec<&'a T>,
    ends: Vec<usize>,
}

impl<'a, T> SortedLanes<'a, T> {
    fn new<K: Ord>(
        rs: &'a [Record],
        items: impl Fn(&'a Record) -> &'a [T],
        key: impl Fn(&'a T) -> K + Copy,
        then: impl Fn(&'a T, &'a T) -> std::cmp::Ordering + Copy,
    ) -> Self {
        let mut all: Vec<&T> = Vec::with_capacity(rs.iter().map(|r| items(r).len()).sum());
        let mut ends = Vec::with_capacity(rs.len());
        for r in rs {
            let from = all.len();
            all.extend(items(r));
            all[from..].sort_by(|a, b| key(a).cmp(&key(b)).then_with(|| then(a, b)));
            ends.push(all.len());
        }
        SortedLanes { items: all, ends }
    }

    /// Record `i`'s items, sorted.
    fn of(&self, i: usize) -> &[&'a T] {
        let from = if i == 0 { 0 } else { self.ends[i - 1] };
        &self.items[from..self.ends[i]]
    }

    /// How many items the first record has.
    fn first_len(&self) -> usize {
        self.ends.first().copied().unwrap_or(0)
    }
}

/// Records of up to this many annotators walk their lanes without a heap allocation.
const INLINE_RECORDS: usize = 8;

/// Walks the lanes of `per` (each record's items sorted by `key`) in key order: calls `f`
/// with the key and every record's run of it (empty where a record has none).
fn walk_lanes<'a, T, K: Ord + Copy, E>(
    per: &SortedLanes<'a, T>,
    key: impl Fn(&'a T) -> K,
    f: impl FnMut(K, &[&[&'a T]]) -> Result<(), E>,
) -> Result<(), E> {
    let n = per.ends.len();
    if n <= INLINE_RECORDS {
        let (mut rest, mut runs): ([&[&T]; INLINE_RECORDS], [&[&T]; INLINE_RECORDS]) = Default::default();
        for (i, slot) in rest.iter_mut().enumerate().take(n) {
            *slot = per.of(i);
        }
        walk(&mut rest[..n], &mut runs[..n], key, f)
    } else {
        let mut rest: Vec<&[&T]> = (0..n).map(|i| per.of(i)).collect();
        let mut runs: Vec<&[&T]> = vec![&[]; n];
        walk(&mut rest, &mut runs, key, f)
    }
}

/// [`walk_lanes`] over `rest` (each record's items not walked yet), `runs` the scratch for
/// each record's run of the current lane.
fn walk<'a, 'b, T, K: Ord + Copy, E>(
    rest: &mut [&'b [&'a T]],
    runs: &mut [&'b [&'a T]],
    key: impl Fn(&'a T) -> K,
    mut f: impl FnMut(K, &[&[&'a T]]) -> Result<(), E>,
) -> Result<(), E> {
    loop {
        let Some(k) = rest.iter().filter_map(|p| p.first().map(|t| key(t))).min() else {
            return Ok(());
        };
        for (p, run) in rest.iter_mut().zip(runs.iter_mut()) {
            let m = p.iter().take_while(|t| key(t) == k).count();
            (*run, *p) = p.split_at(m);
        }
        f(k, runs)?;
    }
}

/// A segment's lane: its arm.
fn segment_lane(s: &Segment) -> Option<&str> {
    s.arm.as_deref()
}

/// An event's lane: its type and arm (no arm and an empty one are the same lane).
fn event_lane(e: &Event) -> (&str, &str) {
    (e.kind.as_str(), e.arm.as_deref().unwrap_or(""))
}

fn segments(rs: &[Record], tol: i64) -> Result<Vec<Segment>, String> {
    let per = SortedLanes::new(rs, |r| &r.segments, segment_lane, |_, _| std::cmp::Ordering::Equal);
    let mut out = Vec::with_capacity(per.first_len());
    // A lane the first record lacks: the phase sequences differ, said once the first
    // record's lanes are all checked (a boundary of one of them is reported first).
    let mut lacking = false;
    walk_lanes(&per, segment_lane, |lane_arm, all| {
        let lane = all[0];
        if lane.is_empty() {
            lacking = true;
            return Ok(());
        }
        let same_phases = |l: &[&Segment]| l.len() == lane.len() && l.iter().zip(lane).all(|(a, b)| a.phase == b.phase);
        if !all.iter().all(|l| same_phases(l)) {
            return Err("phase sequences differ".to_owned());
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
                arm: lane_arm.map(str::to_owned),
            });
        }
        Ok(())
    })?;
    if lacking {
        return Err("phase sequences differ".into());
    }
    Ok(out)
}

fn events(rs: &[Record], tol: i64) -> Result<Vec<Event>, String> {
    // Within a lane, events in frame order.
    let per = SortedLanes::new(rs, |r| &r.events, event_lane, |a, b| a.frame.cmp(&b.frame));
    let mut out = Vec::with_capacity(per.first_len());
    walk_lanes(&per, event_lane, |_, all| {
        let proto = all.iter().find(|l| !l.is_empty()).copied().unwrap_or_default();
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
        Ok(())
    })?;
    // In frame order, as an annotator's record lists them.
    out.sort_by(|a, b| (a.frame, &a.kind, &a.arm).cmp(&(b.frame, &b.kind, &b.arm)));
    Ok(out)
}

#[cfg(test)]
#[path = "final_label_tests.rs"]
mod tests;
