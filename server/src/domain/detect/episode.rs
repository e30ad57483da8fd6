//! All detectors on one episode: contact events per arm, then the phase model over the
//! per-frame features (the contact state among them), then success from both; frames on the
//! reference camera's timeline.

use super::contact::{self, Contacts};
use super::features::{self, Frame};
use super::hmm::{PhaseModel, runs};
use super::place::PlacePose;
use super::success::{self, ArmOutcome, SuccessCall};
use super::{ArmSignals, DetectorParams};
use crate::domain::annotation::{Event, Segment};
use crate::domain::checks::ToFrame;

/// What the detectors found on one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// Contact events with their confidence, by frame.
    pub events: Vec<(Event, f64)>,
    /// Phases with their confidence, per lane in order.
    pub segments: Vec<(Segment, f64)>,
    pub success: SuccessCall,
    /// Per lane, the frames' features (for fitting the phase model).
    pub features: Vec<(Option<String>, Vec<Frame>)>,
    /// Where the arms let go, when the call is a success (compared with the batch's after).
    pub place: Option<PlacePose>,
}

impl Detection {
    /// The contact detector's overall confidence: its least confident event (none: 0).
    pub fn contact_confidence(&self) -> f64 {
        self.events.iter().map(|e| e.1).fold(None, |a: Option<f64>, c| Some(a.map_or(c, |a| a.min(c)))).unwrap_or(0.0)
    }

    /// The phase detector's overall confidence: the mean over its segments.
    pub fn phase_confidence(&self) -> f64 {
        if self.segments.is_empty() {
            return 0.0;
        }
        self.segments.iter().map(|s| s.1).sum::<f64>() / self.segments.len() as f64
    }
}

/// Runs every detector on an episode's arms (one per lane). `model` gives the phase model of
/// a lane (none: no phases).
pub fn detect(
    arms: &[ArmSignals],
    reference: &[i64],
    p: &DetectorParams,
    model: impl Fn(Option<&str>) -> Option<PhaseModel>,
) -> Detection {
    let mut events = Vec::new();
    let mut segments = Vec::new();
    let mut feats = Vec::new();
    let mut per_arm: Vec<(Contacts, Option<i64>, Option<bool>, bool)> = Vec::new();
    for sig in arms {
        let c = contact::detect(sig, p);
        for e in &c.events {
            let ev = Event { kind: e.kind.to_owned(), frame: reference.frame_at(e.t_ns), arm: sig.arm.clone() };
            events.push((ev, e.confidence));
        }
        let f = features::frames(sig, &c, reference, p);
        let mut last_phase_ns = None;
        if let Some(m) = model(sig.arm.as_deref()).filter(|m| !m.phases.is_empty()) {
            let path = m.viterbi(&f);
            let lane = runs(&path);
            last_phase_ns = lane.last().filter(|_| lane.len() > 1).and_then(|r| reference.get(r.1 as usize).copied());
            for (state, start, end) in lane {
                let conf = state_confidence(&m, &f[start as usize..end as usize], state);
                let seg = Segment {
                    phase: m.phases[state].clone(),
                    start_frame: start,
                    end_frame: end,
                    arm: sig.arm.clone(),
                };
                segments.push((seg, conf));
            }
        }
        let ends_open = sig.opening.as_ref().and_then(|o| {
            let (lo, hi) = contact::gripper_range(o, sig.command.as_ref())?;
            o.values.last().map(|v| (v - lo) / (hi - lo) > 0.8)
        });
        feats.push((sig.arm.clone(), f));
        per_arm.push((c, last_phase_ns, ends_open, sig.command.is_some()));
    }
    events.sort_by_key(|(e, _)| (e.frame, e.arm.clone()));
    let outcomes: Vec<ArmOutcome> = arms
        .iter()
        .zip(&per_arm)
        .map(|(s, (c, l, o, k))| ArmOutcome {
            arm: s.arm.as_deref(),
            contacts: c,
            last_phase_ns: *l,
            ends_open: *o,
            closed_known: *k,
        })
        .collect();
    let success = success::call(&outcomes);
    let place = if success.success { place_pose(arms, &per_arm) } else { None };
    Detection { events, segments, success, features: feats, place }
}

/// The joints of every arm that held something, at its release, and their travel over the
/// episode: none if such an arm has no joints or no release.
fn place_pose(arms: &[ArmSignals], per_arm: &[(Contacts, Option<i64>, Option<bool>, bool)]) -> Option<PlacePose> {
    let mut out = PlacePose { pose: Vec::new(), travel: Vec::new() };
    for (sig, (c, ..)) in arms.iter().zip(per_arm) {
        let Some((_, until)) = c.held else { continue };
        let (t, q) = sig.joints.as_ref()?;
        let at = until?;
        let i = t.partition_point(|&x| x < at).min(t.len().checked_sub(1)?);
        out.pose.extend(&q[i]);
        for j in 0..q[i].len() {
            let (lo, hi) = q.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(r[j]), b.max(r[j])));
            out.travel.push(hi - lo);
        }
    }
    (!out.pose.is_empty()).then_some(out)
}

/// How clearly a segment's frames belong to its state: the mean over them of the state's
/// share of the emission likelihood among all states.
fn state_confidence(m: &PhaseModel, frames: &[Frame], state: usize) -> f64 {
    if frames.is_empty() {
        return 0.0;
    }
    let k = m.phases.len();
    let mut total = 0.0;
    for x in frames {
        let ll: Vec<f64> = (0..k).map(|s| m.log_emission(s, x)).collect();
        let top = ll.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let z: f64 = ll.iter().map(|l| (l - top).exp()).sum();
        total += (ll[state] - top).exp() / z;
    }
    (total / frames.len() as f64).clamp(0.0, 1.0)
}
