//! The episode checks on sensor streams: joints near the limits the file carries, and
//! force/torque spikes, jumps, saturation, frozen channels and bias drift. Pure functions over one stream's
//! samples (`times[i]`, `values[i][channel]`); frames are on the reference timeline.

use super::checks::{CheckThresholds, Flag, Severity, ToFrame};

/// One stream's samples as the checks read them.
pub struct Samples<'a> {
    /// The stream's name.
    pub name: &'a str,
    /// Channel names.
    pub channels: &'a [String],
    /// Sample times, ns.
    pub times: &'a [i64],
    /// Per sample, one value per channel.
    pub values: &'a [Vec<f64>],
}

fn flag(code: &str, severity: Severity, s: &Samples, channel: Option<&str>, frames: (i64, i64)) -> Flag {
    Flag {
        code: code.to_owned(),
        severity,
        camera: None,
        stream: Some(s.name.to_owned()),
        channel: channel.map(str::to_owned),
        start_frame: frames.0,
        end_frame: frames.1,
        value: 0.0,
        threshold: 0.0,
        detail: String::new(),
    }
}

/// Maximal runs of consecutive sample indices where `pred` holds: `(first, last)`.
fn runs(n: usize, pred: impl Fn(usize) -> bool) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for i in 0..=n {
        match (i < n && pred(i), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i - 1));
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// Joints closer to their limits than `joint_margin_rad`, per joint and run of samples: the
/// limits the file carries (`lower`, `upper`, one per channel).
pub fn joint_limit_flags(
    s: &Samples,
    lower: &[f64],
    upper: &[f64],
    reference: &[i64],
    t: &CheckThresholds,
) -> Vec<Flag> {
    let mut out = Vec::new();
    for (c, name) in s.channels.iter().enumerate() {
        let (Some(&lo), Some(&hi)) = (lower.get(c), upper.get(c)) else { continue };
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            continue;
        }
        let margin = |i: usize| s.values[i].get(c).map_or(f64::INFINITY, |v| (v - lo).min(hi - v));
        for (a, b) in runs(s.values.len(), |i| margin(i) < t.joint_margin_rad) {
            let least = (a..=b).map(margin).fold(f64::INFINITY, f64::min);
            let frames = (reference.frame_at(s.times[a]), reference.frame_at(s.times[b]));
            let mut f = flag("joint_limit", Severity::Warn, s, Some(name), frames);
            f.value = least;
            f.threshold = t.joint_margin_rad;
            f.detail = format!(
                "{}: joint {name} within {least:.3} rad of its limit [{lo}, {hi}] over frames {}–{} (margin {} rad)",
                s.name, frames.0, frames.1, t.joint_margin_rad
            );
            out.push(f);
        }
    }
    out
}

