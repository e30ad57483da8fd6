//! Feature statistics as lerobot 0.4.4 computes them (`datasets/compute_stats.py`): per
//! episode, per dimension, min / max / mean / std / count and the quantiles q01, q10, q50,
//! q90, q99 estimated from a 5000-bin histogram (`RunningQuantileStats` fed one batch); across
//! episodes, the count-weighted aggregation of `aggregate_feature_stats`. Images and videos:
//! per channel over the episode's sampled frames (`sample_indices`, `auto_downsample_height_width`),
//! divided by 255.
//!
//! One deliberate difference: lerobot squares the `uint8` pixel batch in `uint8`
//! (`batch**2` wraps), which breaks its image std; here pixels are squared as numbers.

use serde_json::{Value, json};

/// The quantiles lerobot reports, and their keys.
pub const QUANTILES: [(f64, &str); 5] = [(0.01, "q01"), (0.10, "q10"), (0.50, "q50"), (0.90, "q90"), (0.99, "q99")];
const BINS: usize = 5000;

/// Statistics of one feature, one value per dimension (channel for images).
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureStats {
    /// Minimum per dimension.
    pub min: Vec<f64>,
    /// Maximum.
    pub max: Vec<f64>,
    /// Mean.
    pub mean: Vec<f64>,
    /// Population standard deviation.
    pub std: Vec<f64>,
    /// Samples (frames).
    pub count: u64,
    /// `QUANTILES` in order, each per dimension.
    pub q: [Vec<f64>; 5],
    /// Whether this is an image feature (serialised with shape (3,1,1)).
    pub image: bool,
}

/// numpy's `linspace(start, stop, num)`.
fn linspace(start: f64, stop: f64, num: usize) -> Vec<f64> {
    let step = (stop - start) / (num - 1) as f64;
    let mut v: Vec<f64> = (0..num).map(|i| i as f64 * step + start).collect();
    if let Some(last) = v.last_mut() {
        *last = stop;
    }
    v
}

/// numpy's `histogram(x, bins=edges)` for uniform edges (the fast path, with its corrections).
fn histogram(x: &[f64], edges: &[f64]) -> Vec<f64> {
    let n = edges.len() - 1;
    let (first, last) = (edges[0], edges[n]);
    let norm = n as f64 / (last - first);
    let mut h = vec![0.0; n];
    for &v in x {
        if !(first..=last).contains(&v) {
            continue;
        }
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "v is inside the edges")]
        let mut i = (((v - first) * norm) as usize).min(n - 1);
        if v < edges[i] {
            i = i.saturating_sub(1);
        } else if i != n - 1 && v >= edges[i + 1] {
            i += 1;
        }
        h[i] += 1.0;
    }
    h
}

/// `RunningQuantileStats._compute_single_quantile`.
fn quantile(hist: &[f64], edges: &[f64], target: f64) -> f64 {
    let mut cum = Vec::with_capacity(hist.len());
    let mut acc = 0.0;
    for &c in hist {
        acc += c;
        cum.push(acc);
    }
    let idx = cum.partition_point(|&c| c < target);
    if idx == 0 {
        return edges[0];
    }
    if idx >= cum.len() {
        return edges[edges.len() - 1];
    }
    let before = cum[idx - 1];
    let in_bin = cum[idx] - before;
    if in_bin == 0.0 {
        return edges[idx];
    }
    edges[idx] + (target - before) / in_bin * (edges[idx + 1] - edges[idx])
}

/// Statistics of one dimension's samples (`x.len()` ≥ 1).
fn dimension(x: &[f64]) -> (f64, f64, f64, f64, [f64; 5]) {
    let n = x.len() as f64;
    let min = x.iter().copied().fold(f64::INFINITY, f64::min);
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mean = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        // `_compute_basic_stats`: the quantiles are the mean.
        return (min, max, mean, 0.0, [mean; 5]);
    }
    let mean_sq = x.iter().map(|v| v * v).sum::<f64>() / n;
    let std = (mean_sq - mean * mean).max(0.0).sqrt();
    let edges = linspace(min - 1e-10, max + 1e-10, BINS + 1);
    let hist = histogram(x, &edges);
    let q = QUANTILES.map(|(p, _)| quantile(&hist, &edges, p * n));
    (min, max, mean, std, q)
}

impl FeatureStats {
    /// Statistics of `columns[d]` = the samples of dimension d (all of one length, the count).
    pub fn of_columns(columns: &[Vec<f64>], count: u64, image: bool) -> FeatureStats {
        let mut s =
            FeatureStats { min: vec![], max: vec![], mean: vec![], std: vec![], count, q: Default::default(), image };
        for col in columns {
            let (min, max, mean, std, q) = dimension(col);
            s.min.push(min);
            s.max.push(max);
            s.mean.push(mean);
            s.std.push(std);
            for (i, v) in q.into_iter().enumerate() {
                s.q[i].push(v);
            }
        }
        if image {
            for v in [&mut s.min, &mut s.max, &mut s.mean, &mut s.std].into_iter().chain(s.q.iter_mut()) {
                v.iter_mut().for_each(|x| *x /= 255.0);
            }
        }
        s
    }

