//! View analytics of an assignment: which frames the annotate page displayed, how long the
//! annotator was active, playback speeds, seeks, time to first input. Merged from heartbeats;
//! the quality gates judge them.
//!
//! The page's word is checked against what the server saw before it counts: a displayed frame
//! counts only if the server delivered it to that user during the assignment
//! ([`intersect_ranges`] with the delivery log), and active time is bounded by the server's
//! own clock ([`credit_active`]). docs/gates.md says what is measured and what is trusted.

use super::validate::FieldError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// `displayed`'s schema: per camera name, a list of `[first, last]` pairs (utoipa would
/// describe `[i64; 2]` as a list of any length).
fn displayed_schema() -> utoipa::openapi::Object {
    use utoipa::openapi::schema::{AdditionalProperties, ArrayBuilder, ObjectBuilder, Type};
    let pair = ArrayBuilder::new()
        .items(
            ObjectBuilder::new()
                .schema_type(Type::Integer)
                .format(Some(utoipa::openapi::SchemaFormat::KnownFormat(utoipa::openapi::KnownFormat::Int64))),
        )
        .min_items(Some(2))
        .max_items(Some(2));
    ObjectBuilder::new()
        .additional_properties(Some(AdditionalProperties::RefOr(ArrayBuilder::new().items(pair).into())))
        .build()
}

/// `speeds`' schema: at most 32 playback speeds, each above 0 and at most 16.
fn speeds_schema() -> utoipa::openapi::schema::Array {
    use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Type};
    let speed = ObjectBuilder::new()
        .schema_type(Type::Number)
        .format(Some(utoipa::openapi::SchemaFormat::KnownFormat(utoipa::openapi::KnownFormat::Double)))
        .exclusive_minimum(Some(0.0))
        .maximum(Some(16.0));
    ArrayBuilder::new().items(speed).max_items(Some(MAX_SPEEDS)).build()
}

/// Most playback speeds in one heartbeat.
const MAX_SPEEDS: usize = 32;
/// Most seeks one heartbeat may report (a page sends one every few seconds).
const MAX_SEEKS: i64 = 10_000;
/// Most time to the first input, ms: a day.
const MAX_FIRST_INPUT_MS: i64 = 86_400_000;

/// One heartbeat from the annotate page: what happened since the previous one.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Heartbeat {
    /// Per camera, inclusive frame ranges `[first, last]` displayed since the last heartbeat.
    #[serde(default)]
    #[schema(schema_with = displayed_schema)]
    pub displayed: BTreeMap<String, Vec<[i64; 2]>>,
    /// Active time since the last heartbeat, ms (idle periods excluded by the page), 0–600000.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 600000)]
    pub active_ms: i64,
    /// Playback speeds used since the last heartbeat: at most 32, each above 0 and at most 16.
    #[serde(default)]
    #[schema(schema_with = speeds_schema)]
    pub speeds: Vec<f64>,
    /// Seeks (jumps other than single steps and playback) since the last heartbeat, 0–10000.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 10000)]
    pub seeks: i64,
    /// Time from opening the page to the first input, ms (sent once), 0 to a day.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 86400000)]
    pub first_input_ms: Option<i64>,
    /// Active time since the last heartbeat per annotation type, ms (`domain::effort`).
    #[serde(default)]
    pub type_ms: super::effort::TypeTimes,
}

impl Heartbeat {
    /// Checks a heartbeat against the episode it reports on: cameras it has, frame ranges
    /// inside them, plausible times, speeds and counts. The first problem names its field.
    pub fn check(&self, e: &super::EpisodeDetail) -> Result<(), FieldError> {
        let err = |field: String, message: String| FieldError { field: field.into(), message };
        for (cam, ranges) in &self.displayed {
            let Some(c) = e.cameras.iter().find(|c| &c.name == cam) else {
                return Err(err(format!("displayed.{cam}"), "no such camera".into()));
            };
            if ranges.len() > 10_000 {
                return Err(err(format!("displayed.{cam}"), "too many ranges in one heartbeat".into()));
            }
            for (i, [a, b]) in ranges.iter().enumerate() {
                if *a < 0 || a > b || *b >= c.frame_count {
                    return Err(err(
                        format!("displayed.{cam}[{i}]"),
                        format!("must be [first, last] with 0 <= first <= last < {}", c.frame_count),
                    ));
                }
            }
        }
        if !(0..=600_000).contains(&self.active_ms) {
            return Err(FieldError::new("active_ms", "must be between 0 and 600000 per heartbeat"));
        }
        if self.speeds.iter().any(|s| !(s.is_finite() && *s > 0.0 && *s <= 16.0)) || self.speeds.len() > MAX_SPEEDS {
            return Err(FieldError::new("speeds", "at most 32 playback speeds, each above 0 and at most 16"));
        }
        if !(0..=MAX_SEEKS).contains(&self.seeks) {
            return Err(FieldError::new("seeks", "must be between 0 and 10000 per heartbeat"));
        }
        if self.first_input_ms.is_some_and(|t| !(0..=MAX_FIRST_INPUT_MS).contains(&t)) {
            return Err(FieldError::new("first_input_ms", "must be between 0 and 86400000 (a day)"));
        }
        self.type_ms.check()
    }
}

