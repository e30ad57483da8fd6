//! The held load from joint efforts, for arms without a wrist F/T sensor (ALOHA's
//! `/observations/effort`, a ROS `JointState`'s effort). While the arm lifts an object its
//! joints carry the object's weight on top of what they carry empty; when the object touches
//! down, the surface takes the weight (and pushes back while it is pressed onto it). That is
//! the lift-off and the touch-down the phase model needs, the ones a wrist sensor shows in |F|.
//!
//! An empty arm's efforts are mostly its own dynamics: gravity on its links, viscous friction
//! (the speed) and inertia (the acceleration). So, per joint, a linear model of the effort in
//! that joint's speed and acceleration (and a constant) is fitted on the frames where the arm
//! holds nothing (before the grasp, after the release), and its residual is what the arm
//! carries beyond itself. Gravity enters only as the constant: right for a gantry (the
//! simulated set), not for a revolute arm whose gravity load changes with its pose, where the
//! residual keeps the pose's share (see `docs/detectors.md`, limits). The residuals of all
//! joints are projected on their direction while holding (the median residual vector: the
//! joints that carry the load, with their signs), and divided by the held load, the upper
//! quartile of that projection while holding (the object is in the air for more than a quarter
//! of a hold). The result reads 1 with the object in the air and 0 with it resting on a
//! surface (negative while it is pressed down).

use super::contact::Contacts;
use super::savgol::{savgol, solve};
use super::{DetectorParams, Series};

/// Frames this close to the hold's ends are left out of the empty arm's fit (ns): the fingers
/// close and open there.
const MARGIN_NS: i64 = 100_000_000;
/// The fewest empty frames, per regressor, to fit the empty arm on.
const FRAMES_PER_TERM: usize = 5;

/// The held-load share per effort sample (1 = the object in the air, 0 = resting), or none
/// when the arm held nothing, has no effort or joints, or the load does not stand out of the
/// residual's noise.
pub fn load_share(
    effort: &(Vec<i64>, Vec<Vec<f64>>),
    joints: &(Vec<i64>, Vec<Vec<f64>>),
    contacts: &Contacts,
    p: &DetectorParams,
) -> Option<Series> {
    let (held_from, held_until) = contacts.held?;
    let (t, e) = effort;
    let n = t.len();
    let nj = e.first()?.len();
    if n < p.savgol_window || nj == 0 || joints.0.is_empty() {
        return None;
    }
    // The joint positions at the effort's samples (nearest).
    let q: Vec<&Vec<f64>> = t
        .iter()
        .map(|&x| {
            let i = joints.0.partition_point(|&s| s < x).min(joints.0.len() - 1);
            let i = if i > 0 && x - joints.0[i - 1] <= joints.0[i] - x { i - 1 } else { i };
            &joints.1[i]
        })
        .collect();
    let held = |x: i64| x >= held_from && held_until.is_none_or(|u| x < u);
    let empty: Vec<usize> =
        (0..n).filter(|&i| t[i] < held_from - MARGIN_NS || held_until.is_some_and(|u| t[i] >= u + MARGIN_NS)).collect();
    let inside: Vec<usize> = (0..n).filter(|&i| held(t[i])).collect();
    if inside.is_empty() {
        return None;
    }
    let secs: Vec<f64> = t.iter().map(|&x| (x - t[0]) as f64 / 1e9).collect();
    let mut residual = vec![vec![0.0; n]; nj];
    for (j, r) in residual.iter_mut().enumerate() {
        let pos: Vec<f64> = q.iter().map(|row| row.get(j).copied().unwrap_or(0.0)).collect();
        let vel = savgol(&derivative(&secs, &pos), p.savgol_window, p.savgol_order);
        let acc = savgol(&derivative(&secs, &vel), p.savgol_window, p.savgol_order);
        // Speed and acceleration only: the arm's joint positions as regressors (a first-order
        // gravity term) made it worse on the simulated set, where the fit's extrapolation to
        // the carry's poses put a load where there was none.
        let row = |i: usize| vec![vel[i], acc[i]];
        let rows: Vec<Vec<f64>> = (0..n).map(row).collect();
        let y: Vec<f64> = e.iter().map(|s| s[j]).collect();
        let fit = fit_linear(&rows, &y, &empty)?;
        *r = savgol(&(0..n).map(|i| y[i] - fit(&rows[i])).collect::<Vec<_>>(), p.savgol_window, p.savgol_order);
    }
    // The load's direction over the joints: the median residual while holding.
    let dir: Vec<f64> = residual.iter().map(|r| median(inside.iter().map(|&i| r[i]).collect())).collect();
    let norm = dir.iter().map(|d| d * d).sum::<f64>().sqrt();
    if norm <= 0.0 {
        return None;
    }
    let proj: Vec<f64> = (0..n).map(|i| (0..nj).map(|j| residual[j][i] * dir[j]).sum::<f64>() / norm).collect();
    let mut held_proj: Vec<f64> = inside.iter().map(|&i| proj[i]).collect();
    held_proj.sort_by(f64::total_cmp);
    let load = held_proj[held_proj.len() * 3 / 4];
    // The empty arm's residual spread (MAD), so that a load within the noise reads as none.
    let empty_proj: Vec<f64> = empty.iter().map(|&i| proj[i]).collect();
    let centre = median(empty_proj.clone());
    let mad = median(empty_proj.iter().map(|v| (v - centre).abs()).collect());
    // A NaN load (a NaN effort sample) is no load either.
    if load.is_nan() || load <= 4.0 * mad.max(1e-12) {
        return None;
    }
    Some(Series { times: t.clone(), values: proj.iter().map(|v| v / load).collect() })
}

