//! Contact events per arm (first contact, stable grasp, release) from whatever the episode
//! has, fused:
//!
//! - **force** (the practitioner's detector, `shared/domain.md` "Automation"): |F| smoothed
//!   with Savitzky–Golay; first contact = the first sample above the onset threshold; stable
//!   grasp = the first sample from which it stays above for the stable window; release = the
//!   first sample after the stable grasp below the release threshold.
//! - **gripper**: a parallel gripper that closes and stalls above its fully-closed position
//!   holds something (the command goes on closing, the fingers do not follow); once the
//!   command is well beyond the fingers it squeezes (stable grasp); the fingers moving away
//!   from the held opening release it, opening (let go) or closing (the object slipped out).
//!
//! A wrist F/T sensor measures the net wrench: a grasp's squeeze cancels inside the hand and a
//! held object reads as its weight, so from F/T alone "first contact" is often the lift and
//! "release" the touch-down. With a gripper signal the gripper decides the timing and the
//! force confirms it (higher confidence); without one the force detector stands alone, with a
//! lower confidence.
//!
//! Without a gripper command (many recorders keep only the measured width) the fully-closed
//! position is unknown and the fingers' timing is soft: a stall at the bottom of the measured
//! range is a grasp when the force shows a load, and the force times the touch while the
//! fingers close and the release while they open ([`refine_without_command`]).

use super::savgol::savgol;
use super::{ArmSignals, DetectorParams, Series, TimedEvent};

/// How a held object was let go.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReleaseKind {
    /// The gripper opened.
    Opened,
    /// The fingers closed past the held opening: the object slipped out.
    Lost,
    /// Only the force says so (no gripper signal).
    ForceOnly,
}

/// The practitioner's detector on |F|: indices of first contact, stable grasp, release.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ForceEvents {
    pub first: Option<usize>,
    pub stable: Option<usize>,
    pub release: Option<usize>,
    /// The smoothed magnitude.
    pub smooth: Vec<f64>,
}

/// Runs the practitioner's detector on a force magnitude (exactly as the guide's code does).
pub fn force_events(values: &[f64], p: &DetectorParams) -> ForceEvents {
    let smooth = savgol(values, p.savgol_window, p.savgol_order);
    let above = |i: usize| smooth[i] > p.force_onset_n;
    let first = (0..smooth.len()).find(|&i| above(i));
    let w = p.force_stable_samples;
    let stable = first.and_then(|f| (f..smooth.len().saturating_sub(w)).find(|&i| (i..i + w).all(above)));
    let release = stable.and_then(|s| (s..smooth.len()).find(|&i| smooth[i] < p.force_release_n));
    ForceEvents { first, stable, release, smooth }
}

/// A grasp the gripper signal shows: sample indices into the opening series.
#[derive(Clone, Debug, PartialEq)]
pub struct GripperGrasp {
    /// Where the fingers stalled on the object.
    pub contact: usize,
    /// Where the command went beyond the fingers by the squeeze share (or the stall held).
    pub stable: usize,
    /// Where the fingers left the held opening, and how.
    pub release: Option<(usize, ReleaseKind)>,
    /// The held opening, as a share of the gripper's range above fully closed.
    pub held_share: f64,
}

/// The gripper's range: (fully closed, fully open) from the command when there is one (it
/// reaches both ends), else from the measured opening.
pub fn gripper_range(opening: &Series, command: Option<&Series>) -> Option<(f64, f64)> {
    let vals = command.map_or(&opening.values, |c| &c.values);
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (hi - lo > 1e-9 && lo.is_finite()).then_some((lo, hi))
}

