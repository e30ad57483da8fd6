//! The episode checks' thresholds: part of the protocol (`Protocol.checks`, versioned with it),
//! every field with a default so that protocols saved before a check existed load unchanged.
//! [`FIELDS`] lists them with a label and a hint for the protocol page's form; `docs/checks.md`
//! explains each.

use super::FieldError;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The checks' thresholds (defaults as documented in `docs/checks.md`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CheckThresholds {
    /// An interval over this many nominal periods is a gap (1.5).
    pub gap_periods: f64,
    /// Identical (or black) consecutive frames counted as frozen from this many on (5).
    pub frozen_frames: usize,
    /// Share of the episode frozen or black that excludes it (0.5).
    pub frozen_exclude_share: f64,
    /// A frame whose mean luma (0–255) is at most this, with a spread at most `black_std`, is black (20).
    pub black_luma: f64,
    /// Largest luma standard deviation of a black frame (6).
    pub black_std: f64,
    /// A joint this close to its limit, rad (0.1).
    pub joint_margin_rad: f64,
    /// A force magnitude jump between consecutive samples larger than this is a spike, N (30).
    pub ft_spike_n: f64,
    /// A step of the force magnitude that holds (levels before and after differ), N (15).
    pub ft_jump_n: f64,
    /// Samples flat at a channel's extreme that make a saturation (10).
    pub ft_saturation_samples: usize,
    /// Seconds a force/torque channel may hold one exact value before it counts as frozen (0.5).
    pub ft_frozen_secs: f64,
    /// A force channel's bias drift between the quiet start and end of the episode, N (2).
    pub ft_drift_n: f64,
    /// The same for torque channels, N·m (0.2).
    pub ft_drift_nm: f64,
    /// Length of the quiet windows at both ends compared for drift, s (0.5).
    pub ft_quiet_secs: f64,
    /// Camera clock offset tolerated against the joint stream, ms: 50 for software
    /// timestamps, 10 for hardware ones (ROS's ApproximateTimeSynchronizer figures).
    pub clock_slop_ms: f64,
    /// Largest lag searched, ms (500).
    pub clock_max_lag_ms: f64,
    /// Least normalized cross-correlation at the peak for an offset to count (0.5).
    pub clock_min_corr: f64,
    /// A frame whose Laplacian variance is under this share of its camera's median is blurred (0.6,
    /// at the checks' measuring scale of 80 px: `workflow::check_media::MEASURE_WIDTH`).
    pub blur_ratio: f64,
    /// Blurred frames in a row that make a finding (3).
    pub blur_frames: usize,
    /// Measured gripper more closed than commanded by this share of the commanded range (0.25).
    pub gripper_mismatch: f64,
    /// For at least this long, s (0.5).
    pub gripper_mismatch_secs: f64,
    /// Direction reversals of a gripper channel within `gripper_chatter_secs` that are chatter (4).
    pub gripper_chatter_reversals: usize,
    /// The chatter window, s (1).
    pub gripper_chatter_secs: f64,
    /// Least swing between reversals, share of the channel's range (0.1).
    pub gripper_chatter_swing: f64,
    /// Robust z (0.6745 · (x − median) / MAD) beyond which an episode is a batch outlier (3.5).
    pub outlier_z: f64,
    /// Checked episodes a batch needs before outliers are judged (8).
    pub outlier_min_batch: usize,
    /// Joint-space speed under which the robot counts as idle, rad/s (0.05).
    pub idle_speed: f64,
}