/// Everything recorded for an assignment so far.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ViewStats {
    /// Per camera, merged inclusive ranges of displayed frames, sorted.
    pub displayed: BTreeMap<String, Vec<[i64; 2]>>,
    /// Total active time, ms.
    pub active_ms: i64,
    /// Distinct playback speeds used, sorted.
    pub speeds: Vec<f64>,
    /// Total seeks.
    pub seeks: i64,
    /// Time to first input, ms.
    pub first_input_ms: Option<i64>,
    /// Heartbeats received.
    pub heartbeats: i64,
    /// Active time per annotation type, ms; together at most `active_ms`.
    pub type_ms: super::effort::TypeTimes,
}

/// Merges inclusive ranges: overlapping and adjacent ranges become one; the result is sorted.
pub fn merge_ranges(mut ranges: Vec<[i64; 2]>) -> Vec<[i64; 2]> {
    ranges.sort_unstable();
    let mut out: Vec<[i64; 2]> = Vec::with_capacity(ranges.len());
    for r in ranges {
        match out.last_mut() {
            Some(last) if r[0] <= last[1] + 1 => last[1] = last[1].max(r[1]),
            _ => out.push(r),
        }
    }
    out
}

/// The frames in both `a` and `b` (each merged and sorted, as [`merge_ranges`] returns).
pub fn intersect_ranges(a: &[[i64; 2]], b: &[[i64; 2]]) -> Vec<[i64; 2]> {
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < a.len() && j < b.len() {
        let (lo, hi) = (a[i][0].max(b[j][0]), a[i][1].min(b[j][1]));
        if lo <= hi {
            out.push([lo, hi]);
        }
        // Drop whichever ends first; the other may still overlap the next one.
        if a[i][1] < b[j][1] { i += 1 } else { j += 1 }
    }
    out
}

/// Slack of the server-side bound on active time, ms: heartbeats arrive later or sooner than
/// the page sent them (network, a busy server), so a page that counted honestly may claim a
/// little more than the server saw pass between two arrivals. Granted once per assignment,
/// not per heartbeat, so many quick heartbeats cannot add it up.
pub const ACTIVE_SLACK_MS: i64 = 2_000;

/// The active time a heartbeat is credited with: what it claims, but no more than the server's
/// clock saw pass since the previous heartbeat (or the assignment's start), and never so much
/// that the assignment's total exceeds the time since its start. Both bounds carry
/// [`ACTIVE_SLACK_MS`]. `credited_ms` is what earlier heartbeats were credited with.
pub fn credit_active(claimed_ms: i64, now_ms: i64, started_ms: i64, previous_ms: Option<i64>, credited_ms: i64) -> i64 {
    let since_previous = now_ms - previous_ms.unwrap_or(started_ms).max(started_ms) + ACTIVE_SLACK_MS;
    let left_in_assignment = now_ms - started_ms + ACTIVE_SLACK_MS - credited_ms;
    claimed_ms.min(since_previous).min(left_in_assignment).max(0)
}

