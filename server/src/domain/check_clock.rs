//! The clock offset between a camera and the robot's joint stream: a camera sees the robot
//! move, so its motion energy (mean absolute difference of consecutive frames, per unit time)
//! rises and falls with the joint speed. The lag that maximizes their normalized
//! cross-correlation is the camera's offset: positive when the camera's timestamps are late
//! (its frame stamped `t` shows the joints of `t − offset`). Searched on a 5 ms grid up to
//! the protocol's largest lag, refined on a 0.5 ms grid and by a parabola through the peak,
//! so the estimate is finer than a frame.

use super::checks::{CheckThresholds, Flag, Severity};

/// Grid of the joint speed signal, ns (10 ms).
pub const SPEED_STEP_NS: i64 = 10_000_000;
/// Half-width of the centred moving average applied to joint positions before differencing,
/// in grid steps (±25 ms: encoder noise would otherwise dominate the speed of a still robot).
const SMOOTH: usize = 2;

/// The joint stream's motion as a cumulative path length on a regular grid: `times[i]` (ns,
/// every [`SPEED_STEP_NS`]) and `path[i]`, the joint-space distance travelled (rad) up to it,
/// from positions resampled linearly and smoothed. Its slope is the joint speed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointPath {
    /// Grid times, ns.
    pub times: Vec<i64>,
    /// Cumulative distance, rad.
    pub path: Vec<f64>,
}

impl JointPath {
    /// From a joint-position stream's samples (`values[i]` one position per joint).
    pub fn of(times: &[i64], values: &[Vec<f64>]) -> JointPath {
        let (Some(&t0), Some(&t1)) = (times.first(), times.last()) else { return JointPath::default() };
        if t1 <= t0 || values.len() != times.len() {
            return JointPath::default();
        }
        let dims = values.iter().map(Vec::len).min().unwrap_or(0);
        let grid: Vec<i64> = (0..).map(|i| t0 + i * SPEED_STEP_NS).take_while(|t| *t <= t1).collect();
        let mut j = 0;
        let q: Vec<Vec<f64>> = grid
            .iter()
            .map(|&t| {
                while j + 2 < times.len() && times[j + 1] <= t {
                    j += 1;
                }
                let (a, b) = (j, (j + 1).min(times.len() - 1));
                let w = if times[b] > times[a] { (t - times[a]) as f64 / (times[b] - times[a]) as f64 } else { 0.0 };
                let w = w.clamp(0.0, 1.0);
                (0..dims).map(|d| values[a][d] * (1.0 - w) + values[b][d] * w).collect()
            })
            .collect();
        let smooth: Vec<Vec<f64>> = (0..q.len())
            .map(|i| {
                let (a, b) = (i.saturating_sub(SMOOTH), (i + SMOOTH).min(q.len() - 1));
                (0..dims).map(|d| (a..=b).map(|k| q[k][d]).sum::<f64>() / (b - a + 1) as f64).collect()
            })
            .collect();
        let mut path = Vec::with_capacity(grid.len());
        let mut total = 0.0;
        for i in 0..smooth.len() {
            if i > 0 {
                total += (0..dims).map(|d| (smooth[i][d] - smooth[i - 1][d]).powi(2)).sum::<f64>().sqrt();
            }
            path.push(total);
        }
        JointPath { times: grid, path }
    }

    /// The distance travelled up to `t` (linear between grid points; `None` outside).
    pub fn at(&self, t: i64) -> Option<f64> {
        let (&t0, &t1) = (self.times.first()?, self.times.last()?);
        if t < t0 || t > t1 {
            return None;
        }
        let x = (t - t0) as f64 / SPEED_STEP_NS as f64;
        let i = (x.floor() as usize).min(self.path.len() - 1);
        let j = (i + 1).min(self.path.len() - 1);
        let w = x - i as f64;
        Some(self.path[i] * (1.0 - w) + self.path[j] * w)
    }
}

/// An estimated offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Offset {
    /// Camera relative to the joint stream, ms (positive: the camera's stamps are late).
    pub ms: f64,
    /// Normalized cross-correlation at the peak (−1…1): the confidence.
    pub corr: f64,
    /// The best correlation at least 100 ms away from the peak (how distinct the peak is).
    pub second: f64,
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len()) as f64;
    if n < 3.0 {
        return f64::NAN;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    if sxx <= 0.0 || syy <= 0.0 { f64::NAN } else { sxy / (sxx * syy).sqrt() }
}

