//! Per-frame features for the phase model, on the reference camera's timeline: joint speed,
//! gripper opening and its velocity, |F|, and the contact detector's holding state. Each is
//! scaled so that one set of default parameters fits many rigs: speed by the episode's 95th
//! percentile, the opening by the gripper's range, the force by the onset threshold (or by the
//! held load, when that is more than twice what the prototypes expect of transport). The last
//! feature, the force's distance from the held load (|F| − the median |F| while holding), is
//! what a wrist sensor says at lift-off (the load appears) and touch-down (the surface takes
//! it, or the object is pressed onto it). Without a wrist sensor, the last two come from the
//! load the joints' efforts carry (`effort::load_share`). A feature the episode cannot give is
//! NaN (the model skips it).

use super::contact::{Contacts, gripper_range};
use super::savgol::savgol;
use super::{ArmSignals, DetectorParams, Series};

/// Feature names, in the order of a frame's vector.
pub const FEATURES: [&str; 6] = ["speed", "opening", "opening_velocity", "force", "contact", "load_change"];

/// One frame's features.
pub type Frame = [f64; FEATURES.len()];

/// The force feature of a held load (× onset) that the default transport prototype expects.
const TRANSPORT_LOAD: f64 = 1.2;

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
    // A held load well beyond what the prototypes expect of transport (more than twice: a
    // heavy object, or a wrist that also feels the grip, as the demo's does at 4.5 onsets)
    // puts the force feature in units of that load, so that a held frame reads about as the
    // prototypes expect; without it every held frame looked like the wide `place` prototype.
    // Within twice, the feature stays in onsets as it was (the prototypes' variance covers it,
    // and the simulated set's features, loads of about 1.2 onsets, are unchanged).
    let unit = load.filter(|l| *l > 2.0 * TRANSPORT_LOAD).map_or(1.0, |l| l / TRANSPORT_LOAD);
    // Without a wrist sensor, the joints' efforts show the same load change: the share of the
    // held load the joints carry (1 in the air, 0 resting), in the force's units of a held
    // load (`TRANSPORT_LOAD`), so that the same prototypes read it.
    let carried = match (&sig.force, &sig.effort, &sig.joints) {
        (None, Some(e), Some(j)) => super::effort::load_share(e, j, contacts, p),
        _ => None,
    };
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
                match &carried {
                    Some(c) => c.at(t).map_or(f64::NAN, |s| (s.abs() * TRANSPORT_LOAD).min(10.0)),
                    None => val(&force, t) / unit,
                },
                if contacts.held.is_some() || sig.opening.is_some() || sig.force.is_some() {
                    f64::from(u8::from(contacts.holding(t)))
                } else {
                    f64::NAN
                },
                match (&carried, load) {
                    (Some(c), _) => c.at(t).map_or(f64::NAN, |s| ((s - 1.0).abs() * TRANSPORT_LOAD).min(10.0)),
                    (None, Some(l)) => (val(&force, t) - l).abs().min(10.0),
                    (None, None) => f64::NAN,
                },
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A 100 Hz force-only arm holding `held_n` from 0.2 s to 0.8 s, its frames at 10 Hz.
    fn force_feature(held_n: f64) -> Vec<f64> {
        let times: Vec<i64> = (0..100).map(|i| i * 10_000_000).collect();
        let values: Vec<f64> = (0..100).map(|i| if (20..80).contains(&i) { held_n } else { 0.0 }).collect();
        let sig = ArmSignals { force: Some(Series { times, values }), ..ArmSignals::default() };
        let contacts =
            Contacts { held: Some((200_000_000, Some(800_000_000))), load_n: Some(held_n), ..Contacts::default() };
        let reference: Vec<i64> = (0..10).map(|i| i * 100_000_000).collect();
        frames(&sig, &contacts, &reference, &DetectorParams::default()).iter().map(|f| f[3]).collect()
    }

    #[test]
    fn the_force_feature_is_in_onsets_unless_the_held_load_is_far_above_transports() {
        // 2.4 N held, 1.2 onsets of 2 N: within twice the transport prototype, left in onsets.
        let light = force_feature(2.4);
        assert!((light[5] - 1.2).abs() < 1e-9, "{light:?}");
        // 4.8 N is exactly twice: still onsets (2.4).
        assert!((force_feature(4.8)[5] - 2.4).abs() < 1e-9);
        // 9 N (4.5 onsets): in units of the load, scaled to the prototype's 1.2.
        let heavy = force_feature(9.0);
        assert!((heavy[5] - 1.2).abs() < 1e-9, "{heavy:?}");
        assert!(heavy[0].abs() < 1e-9, "no load before the touch: {heavy:?}");
    }
}
