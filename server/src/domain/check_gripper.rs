//! The episode checks on grippers: the measured opening against the commanded one
//! (`gripper_mismatch`) and rapid open/close reversals (`gripper_chatter`). Larger values are
//! more open (ALOHA's normalized gripper, a parallel gripper's width). A grasp stalls the
//! measured opening *above* the commanded one (the object is in the way), so only a measured
//! opening *below* the command counts as a mismatch: a gripper that does not open, or reads
//! closed when it was told to open; and only while the gripper is not on its way to the
//! command (a slow gripper catching up is not a fault).

use super::checks::{CheckThresholds, Flag, Severity, ToFrame};

/// One gripper channel: its stream and channel names, sample times (ns) and values.
#[derive(Clone, Copy, Debug)]
pub struct Channel<'a> {
    /// The stream's name.
    pub stream: &'a str,
    /// The channel's name.
    pub channel: &'a str,
    /// Sample times, ns.
    pub times: &'a [i64],
    /// One value per sample.
    pub values: &'a [f64],
}

/// Speed toward the command (share of the range per second) that counts as catching up.
const CATCHING_UP: f64 = 0.2;

fn range(v: &[f64]) -> f64 {
    let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if hi > lo { hi - lo } else { 0.0 }
}

/// Linear interpolation of `c` at `t` (clamped at the ends).
fn value_at(c: &Channel, t: i64) -> f64 {
    let i = c.times.partition_point(|&x| x < t);
    match (i.checked_sub(1), c.times.get(i)) {
        (_, Some(&ti)) if ti == t => c.values[i],
        (Some(p), Some(&ti)) => {
            let w = (t - c.times[p]) as f64 / (ti - c.times[p]) as f64;
            c.values[p] * (1.0 - w) + c.values[i] * w
        }
        (Some(p), None) => c.values[p],
        (None, _) => c.values.first().copied().unwrap_or(0.0),
    }
}

/// Runs of `measured` samples more closed than `commanded` by over `gripper_mismatch` of the
/// commanded range while not catching up, lasting `gripper_mismatch_secs` or longer.
pub fn mismatch_flags(commanded: &Channel, measured: &Channel, reference: &[i64], t: &CheckThresholds) -> Vec<Flag> {
    let span = range(commanded.values);
    let n = measured.times.len().min(measured.values.len());
    if span <= 0.0 || n < 2 || commanded.times.is_empty() {
        return Vec::new();
    }
    let gap = |i: usize| (value_at(commanded, measured.times[i]) - measured.values[i]) / span;
    // Speed of the measured opening over the last 100 ms, as a share of the range per second.
    let speed = |i: usize| {
        let a = measured.times.partition_point(|&x| x < measured.times[i] - 100_000_000).min(i);
        if i > a {
            (measured.values[i] - measured.values[a]) / span / ((measured.times[i] - measured.times[a]) as f64 / 1e9)
        } else {
            0.0
        }
    };
    let bad: Vec<bool> = (0..n).map(|i| gap(i) > t.gripper_mismatch && speed(i) < CATCHING_UP).collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        if !bad[i] {
            i += 1;
            continue;
        }
        let a = i;
        while i + 1 < n && bad[i + 1] {
            i += 1;
        }
        let b = i;
        i += 1;
        let secs = (measured.times[b] - measured.times[a]) as f64 / 1e9;
        if secs < t.gripper_mismatch_secs {
            continue;
        }
        let worst = (a..=b).map(gap).fold(0.0, f64::max);
        let frames = (reference.frame_at(measured.times[a]), reference.frame_at(measured.times[b]));
        out.push(Flag {
            code: "gripper_mismatch".into(),
            severity: Severity::Warn,
            camera: None,
            stream: Some(measured.stream.to_owned()),
            channel: Some(measured.channel.to_owned()),
            start_frame: frames.0,
            end_frame: frames.1,
            value: worst,
            threshold: t.gripper_mismatch,
            detail: format!(
                "{}/{}: {:.0}% of the range more closed than commanded ({}/{}) for {secs:.2} s (frames {}–{})",
                measured.stream,
                measured.channel,
                worst * 100.0,
                commanded.stream,
                commanded.channel,
                frames.0,
                frames.1
            ),
        });
    }
    out
}