/// Force/torque findings of a wrench stream (the first three channels are the force):
/// - `ft_spike`: the force magnitude jumps by more than `ft_spike_n` between two samples and
///   comes back (the levels over 50 ms before and after differ by less than half the jump);
/// - `ft_jump`: a jump that holds: the levels before and after differ by over `ft_jump_n`;
/// - `ft_saturation`: a channel holds its extreme value (its largest magnitude, not zero) for
///   `ft_saturation_samples` samples or more, as a sensor at the end of its range does;
/// - `ft_frozen`: a channel repeats one exact value for `ft_frozen_secs` or longer while the
///   stream keeps sampling (a live sensor is never bit-identical for that long);
/// - `ft_drift`: see [`drift_flags`].
pub fn ft_flags(s: &Samples, reference: &[i64], t: &CheckThresholds) -> Vec<Flag> {
    let n = s.values.len();
    let mut out = Vec::new();
    let force = |i: usize| s.values[i].iter().take(3).map(|v| v * v).sum::<f64>().sqrt();
    let forces: Vec<f64> = (0..n).map(force).collect();
    // Levels before and after a jump: medians over 50 ms (at least 5 samples) on each side.
    let w = s
        .times
        .windows(2)
        .map(|p| p[1] - p[0])
        .filter(|d| *d > 0)
        .min()
        .map_or(5, |d| (50_000_000 / d).max(5) as usize);
    let level = |a: usize, b: usize| {
        let mut v: Vec<f64> = forces[a..b].to_vec();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    for i in 1..n {
        let jump = (forces[i] - forces[i - 1]).abs();
        if jump <= t.ft_spike_n.min(t.ft_jump_n) {
            continue;
        }
        let step = (level(i, (i + w).min(n)) - level(i.saturating_sub(w), i)).abs();
        let k = reference.frame_at(s.times[i]);
        if step > 0.5 * jump && step > t.ft_jump_n {
            let mut f = flag("ft_jump", Severity::Warn, s, None, (k, k));
            f.value = step;
            f.threshold = t.ft_jump_n;
            f.detail = format!("{}: |F| steps by {step:.1} N at frame {k} and stays there", s.name);
            out.push(f);
        } else if jump > t.ft_spike_n {
            let mut f = flag("ft_spike", Severity::Warn, s, None, (k, k));
            f.value = jump;
            f.threshold = t.ft_spike_n;
            f.detail = format!("{}: |F| jumps by {jump:.1} N between two samples at frame {k}", s.name);
            out.push(f);
        }
    }
    out.extend(drift_flags(s, reference, t));
    let frozen_ns = (t.ft_frozen_secs * 1e9) as i64;
    for (c, name) in s.channels.iter().enumerate() {
        let v = |i: usize| s.values[i].get(c).copied().unwrap_or(0.0);
        let extreme = (0..n).map(|i| v(i).abs()).fold(0.0, f64::max);
        if extreme > 0.0 {
            for (a, b) in runs(n, |i| v(i).abs() == extreme) {
                if b - a + 1 >= t.ft_saturation_samples {
                    let frames = (reference.frame_at(s.times[a]), reference.frame_at(s.times[b]));
                    let mut f = flag("ft_saturation", Severity::Warn, s, Some(name), frames);
                    f.value = v(a);
                    f.threshold = t.ft_saturation_samples as f64;
                    f.detail = format!(
                        "{}: {name} flat at {} for {} samples (frames {}–{}): the sensor's range?",
                        s.name,
                        v(a),
                        b - a + 1,
                        frames.0,
                        frames.1
                    );
                    out.push(f);
                }
            }
        }
        for (a, b) in runs(n, |i| i > 0 && v(i) == v(i - 1)) {
            let (a, b) = (a - 1, b);
            let held = s.times[b] - s.times[a];
            if held >= frozen_ns && !(extreme > 0.0 && v(a).abs() == extreme) {
                let frames = (reference.frame_at(s.times[a]), reference.frame_at(s.times[b]));
                let mut f = flag("ft_frozen", Severity::Warn, s, Some(name), frames);
                f.value = held as f64 / 1e9;
                f.threshold = t.ft_frozen_secs;
                f.detail = format!(
                    "{}: {name} repeats {} exactly for {:.2} s (frames {}–{}): a frozen channel",
                    s.name,
                    v(a),
                    held as f64 / 1e9,
                    frames.0,
                    frames.1
                );
                out.push(f);
            }
        }
    }
    out
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt())
}

/// `ft_drift`: per channel, the mean over the first `ft_quiet_secs` against the mean over the
/// last, when both windows are quiet (their spread under half the threshold: no contact
/// going on) and the episode is at least three windows long; a difference over `ft_drift_n`
/// (forces, the first three channels) or `ft_drift_nm` (torques) is the sensor's bias
/// drifting. Demonstrations start and end out of contact, so the two should read alike.
pub fn drift_flags(s: &Samples, reference: &[i64], t: &CheckThresholds) -> Vec<Flag> {
    let (Some(&t0), Some(&t1)) = (s.times.first(), s.times.last()) else { return Vec::new() };
    let quiet = (t.ft_quiet_secs * 1e9) as i64;
    if t1 - t0 < 3 * quiet {
        return Vec::new();
    }
    let head = s.times.partition_point(|&x| x < t0 + quiet);
    let tail = s.times.partition_point(|&x| x <= t1 - quiet);
    let mut out = Vec::new();
    for (c, name) in s.channels.iter().enumerate().take(6) {
        let limit = if c < 3 { t.ft_drift_n } else { t.ft_drift_nm };
        let v: Vec<f64> = s.values.iter().map(|r| r.get(c).copied().unwrap_or(0.0)).collect();
        let ((m0, s0), (m1, s1)) = (mean_std(&v[..head]), mean_std(&v[tail..]));
        let drift = m1 - m0;
        if s0 < limit / 2.0 && s1 < limit / 2.0 && drift.abs() > limit {
            let frames = (reference.frame_at(t0), reference.frame_at(t1));
            let unit = if c < 3 { "N" } else { "N·m" };
            let mut f = flag("ft_drift", Severity::Warn, s, Some(name), frames);
            f.value = drift;
            f.threshold = limit;
            f.detail = format!(
                "{}: {name} reads {m0:.2} {unit} quiet at the start and {m1:.2} {unit} quiet at the end: the bias drifted {drift:+.2} {unit}",
                s.name
            );
            out.push(f);
        }
    }
    out
}
