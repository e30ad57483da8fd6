//! The built-in detectors (issue 11, part 2): contact events, phases and success from an
//! episode's signals, written as pre-labels (sources `cairn.contact`, `cairn.phases`,
//! `cairn.success`). Pure functions over sampled signals; `workflow::detect` reads the media
//! and stores the results.

pub mod contact;
pub mod effort;
pub mod episode;
pub mod evaluate;
pub mod features;
pub mod hmm;
pub mod place;
pub mod savgol;
pub mod success;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The detectors' version: stored with each result, so that a new version re-runs them.
/// 2: phases from joint efforts without a wrist sensor, and the place rule on success.
pub const DETECT_VERSION: i64 = 2;

/// Pre-label sources of the detectors.
pub const SOURCE_CONTACT: &str = "cairn.contact";
pub const SOURCE_PHASES: &str = "cairn.phases";
pub const SOURCE_SUCCESS: &str = "cairn.success";

/// One signal: sample times (ns, increasing) and one value per sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    pub times: Vec<i64>,
    pub values: Vec<f64>,
}

impl Series {
    /// The value of the sample nearest to `t_ns` (ties to the earlier), if any.
    pub fn at(&self, t_ns: i64) -> Option<f64> {
        let i = self.times.partition_point(|&t| t < t_ns);
        let pick = match (i.checked_sub(1), self.times.get(i)) {
            (Some(p), Some(&n)) if t_ns - self.times[p] <= n - t_ns => p,
            (Some(p), None) => p,
            _ => i,
        };
        self.values.get(pick).copied()
    }
}

/// What one arm's streams give the detectors; any part may be missing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ArmSignals {
    /// `left` / `right` for a lane of a bimanual protocol, else none.
    pub arm: Option<String>,
    /// Force magnitude |(fx, fy, fz)| of the wrist F/T sensor, N.
    pub force: Option<Series>,
    /// Measured gripper opening (any unit; larger is more open).
    pub opening: Option<Series>,
    /// Commanded gripper opening, same unit.
    pub command: Option<Series>,
    /// Joint positions of the arm (without the gripper): times and one row per sample.
    pub joints: Option<(Vec<i64>, Vec<Vec<f64>>)>,
    /// Joint efforts of the arm (without the gripper), the same joints as `joints` in the
    /// same order: times and one row per sample (ALOHA's `effort`, N or N·m or a current).
    pub effort: Option<(Vec<i64>, Vec<Vec<f64>>)>,
}

/// The detectors' parameters, per protocol version (defaults per task type; versions saved
/// before detectors existed read as the defaults of their task type).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorParams {
    /// Savitzky–Golay window of the force magnitude, samples (odd; 7).
    pub savgol_window: usize,
    /// Savitzky–Golay polynomial order (2).
    pub savgol_order: usize,
    /// Smoothed |F| above which contact starts, N (2.0; insertion 0.5).
    pub force_onset_n: f64,
    /// Samples |F| must stay above the onset for a stable grasp (10; insertion 20).
    pub force_stable_samples: usize,
    /// Smoothed |F| below which a held object counts as released, N (0.5).
    pub force_release_n: f64,
    /// Gripper speed below which the fingers count as stalled, in shares of the gripper's
    /// range per second (0.05).
    pub stall_speed: f64,
    /// Seconds the fingers must stay stalled on something for a grasp (0.05).
    pub stall_secs: f64,
    /// Command beyond the measured opening, in shares of the range, that counts as squeezing
    /// (a stable grasp) (0.1).
    pub squeeze_share: f64,
    /// Change of the held opening, in shares of the range, that counts as opening or losing
    /// the object (0.05).
    pub release_share: f64,
    /// Whether tier-2 annotators see detector output as suggestions (no: blind by default, so
    /// that agreement stays honest).
    pub suggestions_for_annotators: bool,
}

impl Default for DetectorParams {
    fn default() -> Self {
        DetectorParams {
            savgol_window: 7,
            savgol_order: 2,
            force_onset_n: 2.0,
            force_stable_samples: 10,
            force_release_n: 0.5,
            stall_speed: 0.05,
            stall_secs: 0.05,
            squeeze_share: 0.1,
            release_share: 0.05,
            suggestions_for_annotators: false,
        }
    }
}

impl DetectorParams {
    /// The defaults of a task type: insertion detects contact at 0.5 N over 20 samples.
    pub fn for_task(t: super::TaskType) -> DetectorParams {
        match t {
            super::TaskType::Insertion => {
                DetectorParams { force_onset_n: 0.5, force_stable_samples: 20, ..DetectorParams::default() }
            }
            _ => DetectorParams::default(),
        }
    }

    /// Checks values a lead saves; the first problem names its field.
    pub fn validate(&self) -> Result<(), super::FieldError> {
        let err =
            |f: &str, m: &str| Err(super::FieldError { field: format!("detectors.{f}").into(), message: m.into() });
        if self.savgol_window.is_multiple_of(2) || self.savgol_window < 3 || self.savgol_window > 101 {
            return err("savgol_window", "must be odd, 3 to 101");
        }
        if self.savgol_order >= self.savgol_window || self.savgol_order > 5 {
            return err("savgol_order", "must be below the window and at most 5");
        }
        for (f, v) in [
            ("force_onset_n", self.force_onset_n),
            ("force_release_n", self.force_release_n),
            ("stall_speed", self.stall_speed),
            ("stall_secs", self.stall_secs),
            ("squeeze_share", self.squeeze_share),
            ("release_share", self.release_share),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(f, "must be a positive number");
            }
        }
        if self.force_stable_samples == 0 || self.force_stable_samples > 10_000 {
            return err("force_stable_samples", "must be 1 to 10000");
        }
        Ok(())
    }
}

/// A detected contact event, at a time (mapped to a frame by the caller).
#[derive(Clone, Debug, PartialEq)]
pub struct TimedEvent {
    /// `first_contact`, `stable_grasp` or `release`.
    pub kind: &'static str,
    pub t_ns: i64,
    pub arm: Option<String>,
    /// 0–1.
    pub confidence: f64,
}