/// Finds the first grasp in a gripper's measured opening (and its command, if recorded).
///
/// `force` is the smoothed |F| (when the episode has one). Without a command, the closed end
/// of the range is only the smallest opening measured, and a gripper that held something
/// every time it closed (most demonstrations) never reads fully closed: its stall on the
/// object sits at the bottom of the range. There a stall counts as a grasp when the force
/// shows a load on the fingers (above the onset threshold); fingers that closed on nothing
/// read no load.
pub fn gripper_grasp(
    opening: &Series,
    command: Option<&Series>,
    force: Option<&Series>,
    p: &DetectorParams,
) -> Option<GripperGrasp> {
    let (lo, hi) = gripper_range(opening, command)?;
    let range = hi - lo;
    let g = savgol(&opening.values, p.savgol_window, p.savgol_order);
    let t = &opening.times;
    let n = g.len();
    if n < 3 {
        return None;
    }
    let speed = |i: usize| {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let dt = (t[b] - t[a]) as f64 / 1e9;
        if dt > 0.0 { (g[b] - g[a]) / dt } else { 0.0 }
    };
    let margin = p.release_share * range;
    let cmd = |i: usize| command.and_then(|c| c.at(t[i]));
    // Stalled: slower than the parameter, or than the sensor's own noise (five median
    // absolute speeds: most of an episode the fingers rest, open or on the object).
    let mut abs: Vec<f64> = (0..n).map(|i| speed(i).abs()).collect();
    abs.sort_by(f64::total_cmp);
    let still = (p.stall_speed * range).max(5.0 * abs[n / 2]);
    let loaded = |i: usize| command.is_none() && force.and_then(|f| f.at(t[i])).is_some_and(|f| f > p.force_onset_n);
    let blocked = |i: usize| {
        speed(i).abs() < still
            && (g[i] > lo + margin || loaded(i))
            && g[i] < hi - margin
            && cmd(i).is_none_or(|c| c < g[i] - margin / 4.0)
    };
    let stall_ns = (p.stall_secs * 1e9) as i64;
    let mut i = 0;
    let (start, end) = loop {
        while i < n && !blocked(i) {
            i += 1;
        }
        if i >= n {
            return None;
        }
        let s = i;
        while i < n && blocked(i) {
            i += 1;
        }
        if t[i - 1] - t[s] >= stall_ns {
            break (s, i);
        }
    };
    // The stall shows once the smoothed speed has fallen; the fingers arrived where they
    // stopped a little earlier: back to the first sample already at the stalled opening.
    let start = (0..start).rev().take_while(|&j| (g[j] - g[start]).abs() <= margin / 4.0).last().unwrap_or(start);
    // With a command: the squeeze builds as it goes on closing; without: the stall itself.
    let squeezing = |k: usize| cmd(k).is_some_and(|c| c <= g[k] - p.squeeze_share * range);
    let stable = (start..end)
        .find(|&k| squeezing(k))
        .unwrap_or_else(|| (start..end).find(|&k| t[k] - t[start] >= stall_ns).unwrap_or(start));
    let settle_end = (stable..n).find(|&k| t[k] - t[stable] >= stall_ns).unwrap_or(stable);
    let mut held: Vec<f64> = g[stable..=settle_end].to_vec();
    held.sort_by(f64::total_cmp);
    let held = held[held.len() / 2];
    let release = (settle_end..n).find(|&k| (g[k] - held).abs() > margin).map(|k| {
        let kind = if g[k] > held { ReleaseKind::Opened } else { ReleaseKind::Lost };
        // Back to where the fingers started to move away: as long as they kept moving the
        // same way (the held opening may have drifted while squeezing, so its value is no
        // mark of the start).
        // On the raw samples: smoothing would spread the start back by half its window.
        let raw = &opening.values;
        let away = |j: usize| if kind == ReleaseKind::Opened { raw[j] > raw[j - 1] } else { raw[j] < raw[j - 1] };
        let onset = (stable + 1..=k).rev().take_while(|&j| away(j)).last().map_or(k, |j| j - 1);
        (onset, kind)
    });
    Some(GripperGrasp { contact: start, stable, release, held_share: (held - lo) / range })
}

/// What the fused detector found on one arm.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Contacts {
    pub events: Vec<TimedEvent>,
    /// Holding: from the first contact to the release (ns), if a grasp was found.
    pub held: Option<(i64, Option<i64>)>,
    /// How the object was let go, if it was.
    pub release: Option<ReleaseKind>,
    /// Median smoothed |F| while holding (the object's weight on a wrist sensor), N.
    pub load_n: Option<f64>,
    /// Whether the force saw the release: with a gripper but no command, the load left while
    /// the fingers opened (a load gone before they opened was a drop or a set-down, which the
    /// measured opening alone cannot tell apart); without a gripper, the force's own release.
    pub release_by_force: bool,
}