/// Least squares of `y` on `rows` (plus a constant) over the samples `use_`: each regressor
/// centred and scaled by its spread there, the ones that do not vary left out. Returns the
/// fitted function, or none with too few samples.
fn fit_linear(rows: &[Vec<f64>], y: &[f64], use_: &[usize]) -> Option<impl Fn(&[f64]) -> f64 + use<>> {
    let dims = rows.first()?.len();
    let m = use_.len() as f64;
    let mean: Vec<f64> = (0..dims).map(|k| use_.iter().map(|&i| rows[i][k]).sum::<f64>() / m.max(1.0)).collect();
    let sd: Vec<f64> = (0..dims)
        .map(|k| (use_.iter().map(|&i| (rows[i][k] - mean[k]).powi(2)).sum::<f64>() / m.max(1.0)).sqrt())
        .collect();
    let keep: Vec<usize> = (0..dims).filter(|&k| sd[k] > 1e-9).collect();
    let terms = keep.len() + 1;
    if use_.len() < FRAMES_PER_TERM * terms {
        return None;
    }
    let x = move |r: &[f64]| -> Vec<f64> {
        std::iter::once(1.0).chain(keep.iter().map(|&k| (r[k] - mean[k]) / sd[k])).collect()
    };
    let mut ata = vec![vec![0.0; terms]; terms];
    let mut aty = vec![0.0; terms];
    for &i in use_ {
        let xi = x(&rows[i]);
        for a in 0..terms {
            aty[a] += xi[a] * y[i];
            for b in 0..terms {
                ata[a][b] += xi[a] * xi[b];
            }
        }
    }
    // A whisper of ridge keeps two regressors that move together (a joint and its speed on a
    // straight move) solvable.
    for (a, row) in ata.iter_mut().enumerate().skip(1) {
        row[a] += 1e-6 * m;
    }
    let beta = solve(ata, aty);
    Some(move |r: &[f64]| x(r).iter().zip(&beta).map(|(a, b)| a * b).sum())
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Central differences per second (`t` in seconds).
fn derivative(t: &[f64], v: &[f64]) -> Vec<f64> {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n.saturating_sub(1)));
            let dt = t[b] - t[a];
            if dt > 0.0 { (v[b] - v[a]) / dt } else { 0.0 }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One joint at 100 Hz, q = sin t, whose effort is 10 + 5 q̇ (gravity and friction of the
    /// empty arm) plus 2 while an object is in the air (1.4–2.6 s) of a hold from 1.0 to 3.0 s.
    /// The empty arm's fit recovers 10 + 5 q̇ exactly, so the share is 1 in the air and 0 on the
    /// table, before and after.
    #[test]
    fn the_share_of_the_held_load_is_one_in_the_air_and_zero_resting() {
        let t: Vec<i64> = (0..400).map(|i| i * 10_000_000).collect();
        let secs = |i: usize| i as f64 / 100.0;
        let q: Vec<Vec<f64>> = (0..400).map(|i| vec![secs(i).sin()]).collect();
        let e: Vec<Vec<f64>> = (0..400)
            .map(|i| {
                let air = if (1.4..2.6).contains(&secs(i)) { 2.0 } else { 0.0 };
                vec![10.0 + 5.0 * secs(i).cos() + air]
            })
            .collect();
        let contacts = Contacts { held: Some((1_000_000_000, Some(3_000_000_000))), ..Contacts::default() };
        let s = load_share(&(t.clone(), e), &(t, q), &contacts, &DetectorParams::default()).expect("a load");
        for (at, want) in [(0.5, 0.0), (1.2, 0.0), (2.0, 1.0), (2.8, 0.0), (3.5, 0.0)] {
            let got = s.at((at * 1e9) as i64).expect("sample");
            assert!((got - want).abs() < 0.01, "share at {at} s: {got}");
        }
        // Nothing held: no load to look for.
        let none = Contacts::default();
        let q: Vec<Vec<f64>> = (0..400).map(|i| vec![secs(i).sin()]).collect();
        let e: Vec<Vec<f64>> = (0..400).map(|i| vec![10.0 + 5.0 * secs(i).cos()]).collect();
        let t: Vec<i64> = (0..400).map(|i| i * 10_000_000).collect();
        assert!(load_share(&(t.clone(), e), &(t, q), &none, &DetectorParams::default()).is_none());
    }
}
