//! Outliers in a batch: an episode whose duration, joint-space path length or idle time is far
//! from its batch's median, by the robust z of Iglewicz and Hoaglin, 0.6745 · (x − median) /
//! MAD (the median absolute deviation; when over half the batch is identical and the MAD is
//! 0, the mean absolute deviation · 1.2533 stands in). Each episode's metrics are measured when
//! it is checked and stored; the batch's findings are re-judged whenever one of its episodes
//! is (re)checked, so they follow the batch as it grows.

use super::check_clock::{JointPath, SPEED_STEP_NS};
use super::checks::{CheckThresholds, Flag, Severity};

/// What the batch comparison measures on one episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeMetrics {
    /// Seconds from the first to the last reference frame.
    pub duration_s: f64,
    /// Joint-space distance travelled, rad (smoothed positions; NaN without a joint stream).
    pub path_length: f64,
    /// Seconds the joints moved slower than `idle_speed` (NaN without a joint stream).
    pub idle_s: f64,
}

impl EpisodeMetrics {
    /// The metrics of an episode of `duration_s` whose joint path is `joints` (empty: none).
    pub fn measure(duration_s: f64, joints: &JointPath, t: &CheckThresholds) -> EpisodeMetrics {
        if joints.path.len() < 2 {
            return EpisodeMetrics { duration_s, path_length: f64::NAN, idle_s: f64::NAN };
        }
        // Speed over 100 ms (ten grid steps): finer steps would count encoder noise as motion.
        let step = 10usize.min(joints.path.len() - 1);
        let dt = step as f64 * SPEED_STEP_NS as f64 / 1e9;
        let idle = joints.path.windows(step + 1).step_by(step).filter(|w| (w[step] - w[0]) / dt < t.idle_speed).count()
            as f64
            * dt;
        EpisodeMetrics { duration_s, path_length: joints.path.last().copied().unwrap_or(0.0), idle_s: idle }
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
}

/// Robust z of every value (NaN for a NaN value; all NaN when fewer than 3 values are known
/// or they do not spread at all).
pub fn robust_z(x: &[f64]) -> Vec<f64> {
    let mut known: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    if known.len() < 3 {
        return vec![f64::NAN; x.len()];
    }
    let m = median(&mut known);
    let mut dev: Vec<f64> = known.iter().map(|v| (v - m).abs()).collect();
    let mad = median(&mut dev);
    let z = |v: f64| {
        if mad > 0.0 {
            0.6745 * (v - m) / mad
        } else {
            let meanad = dev.iter().sum::<f64>() / dev.len() as f64;
            if meanad > 0.0 { (v - m) / (1.2533 * meanad) } else { f64::NAN }
        }
    };
    x.iter().map(|&v| if v.is_finite() { z(v) } else { f64::NAN }).collect()
}

/// The `outlier` findings of a batch: `episodes` are (episode id, metrics, last reference
/// frame) of its checked episodes; none while fewer than `outlier_min_batch` are checked.
pub fn outlier_flags(episodes: &[(i64, EpisodeMetrics, i64)], t: &CheckThresholds) -> Vec<(i64, Flag)> {
    if episodes.len() < t.outlier_min_batch.max(3) {
        return Vec::new();
    }
    type Measure = (&'static str, &'static str, fn(&EpisodeMetrics) -> f64);
    let metrics: [Measure; 3] = [
        ("duration", "s", |m| m.duration_s),
        ("path length", "rad", |m| m.path_length),
        ("idle time", "s", |m| m.idle_s),
    ];
    let mut out = Vec::new();
    for (what, unit, get) in metrics {
        let values: Vec<f64> = episodes.iter().map(|e| get(&e.1)).collect();
        let mut known: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let med = if known.is_empty() { f64::NAN } else { median(&mut known) };
        for ((id, _, last), (z, v)) in episodes.iter().zip(robust_z(&values).into_iter().zip(&values)) {
            if z.abs() > t.outlier_z {
                out.push((
                    *id,
                    Flag {
                        code: "outlier".into(),
                        severity: Severity::Info,
                        camera: None,
                        stream: None,
                        channel: Some(what.to_owned()),
                        start_frame: 0,
                        end_frame: *last,
                        value: (z * 100.0).round() / 100.0,
                        threshold: t.outlier_z,
                        detail: format!(
                            "{what} {v:.2} {unit} against the batch's median {med:.2} {unit} (robust z {z:+.1}, {} episodes)",
                            episodes.len()
                        ),
                    },
                ));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robust_z_matches_a_hand_computation() {
        // Median 10, deviations 0 1 1 2 2 40 0 → MAD 1; z of 50 = 0.6745 · 40, of 8 = −0.6745 · 2.
        let z = robust_z(&[10.0, 9.0, 11.0, 8.0, 12.0, 50.0, 10.0]);
        assert!((z[5] - 0.6745 * 40.0).abs() < 1e-9, "{z:?}");
        assert!((z[3] + 0.6745 * 2.0).abs() < 1e-9);
        // Identical durations: the MAD is 0 and the mean absolute deviation stands in.
        let z = robust_z(&[5.0, 5.0, 5.0, 5.0, 9.0]);
        assert!((z[4] - 4.0 / (1.2533 * 0.8)).abs() < 1e-9, "{z:?}");
        assert!(robust_z(&[1.0, 1.0, 1.0]).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn a_long_episode_is_an_outlier_in_its_batch_and_a_small_batch_judges_nothing() {
        let t = CheckThresholds::default();
        let m = |d: f64| EpisodeMetrics { duration_s: d, path_length: 3.0 + d * 0.01, idle_s: 1.0 };
        let mut batch: Vec<(i64, EpisodeMetrics, i64)> = (0..9).map(|i| (i, m(20.0 + (i % 3) as f64), 600)).collect();
        batch.push((99, m(60.0), 1800));
        let flags = outlier_flags(&batch, &t);
        let got: Vec<(i64, Option<&str>)> = flags.iter().map(|(id, f)| (*id, f.channel.as_deref())).collect();
        assert!(got.contains(&(99, Some("duration"))), "{got:?}");
        assert!(got.iter().all(|(id, _)| *id == 99), "{got:?}");
        assert!(outlier_flags(&batch[..5], &t).is_empty(), "fewer than outlier_min_batch");
    }

    #[test]
    fn idle_time_counts_the_still_stretches() {
        // 10 s: still for the first 4 s, then 0.5 rad/s.
        let times: Vec<i64> = (0..=2500).map(|i| i * 4_000_000).collect();
        let values: Vec<Vec<f64>> =
            times.iter().map(|&t| t as f64 / 1e9).map(|s| vec![if s < 4.0 { 0.0 } else { 0.5 * (s - 4.0) }]).collect();
        let m = EpisodeMetrics::measure(10.0, &JointPath::of(&times, &values), &CheckThresholds::default());
        assert!((m.idle_s - 4.0).abs() <= 0.2, "{m:?}");
        assert!((m.path_length - 3.0).abs() < 0.05, "{m:?}");
    }
}