impl Default for CheckThresholds {
    fn default() -> Self {
        CheckThresholds {
            gap_periods: 1.5,
            frozen_frames: 5,
            frozen_exclude_share: 0.5,
            black_luma: 20.0,
            black_std: 6.0,
            joint_margin_rad: 0.1,
            ft_spike_n: 30.0,
            ft_jump_n: 15.0,
            ft_saturation_samples: 10,
            ft_frozen_secs: 0.5,
            ft_drift_n: 2.0,
            ft_drift_nm: 0.2,
            ft_quiet_secs: 0.5,
            clock_slop_ms: 50.0,
            clock_max_lag_ms: 500.0,
            clock_min_corr: 0.5,
            blur_ratio: 0.6,
            blur_frames: 3,
            gripper_mismatch: 0.25,
            gripper_mismatch_secs: 0.5,
            gripper_chatter_reversals: 4,
            gripper_chatter_secs: 1.0,
            gripper_chatter_swing: 0.1,
            outlier_z: 3.5,
            outlier_min_batch: 8,
            idle_speed: 0.05,
        }
    }
}

/// Every threshold as the protocol form shows it: (JSON name, label, hint).
pub const FIELDS: [(&str, &str, &str); 26] = [
    ("gap_periods", "Frame gap", "nominal periods that make a gap (1.5)"),
    ("frozen_frames", "Frozen run", "identical or black frames in a row (5)"),
    ("frozen_exclude_share", "Frozen excludes", "share of the episode frozen that excludes it (0.5)"),
    ("black_luma", "Black luma", "mean luma 0–255 at most (20)"),
    ("black_std", "Black spread", "luma standard deviation at most (6)"),
    ("joint_margin_rad", "Joint margin", "rad to a joint limit (0.1)"),
    ("ft_spike_n", "F/T spike", "N between two samples (30)"),
    ("ft_jump_n", "F/T jump", "N of a step that holds (15)"),
    ("ft_saturation_samples", "F/T saturation", "samples flat at the extreme (10)"),
    ("ft_frozen_secs", "F/T frozen", "s of one exact value (0.5)"),
    ("ft_drift_n", "Force drift", "N between the quiet start and end (2)"),
    ("ft_drift_nm", "Torque drift", "N·m between the quiet start and end (0.2)"),
    ("ft_quiet_secs", "Quiet window", "s at each end for the drift (0.5)"),
    ("clock_slop_ms", "Clock slop", "ms: 50 software timestamps, 10 hardware (50)"),
    ("clock_max_lag_ms", "Largest lag", "ms searched (500)"),
    ("clock_min_corr", "Offset confidence", "least correlation at the peak (0.5)"),
    ("blur_ratio", "Blur ratio", "Laplacian variance under this share of the median (0.6)"),
    ("blur_frames", "Blur run", "blurred frames in a row (3)"),
    ("gripper_mismatch", "Gripper mismatch", "share of the commanded range (0.25)"),
    ("gripper_mismatch_secs", "Mismatch time", "s (0.5)"),
    ("gripper_chatter_reversals", "Chatter reversals", "within the window (4)"),
    ("gripper_chatter_secs", "Chatter window", "s (1)"),
    ("gripper_chatter_swing", "Chatter swing", "share of the range per swing (0.1)"),
    ("outlier_z", "Outlier z", "robust z from the batch's median (3.5)"),
    ("outlier_min_batch", "Outlier batch", "checked episodes before outliers count (8)"),
    ("idle_speed", "Idle speed", "rad/s under which the robot is idle (0.05)"),
];

impl CheckThresholds {
    /// Every field as (JSON name, value), in [`FIELDS`] order.
    pub fn pairs(&self) -> Vec<(&'static str, f64)> {
        let v = serde_json::to_value(self).unwrap_or_default();
        FIELDS.iter().map(|(k, ..)| (*k, v.get(*k).and_then(serde_json::Value::as_f64).unwrap_or(f64::NAN))).collect()
    }