/// The times of a channel's direction reversals: turning points of a zig-zag whose swings
/// are at least `gripper_chatter_swing` of the range and six times the sample noise.
pub fn reversals(c: &Channel, t: &CheckThresholds) -> Vec<i64> {
    let n = c.values.len().min(c.times.len());
    if n < 3 {
        return Vec::new();
    }
    let mut steps: Vec<f64> = c.values.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    steps.sort_by(f64::total_cmp);
    let noise = steps[steps.len() / 2] * 1.4826 / std::f64::consts::SQRT_2;
    let swing = (t.gripper_chatter_swing * range(&c.values[..n])).max(6.0 * noise);
    if swing <= 0.0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    let (mut extreme, mut at, mut dir) = (c.values[0], 0usize, 0i8);
    for i in 1..n {
        let v = c.values[i];
        match dir {
            0 if (v - extreme).abs() >= swing => {
                dir = if v > extreme { 1 } else { -1 };
                (extreme, at) = (v, i);
            }
            0 => {}
            1 if v > extreme => (extreme, at) = (v, i),
            -1 if v < extreme => (extreme, at) = (v, i),
            d if (v - extreme).abs() >= swing => {
                out.push(c.times[at]);
                dir = -d;
                (extreme, at) = (v, i);
            }
            _ => {}
        }
    }
    out
}

/// Chatter: `gripper_chatter_reversals` or more reversals within `gripper_chatter_secs`; one
/// finding per cluster, from its first reversal to its last.
pub fn chatter_flags(c: &Channel, reference: &[i64], t: &CheckThresholds) -> Vec<Flag> {
    let rev = reversals(c, t);
    let k = t.gripper_chatter_reversals.max(2);
    let window = (t.gripper_chatter_secs * 1e9) as i64;
    let mut marked = vec![false; rev.len()];
    for i in 0..rev.len().saturating_sub(k - 1) {
        if rev[i + k - 1] - rev[i] <= window {
            marked[i..i + k].iter_mut().for_each(|m| *m = true);
        }
    }
    let mut out = Vec::new();
    let mut i = 0;
    while i < rev.len() {
        if !marked[i] {
            i += 1;
            continue;
        }
        let a = i;
        while i + 1 < rev.len() && marked[i + 1] {
            i += 1;
        }
        let count = i - a + 1;
        let frames = (reference.frame_at(rev[a]), reference.frame_at(rev[i]));
        out.push(Flag {
            code: "gripper_chatter".into(),
            severity: Severity::Warn,
            camera: None,
            stream: Some(c.stream.to_owned()),
            channel: Some(c.channel.to_owned()),
            start_frame: frames.0,
            end_frame: frames.1,
            value: count as f64,
            threshold: k as f64,
            detail: format!(
                "{}/{}: {count} open/close reversals in {:.2} s (frames {}–{}): chattering",
                c.stream,
                c.channel,
                (rev[i] - rev[a]) as f64 / 1e9,
                frames.0,
                frames.1
            ),
        });
        i += 1;
    }
    out
}

/// Which channels are grippers: measured ones are every channel of a `gripper` stream and
/// the channels named `*gripper*` of `joint_position` streams; commanded ones the `*gripper*`
/// channels of `action` streams (a one-channel `action` stream named `*gripper*` too). Given
/// `(kind, stream name, channel names)` per stream, returns the measured and commanded
/// channels as (stream, channel) indices and the pairs compared: same channel name, or the
/// only measured with the only commanded one.
pub type GripperChannels = (Vec<(usize, usize)>, Vec<(usize, usize)>, Vec<((usize, usize), (usize, usize))>);

/// See [`GripperChannels`].
pub fn gripper_channels(streams: &[(&str, &str, &[String])]) -> GripperChannels {
    let g = |s: &str| s.to_ascii_lowercase().contains("gripper");
    let (mut measured, mut commanded) = (Vec::new(), Vec::new());
    for (s, (kind, name, channels)) in streams.iter().enumerate() {
        for (c, ch) in channels.iter().enumerate() {
            match *kind {
                "gripper" => measured.push((s, c)),
                k if k.starts_with("joint_position") && g(ch) => measured.push((s, c)),
                "action" if g(ch) || (channels.len() == 1 && g(name)) => commanded.push((s, c)),
                _ => {}
            }
        }
    }
    let name = |(s, c): (usize, usize)| streams[s].2[c].as_str();
    let mut pairs: Vec<_> =
        measured.iter().filter_map(|&m| commanded.iter().find(|&&c| name(c) == name(m)).map(|&c| (m, c))).collect();
    if pairs.is_empty() && measured.len() == 1 && commanded.len() == 1 {
        pairs.push((measured[0], commanded[0]));
    }
    (measured, commanded, pairs)
}

#[cfg(test)]
#[path = "check_gripper_tests.rs"]
mod tests;
