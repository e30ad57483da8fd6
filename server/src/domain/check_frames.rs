//! The episode checks on decoded camera frames: per-frame statistics of a reduced-scale
//! grayscale image ([`FrameStats`]: brightness, spread, sharpness as the variance of the
//! Laplacian, motion energy as the mean absolute difference to the previous frame), and the
//! findings made from them: runs of blurred frames (`blur`) and of black frames (reported as
//! `frozen_frames`: a black camera is as dead as a frozen one).

use super::checks::{CheckThresholds, Flag, Severity};

/// What the checks measure on one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameStats {
    /// Mean luma, 0–255.
    pub mean: f64,
    /// Standard deviation of the luma.
    pub std: f64,
    /// Variance of the 4-neighbour Laplacian over the interior: high for sharp edges and
    /// texture, low for a blurred (or flat) picture.
    pub sharpness: f64,
    /// Mean absolute luma difference to the previous frame (NaN for the first, or when the
    /// sizes differ).
    pub motion: f64,
}

/// The statistics of a `w × h` grayscale image (row-major), given the previous frame's.
pub fn frame_stats(gray: &[u8], w: usize, h: usize, prev: Option<&[u8]>) -> FrameStats {
    let n = (w * h).min(gray.len()).max(1);
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for &g in &gray[..n.min(gray.len())] {
        let g = f64::from(g);
        s += g;
        s2 += g * g;
    }
    let mean = s / n as f64;
    let std = (s2 / n as f64 - mean * mean).max(0.0).sqrt();
    let (mut l1, mut l2, mut m) = (0.0f64, 0.0f64, 0usize);
    if w >= 3 && h >= 3 && gray.len() >= w * h {
        for y in 1..h - 1 {
            let row = &gray[y * w..(y + 1) * w];
            let (up, down) = (&gray[(y - 1) * w..y * w], &gray[(y + 1) * w..(y + 2) * w]);
            for x in 1..w - 1 {
                let l = 4 * i32::from(row[x])
                    - i32::from(row[x - 1])
                    - i32::from(row[x + 1])
                    - i32::from(up[x])
                    - i32::from(down[x]);
                let l = f64::from(l);
                l1 += l;
                l2 += l * l;
                m += 1;
            }
        }
    }
    let sharpness = if m > 0 { l2 / m as f64 - (l1 / m as f64).powi(2) } else { 0.0 };
    let motion = match prev {
        Some(p) if p.len() == gray.len() && !gray.is_empty() => {
            gray.iter().zip(p).map(|(&a, &b)| f64::from(a.abs_diff(b))).sum::<f64>() / gray.len() as f64
        }
        _ => f64::NAN,
    };
    FrameStats { mean, std, sharpness, motion }
}

/// Whether a frame is black: mean luma at most `black_luma`, spread at most `black_std`.
pub fn is_black(s: &FrameStats, t: &CheckThresholds) -> bool {
    s.mean <= t.black_luma && s.std <= t.black_std
}

/// Maximal runs of indices where `pred` holds: `(first, last)`.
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

fn camera_flag(code: &str, severity: Severity, camera: &str, frames: (i64, i64)) -> Flag {
    Flag {
        code: code.to_owned(),
        severity,
        camera: Some(camera.to_owned()),
        stream: None,
        channel: None,
        start_frame: frames.0,
        end_frame: frames.1,
        value: 0.0,
        threshold: 0.0,
        detail: String::new(),
    }
}

/// Runs of at least `blur_frames` frames whose sharpness is under `blur_ratio` of the
/// camera's median (black frames left out of both: they are reported as black). The value
/// is the least ratio of the run; `ref_of[j]` is camera frame `j`'s reference frame.
pub fn blur_flags(camera: &str, stats: &[FrameStats], ref_of: &[i64], t: &CheckThresholds) -> Vec<Flag> {
    let mut lit: Vec<f64> = stats.iter().filter(|s| !is_black(s, t)).map(|s| s.sharpness).collect();
    if lit.len() < 3 {
        return Vec::new();
    }
    lit.sort_by(f64::total_cmp);
    let median = lit[lit.len() / 2];
    if median <= 0.0 {
        return Vec::new();
    }
    let ratio = |j: usize| stats[j].sharpness / median;
    let mut out = Vec::new();
    for (a, b) in runs(stats.len(), |j| !is_black(&stats[j], t) && ratio(j) < t.blur_ratio) {
        if b - a + 1 < t.blur_frames.max(1) {
            continue;
        }
        let least = (a..=b).map(ratio).fold(f64::INFINITY, f64::min);
        let frames = (ref_of.get(a).copied().unwrap_or(0), ref_of.get(b).copied().unwrap_or(0));
        let mut f = camera_flag("blur", Severity::Warn, camera, frames);
        f.value = least;
        f.threshold = t.blur_ratio;
        f.detail = format!(
            "{camera}: {} blurred frames (frames {}–{}): sharpness down to {:.0}% of the camera's median",
            b - a + 1,
            frames.0,
            frames.1,
            least * 100.0
        );
        out.push(f);
    }
    out
}

/// Runs of at least `frozen_frames` black frames (mean luma at most `black_luma`, spread at
/// most `black_std`), as `frozen_frames` findings whose detail says black; over
/// `frozen_exclude_share` of the camera's frames they exclude the episode.
pub fn black_flags(camera: &str, stats: &[FrameStats], ref_of: &[i64], t: &CheckThresholds) -> Vec<Flag> {
    let mut out = Vec::new();
    for (a, b) in runs(stats.len(), |j| is_black(&stats[j], t)) {
        let run = b - a + 1;
        if run < t.frozen_frames.max(2) {
            continue;
        }
        let share = run as f64 / stats.len().max(1) as f64;
        let severity = if share > t.frozen_exclude_share { Severity::Exclude } else { Severity::Warn };
        let frames = (ref_of.get(a).copied().unwrap_or(0), ref_of.get(b).copied().unwrap_or(0));
        let mut f = camera_flag("frozen_frames", severity, camera, frames);
        f.value = run as f64;
        f.threshold = t.frozen_frames as f64;
        f.detail = format!(
            "{camera}: {run} black frames in a row (frames {}–{}, {:.0}% of the episode)",
            frames.0,
            frames.1,
            share * 100.0
        );
        out.push(f);
    }
    out
}

#[cfg(test)]
#[path = "check_frames_tests.rs"]
mod tests;