    /// These thresholds with the field `name` set from text; the error names `checks.<name>`.
    pub fn with(&self, name: &str, raw: &str) -> Result<CheckThresholds, FieldError> {
        let field = format!("checks.{name}");
        let bad = |m: String| FieldError { field: field.clone().into(), message: m };
        let mut v = serde_json::to_value(self).map_err(|e| bad(e.to_string()))?;
        let old = v.get(name).ok_or_else(|| bad("is not a check threshold".into()))?;
        let raw = raw.trim();
        let new = if old.is_u64() {
            serde_json::Value::from(raw.parse::<usize>().map_err(|_| bad(format!("{raw:?} is not a whole number")))?)
        } else {
            let x: f64 = raw.parse().map_err(|_| bad(format!("{raw:?} is not a valid number")))?;
            serde_json::Number::from_f64(x)
                .map(serde_json::Value::Number)
                .ok_or_else(|| bad("must be finite".into()))?
        };
        v[name] = new;
        serde_json::from_value(v).map_err(|e| bad(e.to_string()))
    }

    /// Checks the thresholds a lead wants to save; names `checks.<field>`.
    pub fn validate(&self) -> Result<(), FieldError> {
        let err = |f: &str, m: &str| Err(FieldError { field: format!("checks.{f}").into(), message: m.to_owned() });
        for (k, v) in self.pairs() {
            if !(v.is_finite() && v >= 0.0) {
                return err(k, "must be a number, 0 or more");
            }
        }
        for (k, v) in [
            ("frozen_exclude_share", self.frozen_exclude_share),
            ("blur_ratio", self.blur_ratio),
            ("clock_min_corr", self.clock_min_corr),
            ("gripper_mismatch", self.gripper_mismatch),
            ("gripper_chatter_swing", self.gripper_chatter_swing),
        ] {
            if v > 1.0 {
                return err(k, "is a share: between 0 and 1");
            }
        }
        if self.gap_periods <= 1.0 {
            return err("gap_periods", "must be above 1 period (every interval would be a gap)");
        }
        if !(self.clock_max_lag_ms > 0.0 && self.clock_max_lag_ms <= 5_000.0) {
            return err("clock_max_lag_ms", "must be above 0 and at most 5000 ms");
        }
        if self.ft_quiet_secs <= 0.0 || self.gripper_chatter_secs <= 0.0 {
            return err(
                if self.ft_quiet_secs <= 0.0 { "ft_quiet_secs" } else { "gripper_chatter_secs" },
                "must be above 0 s",
            );
        }
        if self.outlier_min_batch < 3 {
            return err("outlier_min_batch", "must be at least 3 episodes (a median of fewer says little)");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_old_protocol_reads_the_defaults_and_every_field_is_listed() {
        let old: CheckThresholds = serde_json::from_str(r#"{"gap_periods": 2.0}"#).expect("old");
        assert_eq!(old, CheckThresholds { gap_periods: 2.0, ..CheckThresholds::default() });
        let v = serde_json::to_value(CheckThresholds::default()).expect("json");
        assert_eq!(v.as_object().map(|o| o.len()), Some(FIELDS.len()), "every field on the form");
        assert!(CheckThresholds::default().pairs().iter().all(|(_, x)| x.is_finite()));
        assert_eq!(CheckThresholds::default().validate(), Ok(()));
    }

    #[test]
    fn a_field_set_from_text_and_bad_values_name_their_field() {
        let t = CheckThresholds::default();
        assert_eq!(t.with("clock_slop_ms", "10").expect("set").clock_slop_ms, 10.0);
        assert_eq!(t.with("blur_frames", " 4 ").expect("set").blur_frames, 4);
        let e = t.with("blur_frames", "2.5").expect_err("whole");
        assert_eq!(e.field, "checks.blur_frames");
        assert_eq!(t.with("nope", "1").expect_err("unknown").field, "checks.nope");
        let bad = t.with("blur_ratio", "1.5").expect("parses").validate().expect_err("share");
        assert_eq!(bad.field, "checks.blur_ratio");
        let bad = t.with("clock_slop_ms", "-1").expect("parses").validate().expect_err("negative");
        assert_eq!(bad.field, "checks.clock_slop_ms");
    }
}