    /// `aggregate_feature_stats` over episodes.
    pub fn aggregate(parts: &[FeatureStats]) -> Option<FeatureStats> {
        let first = parts.first()?;
        let total: u64 = parts.iter().map(|p| p.count).sum();
        let t = total as f64;
        let dims = first.mean.len();
        let per = |f: &dyn Fn(&FeatureStats, usize) -> f64| -> Vec<f64> {
            (0..dims).map(|d| parts.iter().map(|p| f(p, d) * p.count as f64).sum::<f64>() / t).collect()
        };
        let mean = per(&|p, d| p.mean[d]);
        let var = per(&|p, d| p.std[d].powi(2) + (p.mean[d] - mean[d]).powi(2));
        let fold = |f: fn(f64, f64) -> f64, get: fn(&FeatureStats) -> &Vec<f64>| -> Vec<f64> {
            (0..dims).map(|d| parts.iter().map(|p| get(p)[d]).reduce(f).unwrap_or(f64::NAN)).collect()
        };
        Some(FeatureStats {
            min: fold(f64::min, |p| &p.min),
            max: fold(f64::max, |p| &p.max),
            std: var.iter().map(|v| v.sqrt()).collect(),
            mean,
            count: total,
            q: std::array::from_fn(|i| per(&|p, d| p.q[i][d])),
            image: first.image,
        })
    }

    /// The named statistics in lerobot's order (min, max, mean, std, count, q01 … q99), image
    /// statistics shaped (3,1,1) as lerobot writes them.
    pub fn entries(&self) -> Vec<(&'static str, Value)> {
        let shape = |v: &[f64]| -> Value {
            if self.image { json!(v.iter().map(|x| json!([[x]])).collect::<Vec<_>>()) } else { json!(v) }
        };
        let mut out = vec![
            ("min", shape(&self.min)),
            ("max", shape(&self.max)),
            ("mean", shape(&self.mean)),
            ("std", shape(&self.std)),
            ("count", json!([self.count])),
        ];
        for (i, (_, key)) in QUANTILES.iter().enumerate() {
            out.push((key, shape(&self.q[i])));
        }
        out
    }
}

/// `sample_indices(n)`: which of an episode's n frames lerobot samples for image statistics.
pub fn sample_indices(n: usize) -> Vec<usize> {
    if n == 0 {
        return Vec::new();
    }
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "n is a frame count")]
    let power = (n as f64).powf(0.75) as usize;
    let samples = if n < 100 { n } else { power.clamp(100, 10_000) };
    let step = if samples > 1 { (n - 1) as f64 / (samples - 1) as f64 } else { 0.0 };
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "indices are in 0..n")]
    (0..samples).map(|i| round_half_even(i as f64 * step) as usize).collect()
}

/// numpy's `round` (half to even).
fn round_half_even(x: f64) -> f64 {
    let r = x.round();
    if (x - x.trunc()).abs() == 0.5 && r % 2.0 != 0.0 { r - x.signum() } else { r }
}

/// `auto_downsample_height_width`: the pixel stride lerobot uses for a frame of this size.
pub fn downsample_stride(width: usize, height: usize) -> usize {
    if width.max(height) < 300 {
        return 1;
    }
    (if width > height { width / 150 } else { height / 150 }).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_lerobot_on_a_ramp() {
        // lerobot 0.4.4 on [0, 1, …, 11] (float64): q10 0.99924, q50 5.0006, q99 10.99973.
        let x: Vec<f64> = (0..12).map(f64::from).collect();
        let s = FeatureStats::of_columns(&[x], 12, false);
        assert_eq!(s.mean, vec![5.5]);
        assert!((s.std[0] - 3.452_052_529_534_663).abs() < 1e-12);
        assert!((s.q[0][0] + 1e-10).abs() < 1e-12, "{}", s.q[0][0]);
        assert!((s.q[1][0] - 0.999_24).abs() < 1e-5, "{}", s.q[1][0]);
        assert!((s.q[2][0] - 5.000_6).abs() < 1e-5, "{}", s.q[2][0]);
        assert!((s.q[4][0] - 10.999_736).abs() < 1e-5, "{}", s.q[4][0]);
    }

    #[test]
    fn sampling_follows_lerobot() {
        assert_eq!(sample_indices(5), vec![0, 1, 2, 3, 4]);
        assert_eq!(sample_indices(1000).len(), 177);
        assert_eq!(downsample_stride(640, 480), 4);
        assert_eq!(downsample_stride(128, 96), 1);
    }
}
