//! Detector output against human final labels (`cairn detect --evaluate`): the share of
//! human events with a detector event of the same type and arm within the event tolerance
//! (±5 frames), of human phase boundaries (the start of every segment but a lane's first) with
//! the detector's start of the same phase within the boundary tolerance (±3), and success
//! accuracy.

use crate::domain::annotation::{Event, Segment};

/// Counts over the episodes compared.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Score {
    pub episodes: usize,
    pub events: usize,
    pub events_within: usize,
    pub boundaries: usize,
    pub boundaries_within: usize,
    pub success: usize,
    pub success_right: usize,
}

impl Score {
    /// Adds another episode's counts.
    pub fn add(&mut self, o: Score) {
        self.episodes += o.episodes;
        self.events += o.events;
        self.events_within += o.events_within;
        self.boundaries += o.boundaries;
        self.boundaries_within += o.boundaries_within;
        self.success += o.success;
        self.success_right += o.success_right;
    }
}

/// What the detectors said about one episode.
pub struct Detected<'a> {
    pub events: &'a [Event],
    pub segments: &'a [Segment],
    pub success: Option<bool>,
}

/// One episode: the human final label's events, segments and success against the detectors'.
pub fn compare(
    human_events: &[Event],
    human_segments: &[Segment],
    human_success: bool,
    d: &Detected,
    event_frames: i64,
    boundary_frames: i64,
) -> Score {
    let mut s = Score { episodes: 1, ..Score::default() };
    for e in human_events {
        s.events += 1;
        let near =
            d.events.iter().filter(|x| x.kind == e.kind && x.arm == e.arm).map(|x| (x.frame - e.frame).abs()).min();
        s.events_within += usize::from(near.is_some_and(|n| n <= event_frames));
    }
    let mut lanes: Vec<Option<&str>> = human_segments.iter().map(|x| x.arm.as_deref()).collect();
    lanes.sort_unstable();
    lanes.dedup();
    for lane in lanes {
        let mut mine: Vec<&Segment> = human_segments.iter().filter(|x| x.arm.as_deref() == lane).collect();
        mine.sort_by_key(|x| x.start_frame);
        for h in mine.iter().skip(1) {
            s.boundaries += 1;
            let near = d
                .segments
                .iter()
                .filter(|x| x.phase == h.phase && x.arm.as_deref() == lane)
                .map(|x| (x.start_frame - h.start_frame).abs())
                .min();
            s.boundaries_within += usize::from(near.is_some_and(|n| n <= boundary_frames));
        }
    }
    if let Some(call) = d.success {
        s.success += 1;
        s.success_right += usize::from(call == human_success);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(kind: &str, frame: i64) -> Event {
        Event { kind: kind.into(), frame, arm: None }
    }

    fn seg(phase: &str, a: i64, b: i64) -> Segment {
        Segment { phase: phase.into(), start_frame: a, end_frame: b, arm: None }
    }

    #[test]
    fn counts_within_tolerance_by_type_and_phase() {
        let human = [ev("first_contact", 10), ev("release", 50)];
        let segs = [seg("reach", 0, 10), seg("grasp", 10, 30), seg("place", 30, 60)];
        let found_ev = [ev("first_contact", 15), ev("release", 56), ev("stable_grasp", 12)];
        let found_seg = [seg("reach", 0, 13), seg("grasp", 13, 34), seg("place", 34, 60)];
        let d = Detected { events: &found_ev, segments: &found_seg, success: Some(false) };
        let s = compare(&human, &segs, true, &d, 5, 3);
        assert_eq!((s.events, s.events_within), (2, 1), "15 is within 5 of 10, 56 is not within 5 of 50");
        assert_eq!((s.boundaries, s.boundaries_within), (2, 1), "13 vs 10 within 3; 34 vs 30 not");
        assert_eq!((s.success, s.success_right), (1, 0));
    }
}