/// The offset of a camera whose frames are at `frame_times` with `motion[j]` the motion
/// energy between frames `j − 1` and `j` (NaN where unknown), against the joint path.
/// Frames whose shifted intervals fall outside the joint stream for some lag are left out,
/// so every lag is scored on the same frames. `None` when too little is left (fewer than 20
/// frames) or nothing moves.
pub fn estimate_offset(frame_times: &[i64], motion: &[f64], joints: &JointPath, max_lag_ms: f64) -> Option<Offset> {
    let max_lag = (max_lag_ms * 1e6) as i64;
    let (&j0, &j1) = (joints.times.first()?, joints.times.last()?);
    let frames: Vec<usize> = (1..frame_times.len().min(motion.len()))
        .filter(|&j| {
            motion[j].is_finite()
                && frame_times[j] > frame_times[j - 1]
                && frame_times[j - 1] - max_lag >= j0
                && frame_times[j] + max_lag <= j1
        })
        .collect();
    if frames.len() < 20 {
        return None;
    }
    let energy: Vec<f64> =
        frames.iter().map(|&j| motion[j] / (frame_times[j] - frame_times[j - 1]) as f64 * 1e9).collect();
    let score = |lag_ns: i64| -> f64 {
        let speed: Vec<f64> = frames
            .iter()
            .map(|&j| {
                let (a, b) = (frame_times[j - 1] - lag_ns, frame_times[j] - lag_ns);
                match (joints.at(a), joints.at(b)) {
                    (Some(pa), Some(pb)) => (pb - pa) / (b - a) as f64 * 1e9,
                    _ => 0.0,
                }
            })
            .collect();
        pearson(&energy, &speed)
    };
    const COARSE: i64 = 5_000_000;
    let coarse: Vec<(i64, f64)> = (-(max_lag / COARSE)..=max_lag / COARSE)
        .map(|k| (k * COARSE, score(k * COARSE)))
        .filter(|(_, c)| c.is_finite())
        .collect();
    let &(best, _) = coarse.iter().max_by(|a, b| a.1.total_cmp(&b.1))?;
    const FINE: i64 = 500_000;
    let fine: Vec<(i64, f64)> = (-10..=10).map(|k| best + k * FINE).map(|l| (l, score(l))).collect();
    let i = (0..fine.len()).max_by(|&a, &b| fine[a].1.total_cmp(&fine[b].1))?;
    let (lag, corr) = fine[i];
    // A parabola through the peak and its neighbours puts it between grid points.
    let shift = if i > 0 && i + 1 < fine.len() {
        let (l, c, r) = (fine[i - 1].1, corr, fine[i + 1].1);
        let d = l - 2.0 * c + r;
        if d < 0.0 { (0.5 * (l - r) / d).clamp(-0.5, 0.5) } else { 0.0 }
    } else {
        0.0
    };
    let second = coarse
        .iter()
        .enumerate()
        .filter(|(k, (l, c))| {
            (l - lag).abs() >= 100_000_000
                && coarse.get(k.wrapping_sub(1)).is_none_or(|p| p.1 <= *c)
                && coarse.get(k + 1).is_none_or(|n| n.1 <= *c)
        })
        .map(|(_, (_, c))| *c)
        .fold(f64::NEG_INFINITY, f64::max);
    Some(Offset { ms: (lag as f64 + shift * FINE as f64) / 1e6, corr, second })
}

/// The `clock_offset` finding for a camera's estimated offset: when the correlation reaches
/// `clock_min_corr` and the offset is beyond `clock_slop_ms`. `last_frame` is the episode's
/// last reference frame (the finding covers the whole episode).
pub fn clock_flag(camera: &str, stream: &str, o: &Offset, last_frame: i64, t: &CheckThresholds) -> Option<Flag> {
    if !(o.corr >= t.clock_min_corr && o.ms.abs() > t.clock_slop_ms) {
        return None;
    }
    Some(Flag {
        code: "clock_offset".into(),
        severity: Severity::Warn,
        camera: Some(camera.to_owned()),
        stream: Some(stream.to_owned()),
        channel: None,
        start_frame: 0,
        end_frame: last_frame,
        value: (o.ms * 10.0).round() / 10.0,
        threshold: t.clock_slop_ms,
        detail: format!(
            "{camera}: its clock is {:+.1} ms off the joint stream {stream} ({}; motion against joint speed, correlation {:.2}, next best {:.2})",
            o.ms,
            if o.ms > 0.0 { "its frames show the robot late" } else { "its frames show the robot early" },
            o.corr,
            o.second
        ),
    })
}

#[cfg(test)]
#[path = "check_clock_tests.rs"]
mod tests;
