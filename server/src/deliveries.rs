//! Which camera frames the server delivered to whom: the evidence behind the view-coverage gate.
//!
//! The annotate page reports the frames it displayed; a frame counts only if this log shows the
//! server sent it (alone or in a run) to the same user for the same episode since their
//! assignment on it began ([`Deliveries::forget`] is called when the assignment is created). A
//! script that never fetches frames therefore covers nothing, whatever its heartbeats say.
//!
//! The log lives in memory: it is evidence for the next heartbeat, which stores the checked
//! frames durably. A restart loses only the frames delivered since each assignment's last
//! heartbeat (the page sends one every 5 s). It is bounded: at most [`MAX_VIEWERS`] (user,
//! episode) pairs, the least recently served dropped first, and per camera merged ranges.

use crate::domain::views::{intersect_ranges, merge_ranges};
use std::collections::{BTreeMap, HashMap};
use std::sync::Mutex;

/// How many (user, episode) pairs the log keeps; far above the annotators working at once.
pub const MAX_VIEWERS: usize = 10_000;

/// Per camera, the merged inclusive frame ranges delivered.
type Ranges = BTreeMap<String, Vec<[i64; 2]>>;

#[derive(Default)]
struct Entry {
    ranges: Ranges,
    /// Recency for eviction: a counter, not a time (no clock read on the frame path).
    touched: u64,
}

/// The delivery log of this process (shared by every request through `AppState`).
#[derive(Default)]
pub struct Deliveries {
    inner: Mutex<Log>,
}

#[derive(Default)]
struct Log {
    entries: HashMap<(i64, i64), Entry>,
    tick: u64,
}

impl Deliveries {
    /// Records that frames `first..=last` of `camera` of `episode` were sent to `user`.
    pub fn record(&self, user: i64, episode: i64, camera: &str, first: i64, last: i64) {
        if first > last {
            return;
        }
        let mut log = self.inner.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        log.tick += 1;
        let tick = log.tick;
        if log.entries.len() >= MAX_VIEWERS && !log.entries.contains_key(&(user, episode)) {
            // Evict the least recently served pair. A linear scan, but only when the log is
            // full, which needs 10 000 pairs served since their assignments began.
            if let Some(oldest) = log.entries.iter().min_by_key(|(_, e)| e.touched).map(|(k, _)| *k) {
                log.entries.remove(&oldest);
            }
        }
        let entry = log.entries.entry((user, episode)).or_default();
        entry.touched = tick;
        if !entry.ranges.contains_key(camera) {
            entry.ranges.insert(camera.to_owned(), Vec::new());
        }
        let Some(ranges) = entry.ranges.get_mut(camera) else { return };
        insert_range(ranges, first, last);
    }

    /// Of the frames `claimed` (per camera, merged), those the log shows delivered to `user`.
    pub fn confirm(&self, user: i64, episode: i64, claimed: &Ranges) -> Ranges {
        let log = self.inner.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let Some(entry) = log.entries.get(&(user, episode)) else {
            return Ranges::new();
        };
        claimed
            .iter()
            .filter_map(|(camera, want)| {
                let got = entry.ranges.get(camera)?;
                let both = intersect_ranges(&merge_ranges(want.clone()), got);
                (!both.is_empty()).then(|| (camera.clone(), both))
            })
            .collect()
    }

    /// Forgets what `user` was sent of `episode`: called when their assignment on it begins, so
    /// frames fetched before it (browsing the episode) do not count for it.
    pub fn forget(&self, user: i64, episode: i64) {
        let mut log = self.inner.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        log.entries.remove(&(user, episode));
    }
}

/// Adds `[first, last]` to `ranges` (sorted, merged) in place, keeping them so: a frame
/// already covered (the usual case on the frame path) changes nothing and allocates nothing.
fn insert_range(ranges: &mut Vec<[i64; 2]>, first: i64, last: i64) {
    // The ranges that overlap or touch the new one are the run `i..j`.
    let i = ranges.partition_point(|r| r[1].saturating_add(1) < first);
    let j = i + ranges[i..].partition_point(|r| r[0] <= last.saturating_add(1));
    if i == j {
        ranges.insert(i, [first, last]);
        return;
    }
    ranges[i] = [ranges[i][0].min(first), ranges[j - 1][1].max(last)];
    ranges.drain(i + 1..j);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn claim(ranges: &[[i64; 2]]) -> Ranges {
        Ranges::from([("front".to_owned(), ranges.to_vec())])
    }

    #[test]
    fn only_delivered_frames_are_confirmed() {
        let log = Deliveries::default();
        assert_eq!(log.confirm(1, 7, &claim(&[[0, 29]])), Ranges::new(), "nothing sent, nothing counts");
        log.record(1, 7, "front", 0, 15);
        log.record(1, 7, "front", 16, 19);
        log.record(1, 7, "front", 25, 29);
        log.record(1, 7, "wrist", 0, 29);
        assert_eq!(log.confirm(1, 7, &claim(&[[0, 29]])), claim(&[[0, 19], [25, 29]]));
        // Another user, another episode: nothing.
        assert_eq!(log.confirm(2, 7, &claim(&[[0, 29]])), Ranges::new());
        assert_eq!(log.confirm(1, 8, &claim(&[[0, 29]])), Ranges::new());
        // Out-of-order runs merge.
        log.record(1, 7, "front", 20, 24);
        assert_eq!(log.confirm(1, 7, &claim(&[[0, 29]])), claim(&[[0, 29]]));
        log.forget(1, 7);
        assert_eq!(log.confirm(1, 7, &claim(&[[0, 29]])), Ranges::new(), "forgotten at a new assignment");
    }

    #[test]
    fn inserting_in_place_agrees_with_merging() {
        let mut rng = crate::demo::Rng::new(3);
        let (mut ranges, mut all) = (Vec::new(), Vec::new());
        for _ in 0..2000 {
            let first = (rng.unit() * 500.0) as i64;
            let last = first + (rng.unit() * 6.0) as i64;
            insert_range(&mut ranges, first, last);
            all.push([first, last]);
            assert_eq!(ranges, merge_ranges(all.clone()));
        }
    }

    #[test]
    fn the_log_is_bounded_and_drops_the_least_recent() {
        let log = Deliveries::default();
        for episode in 0..MAX_VIEWERS as i64 {
            log.record(1, episode, "front", 0, 0);
        }
        log.record(1, 0, "front", 1, 1); // episode 0 is now the most recent
        log.record(2, 0, "front", 0, 0); // full: drops episode 1, the least recent
        assert_eq!(log.inner.lock().expect("lock").entries.len(), MAX_VIEWERS);
        assert!(!log.confirm(1, 0, &claim(&[[0, 1]])).is_empty());
        assert!(log.confirm(1, 1, &claim(&[[0, 0]])).is_empty());
        assert!(!log.confirm(2, 0, &claim(&[[0, 0]])).is_empty());
    }
}