impl Contacts {
    /// Whether the arm holds something at `t_ns`.
    pub fn holding(&self, t_ns: i64) -> bool {
        self.held.is_some_and(|(a, b)| t_ns >= a && b.is_none_or(|b| t_ns < b))
    }
}

/// Two event times agree when they are this close (about 5 frames at 30 fps).
const AGREE_NS: i64 = 170_000_000;

/// The fused contact events of one arm.
pub fn detect(sig: &ArmSignals, p: &DetectorParams) -> Contacts {
    let force = sig.force.as_ref().map(|f| (f, force_events(&f.values, p)));
    let ft = |i: Option<usize>| force.as_ref().and_then(|(f, _)| i.map(|i| f.times[i]));
    let f_first = force.as_ref().and_then(|(_, e)| ft(e.first));
    let f_stable = force.as_ref().and_then(|(_, e)| ft(e.stable));
    let f_release = force.as_ref().and_then(|(_, e)| ft(e.release));
    let smooth = force.as_ref().map(|(f, e)| Series { times: f.times.clone(), values: e.smooth.clone() });
    let grasp =
        sig.opening.as_ref().and_then(|o| gripper_grasp(o, sig.command.as_ref(), smooth.as_ref(), p).map(|g| (o, g)));
    let agree = |a: i64, b: Option<i64>| b.is_some_and(|b| (a - b).abs() <= AGREE_NS);
    let ev = |kind, t_ns, confidence: f64| TimedEvent { kind, t_ns, arm: sig.arm.clone(), confidence };
    let mut out = Contacts::default();
    match grasp {
        Some((o, g)) => {
            let (mut tc, ts) = (o.times[g.contact], o.times[g.stable]);
            let mut tr = g.release.map(|(i, _)| o.times[i]);
            if sig.command.is_none()
                && let Some(f) = &smooth
            {
                let refined = refine_without_command(o, &g, f, p, tc, tr);
                (tc, tr, out.release_by_force) = refined;
            }
            let load = force.as_ref().map(|(f, e)| median_between(&f.times, &e.smooth, ts, tr));
            let loaded = load.is_some_and(|l| l > p.force_onset_n * 0.5);
            out.events.push(ev("first_contact", tc, if agree(tc, f_first) { 0.95 } else { 0.8 }));
            out.events.push(ev("stable_grasp", ts, if agree(ts, f_stable) || loaded { 0.9 } else { 0.75 }));
            if let (Some(tr), Some((_, kind))) = (tr, g.release) {
                let base = if kind == ReleaseKind::Opened { 0.85 } else { 0.8 };
                out.events.push(ev("release", tr, if agree(tr, f_release) || loaded { base + 0.1 } else { base }));
                out.release = Some(kind);
            }
            out.held = Some((tc, tr));
            out.load_n = load;
        }
        None if sig.opening.is_some() => {
            // The gripper never held anything. A force onset alone is then more often the
            // hand's own inertia (a wrist sensor weighs the hand's acceleration too) than a
            // touch: nothing is reported.
        }
        None => {
            if let Some(t) = f_first {
                out.events.push(ev("first_contact", t, 0.7));
            }
            if let Some(t) = f_stable {
                out.events.push(ev("stable_grasp", t, 0.6));
                out.held = Some((f_first.unwrap_or(t), f_release));
            }
            if let Some(t) = f_release {
                out.events.push(ev("release", t, 0.6));
                out.release = Some(ReleaseKind::ForceOnly);
                out.release_by_force = true;
            }
            out.load_n =
                force.as_ref().map(|(f, e)| median_between(&f.times, &e.smooth, f_stable.unwrap_or(0), f_release));
        }
    }
    out
}