impl ViewStats {
    /// Adds a heartbeat, with the active time the server credits it ([`credit_active`]) in
    /// place of the time it claims.
    pub fn add(&mut self, hb: &Heartbeat, credited_ms: i64) {
        for (cam, ranges) in &hb.displayed {
            let entry = self.displayed.entry(cam.clone()).or_default();
            entry.extend(ranges.iter().copied());
            *entry = merge_ranges(std::mem::take(entry));
        }
        // Saturating: totals are bounded per heartbeat, not in number of heartbeats.
        self.active_ms = self.active_ms.saturating_add(credited_ms);
        for s in &hb.speeds {
            if !self.speeds.iter().any(|x| (x - s).abs() < 1e-9) {
                self.speeds.push(*s);
            }
        }
        self.speeds.sort_by(f64::total_cmp);
        self.seeks = self.seeks.saturating_add(hb.seeks);
        if self.first_input_ms.is_none() {
            self.first_input_ms = hb.first_input_ms;
        }
        self.heartbeats = self.heartbeats.saturating_add(1);
        self.type_ms.add_capped(&hb.type_ms, self.active_ms);
    }

    /// Fraction of `frames` frames of `camera` displayed at least once.
    pub fn coverage(&self, camera: &str, frames: i64) -> f64 {
        if frames <= 0 {
            return 0.0;
        }
        let shown: i64 = self
            .displayed
            .get(camera)
            .map_or(0, |r| r.iter().map(|[a, b]| b.min(&(frames - 1)) - a.max(&0) + 1).filter(|n| *n > 0).sum());
        shown as f64 / frames as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_merge_when_they_overlap_or_touch() {
        assert_eq!(merge_ranges(vec![[5, 9], [0, 3], [4, 4], [20, 30], [25, 26]]), vec![[0, 9], [20, 30]]);
        assert_eq!(merge_ranges(vec![]), Vec::<[i64; 2]>::new());
    }

    #[test]
    fn intersection_keeps_only_frames_in_both() {
        assert_eq!(intersect_ranges(&[[0, 10], [20, 30]], &[[5, 25]]), vec![[5, 10], [20, 25]]);
        assert_eq!(intersect_ranges(&[[0, 99]], &[[0, 15], [16, 31], [64, 79]]), vec![[0, 15], [16, 31], [64, 79]]);
        assert_eq!(intersect_ranges(&[[0, 4]], &[[5, 9]]), Vec::<[i64; 2]>::new());
        assert_eq!(intersect_ranges(&[[3, 3]], &[[0, 9]]), vec![[3, 3]]);
        assert_eq!(intersect_ranges(&[], &[[0, 9]]), Vec::<[i64; 2]>::new());
    }

    #[test]
    fn active_time_is_bounded_by_the_servers_clock() {
        let start = 1_000_000;
        // An honest page: 5 s heartbeats claiming at most what passed.
        assert_eq!(credit_active(5_000, start + 5_000, start, None, 0), 5_000);
        assert_eq!(credit_active(5_100, start + 10_000, start, Some(start + 5_000), 5_000), 5_100);
        // A claim of 90 s a moment after the assignment started gets the moment and the slack.
        assert_eq!(credit_active(90_000, start + 5, start, None, 0), 5 + ACTIVE_SLACK_MS);
        // Many quick heartbeats cannot pile up the slack: the total stays within the elapsed
        // time plus one slack.
        let (mut credited, mut previous) = (0, None);
        for k in 1..=100 {
            let now = start + 10 * k;
            credited += credit_active(60_000, now, start, previous, credited);
            previous = Some(now);
        }
        assert_eq!(credited, 1_000 + ACTIVE_SLACK_MS);
        // Idle time is not claimed back at once beyond the wall clock either: 60 s passed.
        assert_eq!(credit_active(600_000, start + 60_000, start, Some(start + 1_000), 1_000), 59_000 + ACTIVE_SLACK_MS);
        // A clock that went backwards credits nothing rather than a negative time.
        assert_eq!(credit_active(1_000, start - 10_000, start, None, 0), 0);
    }

    #[test]
    fn coverage_counts_each_frame_once() {
        let mut v = ViewStats::default();
        let hb = |r: Vec<[i64; 2]>| Heartbeat {
            displayed: BTreeMap::from([("front".to_owned(), r)]),
            active_ms: 1000,
            ..Default::default()
        };
        v.add(&hb(vec![[0, 24], [50, 59]]), 1000);
        v.add(&hb(vec![[20, 29], [90, 99]]), 1000);
        // Frames 0–29, 50–59, 90–99: 50 of 100, whatever the repeats.
        assert_eq!(v.coverage("front", 100), 0.5);
        assert_eq!(v.coverage("wrist", 100), 0.0);
        assert_eq!((v.active_ms, v.heartbeats), (2000, 2));
    }
}
