//! Timing statistics of a timestamp series and alignment between series, computed once at
//! ingest: rate, jitter, gaps, and for every reference-camera frame the nearest sample.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One gap: an interval longer than twice the median interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Gap {
    /// Time of the sample before the gap, ns.
    pub after_ns: i64,
    /// Length of the interval, ns.
    pub length_ns: i64,
}

/// Timing statistics of one series.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Timing {
    /// 1 / median interval, Hz (0 with fewer than two samples).
    pub rate_hz: f64,
    /// Median interval, ns.
    pub median_interval_ns: i64,
    /// Standard deviation of the intervals around the median interval, ns, gaps left out.
    pub jitter_ns: f64,
    /// Largest interval, ns.
    pub max_interval_ns: i64,
    /// Number of intervals longer than twice the median.
    pub gap_count: u64,
    /// The first gaps (at most 100).
    pub gaps: Vec<Gap>,
    /// Estimated samples missing in gaps: the sum over gaps of `round(interval / median) - 1`.
    pub dropped_estimate: u64,
}

/// Computes [`Timing`] for strictly increasing timestamps.
pub fn timing(t: &[i64]) -> Timing {
    let mut dts: Vec<i64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    if dts.is_empty() {
        return Timing {
            rate_hz: 0.0,
            median_interval_ns: 0,
            jitter_ns: 0.0,
            max_interval_ns: 0,
            gap_count: 0,
            gaps: vec![],
            dropped_estimate: 0,
        };
    }
    let mut sorted = dts.clone();
    sorted.sort_unstable();
    let median = sorted[sorted.len() / 2].max(1);
    // The jitter of the steady intervals: the gaps (dropped samples) would otherwise inflate it.
    let steady: Vec<i64> = dts.iter().copied().filter(|d| *d <= 2 * median).collect();
    let var = steady.iter().map(|d| ((d - median) as f64).powi(2)).sum::<f64>() / steady.len().max(1) as f64;
    let mut gaps = Vec::new();
    let mut gap_count = 0;
    let mut dropped = 0;
    for (i, d) in dts.iter().enumerate() {
        if *d > 2 * median {
            gap_count += 1;
            // Rounded: a jittered gap of 2.9 periods is two missing samples, not one.
            dropped += ((*d as f64 / median as f64).round() as u64).saturating_sub(1);
            if gaps.len() < 100 {
                gaps.push(Gap { after_ns: t[i], length_ns: *d });
            }
        }
    }
    let max_interval_ns = dts.iter().copied().max().unwrap_or(0);
    dts.clear();
    Timing {
        rate_hz: 1e9 / median as f64,
        median_interval_ns: median,
        jitter_ns: var.sqrt(),
        max_interval_ns,
        gap_count,
        gaps,
        dropped_estimate: dropped,
    }
}

/// For each time in `frames`, the index of the sample of `samples` nearest to it; a tie goes
/// to the earlier sample. Both series must be sorted; `samples` must not be empty.
pub fn nearest(frames: &[i64], samples: &[i64]) -> Vec<u32> {
    let last = samples.len().saturating_sub(1);
    let mut j = 0usize;
    frames
        .iter()
        .map(|&f| {
            // Advance while the next sample is strictly closer than the current one... but
            // first move j to the last sample at or before f (frames are sorted, so j only grows).
            while j < last && samples[j + 1] <= f {
                j += 1;
            }
            let pick = if j < last && samples[j] < f && (samples[j + 1] - f) < (f - samples[j]) { j + 1 } else { j };
            u32::try_from(pick).unwrap_or(u32::MAX)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_jitter_and_gaps() {
        // 100 Hz with one 50 ms hole (4 samples missing).
        let mut t: Vec<i64> = (0..50).map(|i| i * 10_000_000).collect();
        t.extend((0..50).map(|i| 540_000_000 + i * 10_000_000));
        let s = timing(&t);
        assert!((s.rate_hz - 100.0).abs() < 1e-9);
        assert_eq!((s.gap_count, s.dropped_estimate), (1, 4));
        assert_eq!(s.gaps[0], Gap { after_ns: 490_000_000, length_ns: 50_000_000 });
        assert_eq!(s.max_interval_ns, 50_000_000);
        assert_eq!(s.jitter_ns, 0.0, "the steady intervals do not vary: the gap is not jitter");
        let mut jittered: Vec<i64> = (0..10).map(|i| i * 10_000_000 + (i % 2) * 1_000_000).collect();
        jittered.push(9 * 10_000_000 + 29_000_000);
        let j = timing(&jittered);
        assert_eq!((j.gap_count, j.dropped_estimate), (1, 2), "2.9 periods: two missing, rounded");
        assert!(j.jitter_ns > 0.0);
        let regular: Vec<i64> = (0..10).map(|i| i * 4_000_000).collect();
        assert_eq!(timing(&regular).jitter_ns, 0.0);
        assert_eq!(timing(&[5]).rate_hz, 0.0);
    }

    #[test]
    fn nearest_matches_brute_force_with_ties_to_the_earlier() {
        let samples: Vec<i64> = (0..200).map(|i| i * 4 + (i % 3)).collect();
        let frames: Vec<i64> = (-5..900).step_by(7).collect();
        let got = nearest(&frames, &samples);
        for (f, g) in frames.iter().zip(&got) {
            let best =
                samples.iter().enumerate().min_by_key(|(i, s)| ((*s - f).abs(), *i)).map(|(i, _)| i).expect("some");
            assert_eq!(*g as usize, best, "frame at {f}");
        }
        assert_eq!(nearest(&[10], &[0, 20]), vec![0], "a tie goes to the earlier sample");
    }
}