/// Without a command the gripper times contact and release only by its own motion: the
/// fingers slowing to a stop at the end of their closing (the touch came earlier, somewhere
/// in the closing), and starting to open (the object is free later, once the fingers have let
/// go of it). The force then times them better: the first sample above the onset threshold
/// while the fingers were closing is the touch, and the first below the release threshold
/// while they were opening (if the force still held the load when they started) is the
/// release. A force change outside those motions (a wrist sensor's lift-off and touch-down)
/// leaves the gripper's timing alone.
/// Returns the contact and release times and whether the force saw the release (the load
/// left while the fingers opened).
fn refine_without_command(
    o: &Series,
    g: &GripperGrasp,
    f: &Series,
    p: &DetectorParams,
    tc: i64,
    tr: Option<i64>,
) -> (i64, Option<i64>, bool) {
    let Some((lo, hi)) = gripper_range(o, None) else { return (tc, tr, false) };
    let open = |v: f64| v >= hi - p.release_share * (hi - lo);
    let v = &o.values;
    // The closing began at the last fully open sample before the stall.
    let closing_from = (0..g.contact).rev().find(|&i| open(v[i])).map_or(o.times[0], |i| o.times[i]);
    let touch = f.times.iter().zip(&f.values).find(|(t, v)| **t >= closing_from && **t <= tc && **v > p.force_onset_n);
    let tc = touch.map_or(tc, |(t, _)| *t);
    let Some(tr) = tr else { return (tc, None, false) };
    let i = o.times.partition_point(|&t| t < tr);
    let opened = (i..v.len()).find(|&k| open(v[k])).map_or(i64::MAX, |k| o.times[k]);
    let held = f.at(tr).is_some_and(|x| x > p.force_onset_n);
    let free = f.times.iter().zip(&f.values).find(|(t, v)| **t >= tr && **t <= opened && **v < p.force_release_n);
    match free {
        Some((t, _)) if held => (tc, Some(*t), true),
        _ => (tc, Some(tr), false),
    }
}

/// The median of `v` over samples with `from ≤ t < until`.
fn median_between(t: &[i64], v: &[f64], from: i64, until: Option<i64>) -> f64 {
    let mut x: Vec<f64> =
        t.iter().zip(v).filter(|(t, _)| **t >= from && until.is_none_or(|u| **t < u)).map(|(_, v)| *v).collect();
    if x.is_empty() {
        return 0.0;
    }
    x.sort_by(f64::total_cmp);
    x[x.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(rate_hz: f64, v: Vec<f64>) -> Series {
        let times = (0..v.len()).map(|i| (i as f64 * 1e9 / rate_hz) as i64).collect();
        Series { times, values: v }
    }

    #[test]
    fn the_practitioners_force_detector() {
        // 0 N, then 5 N from sample 20 to 59, then 0. The answers are the guide's Python code
        // run on the same input with SciPy's savgol_filter: first 20, stable 20, release 61
        // (the smoothed fall reads 1.667 N at 60, 0.238 N at 61).
        let v: Vec<f64> = (0..100).map(|i| if (20..60).contains(&i) { 5.0 } else { 0.0 }).collect();
        let e = force_events(&v, &DetectorParams::default());
        assert_eq!(e.first, Some(20));
        assert_eq!(e.stable, Some(20));
        assert_eq!(e.release, Some(61));
        let short: Vec<f64> = (0..100).map(|i| if (20..25).contains(&i) { 5.0 } else { 0.0 }).collect();
        let e = force_events(&short, &DetectorParams::default());
        assert!(e.first.is_some() && e.stable.is_none(), "a 5-sample touch is no stable grasp");
    }

    #[test]
    fn a_gripper_that_stalls_on_an_object_then_opens() {
        // Command closes from 1 to 0 over samples 10..60; the object stops the fingers at 0.5.
        let cmd: Vec<f64> = (0..200)
            .map(|i| {
                if i < 10 {
                    1.0
                } else if i < 60 {
                    1.0 - (i - 10) as f64 / 50.0
                } else if i < 150 {
                    0.0
                } else {
                    1.0
                }
            })
            .collect();
        let meas: Vec<f64> = cmd
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                if (35..160).contains(&i) {
                    0.5f64.max(if i >= 150 { c.min(0.5 + (i - 150) as f64 * 0.05) } else { 0.5 })
                } else {
                    c.max(0.0)
                }
            })
            .collect();
        let p = DetectorParams::default();
        let g = gripper_grasp(&series(100.0, meas), Some(&series(100.0, cmd)), None, &p).expect("a grasp");
        assert!((34..=38).contains(&g.contact), "contact {}", g.contact);
        assert!(g.stable >= g.contact && g.stable <= 42, "stable {}", g.stable);
        let (r, kind) = g.release.expect("released");
        assert_eq!(kind, ReleaseKind::Opened);
        assert!((149..=152).contains(&r), "release {r}");
    }
}
