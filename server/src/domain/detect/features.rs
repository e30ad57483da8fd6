//! Per-frame features for the phase model, on the reference camera's timeline: joint speed,
//! gripper opening and its velocity, |F|, and the contact detector's holding state. Each is
//! scaled so that one set of default parameters fits many rigs: speed by the episode's 95th
//! percentile, the opening by the gripper's range, the force by the onset threshold. The last
//! feature, the force's distance from the held load (|F| − the median |F| while holding), is
//! what a wrist sensor says at lift-off (the load appears) and touch-down (the surface takes
//! it, or the object is pressed onto it). A feature the episode cannot give is NaN (the model
//! skips it).

use super::contact::{Contacts, gripper_range};
use super::savgol::savgol;
use super::{ArmSignals, DetectorParams, Series};

/// Feature names, in the order of a frame's vector.
pub const FEATURES: [&str; 6] = ["speed", "opening", "opening_velocity", "force", "contact", "load_change"];

/// One frame's features.
pub type Frame = [f64; FEATURES.len()];

/// The features of every reference frame of one arm.
pub fn frames(sig: &ArmSignals, contacts: &Contacts, reference: &[i64], p: &DetectorParams) -> Vec<Frame> {
    let speed = sig.joints.as_ref().map(|(t, q)| joint_speed(t, q, p));
    let grip = sig.opening.as_ref().and_then(|o| {
        let (lo, hi) = gripper_range(o, sig.command.as_ref())?;
        let g = savgol(&o.values, p.savgol_window, p.savgol_order);
        let share: Vec<f64> = g.iter().map(|v| (v - lo) / (hi - lo)).collect();
        let vel = derivative(&o.times, &share);
        Some((Series { times: o.times.clone(), values: share }, Series { times: o.times.clone(), values: vel }))
    });
    let force = sig.force.as_ref().map(|f| Series {
        times: f.times.clone(),
        values: savgol(&f.values, p.savgol_window, p.savgol_order)
            .iter()
            .map(|v| (v / p.force_onset_n).min(10.0))
            .collect(),
    });
    let val = |s: &Option<Series>, t: i64| s.as_ref().and_then(|s| s.at(t)).unwrap_or(f64::NAN);
    let load = contacts.load_n.map(|l| l / p.force_onset_n);
    let (open, vel) = match grip {
        Some((a, b)) => (Some(a), Some(b)),
        None => (None, None),
    };
    reference
        .iter()
        .map(|&t| {
            [
                val(&speed, t),
                val(&open, t),
                val(&vel, t).clamp(-5.0, 5.0),
                val(&force, t),
                if contacts.held.is_some() || sig.opening.is_some() || sig.force.is_some() {
                    f64::from(u8::from(contacts.holding(t)))
                } else {
                    f64::NAN
                },
                load.map_or(f64::NAN, |l| (val(&force, t) - l).abs().min(10.0)),
            ]
        })
        .collect()
}

/// Joint speed |dq/dt| per sample, smoothed, divided by its 95th percentile over the episode.
fn joint_speed(t: &[i64], q: &[Vec<f64>], p: &DetectorParams) -> Series {
    let n = t.len();
    let raw: Vec<f64> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n.saturating_sub(1)));
            let dt = (t[b] - t[a]) as f64 / 1e9;
            if dt <= 0.0 {
                return 0.0;
            }
            q[b].iter().zip(&q[a]).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt() / dt
        })
        .collect();
    let s = savgol(&raw, p.savgol_window, p.savgol_order);
    let mut sorted: Vec<f64> = s.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let top = sorted.get(sorted.len() * 95 / 100).copied().unwrap_or(0.0);
    let scale = if top > 1e-12 { top } else { 1.0 };
    Series { times: t.to_vec(), values: s.iter().map(|v| (v / scale).max(0.0)).collect() }
}

/// Central differences per second.
fn derivative(t: &[i64], v: &[f64]) -> Vec<f64> {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n.saturating_sub(1)));
            let dt = (t[b] - t[a]) as f64 / 1e9;
            if dt > 0.0 { (v[b] - v[a]) / dt } else { 0.0 }
        })
        .collect()
}
