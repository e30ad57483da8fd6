//! Episode checks (tier 0): automated findings about an episode's recording, made before any
//! human looks at it. Each check is a pure function of the episode's timestamps, frame bytes
//! or samples and the protocol's thresholds ([`CheckThresholds`], versioned with the
//! protocol), and returns [`Flag`]s with where (camera or stream, frames on the reference
//! camera's timeline), the measured value, the threshold and a sentence. `workflow::checks`
//! loads the media and stores the flags; `docs/checks.md` describes every check.

pub use super::check_frames::{FrameStats, black_flags, blur_flags, frame_stats};
pub use super::check_signals::{ft_flags, joint_limit_flags};
pub use super::check_thresholds::CheckThresholds;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The checks' version: stored with every episode's result, so that a new version re-checks
/// every episode in the background.
pub const CHECK_VERSION: i64 = 3;

/// How serious a finding is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// Worth knowing (a short freeze).
    Info,
    /// Look at it before trusting the labels (dropped frames, a joint at its limit).
    Warn,
    /// Unusable: kept out of assignments and exports until a lead decides.
    Exclude,
}

impl Severity {
    /// As stored.
    pub fn as_str(self) -> &'static str {
        match self {
            Severity::Info => "info",
            Severity::Warn => "warn",
            Severity::Exclude => "exclude",
        }
    }
}

/// One finding.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Flag {
    /// `dropped_frames`, `clock_offset`, `blur`, `frozen_frames`, `joint_limit`, `ft_spike`,
    /// `ft_jump`, `ft_saturation`, `ft_frozen`, `ft_drift`, `gripper_mismatch`, `gripper_chatter`, `outlier`.
    pub code: String,
    pub severity: Severity,
    /// The camera it is about.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<String>,
    /// The stream it is about.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stream: Option<String>,
    /// The stream's channel (a joint's name).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub channel: Option<String>,
    /// First reference frame it concerns.
    pub start_frame: i64,
    /// Last reference frame it concerns (inclusive).
    pub end_frame: i64,
    /// What was measured (frames missing, run length, margin in rad, newtons, …).
    pub value: f64,
    /// The threshold it was held against.
    pub threshold: f64,
    /// In words.
    pub detail: String,
}

/// Maps a time to the reference frame nearest to it (frames on the reference timeline).
pub trait ToFrame {
    /// The reference frame nearest to `t_ns`.
    fn frame_at(&self, t_ns: i64) -> i64;
}

impl ToFrame for [i64] {
    fn frame_at(&self, t_ns: i64) -> i64 {
        let i = self.partition_point(|&t| t < t_ns);
        let pick = match (i.checked_sub(1), self.get(i)) {
            (Some(p), Some(&n)) if t_ns - self[p] <= n - t_ns => p,
            (Some(p), None) => p,
            _ => i,
        };
        i64::try_from(pick).unwrap_or(i64::MAX)
    }
}

/// Dropped frames of one camera from its frame times: every interval over `gap_periods`
/// nominal periods (the median interval) is a gap missing round(gap / period) − 1 frames;
/// one flag per gap, at the reference frames around it. The detail gives the camera's jitter
/// without the gaps, which would otherwise inflate it.
pub fn dropped_frames(camera: &str, times: &[i64], reference: &[i64], t: &CheckThresholds) -> Vec<Flag> {
    let Some(period) = median_interval(times) else { return Vec::new() };
    let limit = period as f64 * t.gap_periods;
    let steady: Vec<f64> =
        times.windows(2).map(|w| (w[1] - w[0]) as f64).filter(|d| *d <= limit).map(|d| d - period as f64).collect();
    let jitter_ms = (steady.iter().map(|d| d * d).sum::<f64>() / steady.len().max(1) as f64).sqrt() / 1e6;
    let mut out = Vec::new();
    for w in times.windows(2) {
        let gap = (w[1] - w[0]) as f64;
        if gap <= limit {
            continue;
        }
        let missing = (gap / period as f64).round() - 1.0;
        let (a, b) = (reference.frame_at(w[0]), reference.frame_at(w[1]));
        out.push(Flag {
            code: "dropped_frames".into(),
            severity: Severity::Warn,
            camera: Some(camera.to_owned()),
            stream: None,
            channel: None,
            start_frame: a,
            end_frame: b,
            value: missing.max(1.0),
            threshold: t.gap_periods,
            detail: format!(
                "{camera}: {} frame{} missing between frames {a} and {b} ({:.1} ms gap, {:.1} periods; jitter without gaps {jitter_ms:.2} ms)",
                missing.max(1.0),
                if missing > 1.0 { "s" } else { "" },
                gap / 1e6,
                gap / period as f64
            ),
        });
    }
    out
}

/// Runs of identical consecutive frames (the same bytes: a frozen or dead camera) of at least
/// `frozen_frames`; `same[j]` says camera frame `j` equals frame `j − 1`, `ref_of[j]` is its
/// reference frame. A run over `frozen_exclude_share` of the episode excludes it.
pub fn frozen_frames(camera: &str, same: &[bool], ref_of: &[i64], t: &CheckThresholds) -> Vec<Flag> {
    let mut out = Vec::new();
    let mut start = 0;
    for j in 1..=same.len() {
        if j < same.len() && same[j] {
            continue;
        }
        let run = j - start;
        if run >= t.frozen_frames.max(2) {
            let share = run as f64 / same.len().max(1) as f64;
            let (a, b) = (ref_of.get(start).copied().unwrap_or(0), ref_of.get(j - 1).copied().unwrap_or(0));
            out.push(Flag {
                code: "frozen_frames".into(),
                severity: if share > t.frozen_exclude_share { Severity::Exclude } else { Severity::Info },
                camera: Some(camera.to_owned()),
                stream: None,
                channel: None,
                start_frame: a,
                end_frame: b,
                value: run as f64,
                threshold: t.frozen_frames as f64,
                detail: format!(
                    "{camera}: {run} identical frames in a row (frames {a}–{b}, {:.0}% of the episode)",
                    share * 100.0
                ),
            });
        }
        start = j;
    }
    out
}

/// The median interval of increasing times, ns (none for fewer than two).
pub fn median_interval(times: &[i64]) -> Option<i64> {
    let mut d: Vec<i64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return None;
    }
    d.sort_unstable();
    Some(d[d.len() / 2].max(1))
}

#[cfg(test)]
#[path = "checks_tests.rs"]
mod tests;
