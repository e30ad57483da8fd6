//! Reading what the detectors need from an episode's media, per arm: the wrist force
//! magnitude, the gripper's measured and commanded opening, the arm's joint positions.
//! Streams are found by kind and channel name, so native files, ALOHA (`qpos` with
//! `left_gripper`… channels, `action` with the commands) and the other formats all work:
//!
//! - force: a `wrench` stream (for a lane: the one whose name has the arm in it), channels
//!   `fx, fy, fz` (or its first three);
//! - opening: a `gripper` stream's first channel, else a `*gripper*` channel of a
//!   `joint_position` stream;
//! - command: a `*gripper*` channel of an `action` stream;
//! - joints: the first `joint_position` stream without its gripper channels;
//! - effort: the same joints' channels of a stream named `…effort` (ALOHA's `effort`).
//!
//! For a lane (`left`, `right`), a channel belongs to the arm when its name starts with the
//! arm's name (or the stream's name has it).

use crate::domain::detect::{ArmSignals, Series};
use crate::domain::{EpisodeDetail, Stream};
use crate::media::EpisodeMedia;
use std::io;

/// The signals of each lane (`[None]` for one arm, `left` and `right` for two).
pub fn arm_signals(media: &EpisodeMedia, lanes: &[Option<&str>]) -> io::Result<Vec<ArmSignals>> {
    let e: &EpisodeDetail = media.detail();
    let mut out = Vec::new();
    for &arm in lanes {
        let mine = |s: &Stream, ch: &str| arm.is_none_or(|a| ch.starts_with(a) || s.name.contains(a));
        let wrench = e.streams.iter().find(|s| s.kind == "wrench" && arm.is_none_or(|a| s.name.contains(a)));
        let force = match wrench {
            Some(s) => {
                let idx: Vec<usize> = ["fx", "fy", "fz"]
                    .iter()
                    .filter_map(|n| s.channel_names.iter().position(|c| c.ends_with(n)))
                    .collect();
                let idx = if idx.len() == 3 { idx } else { (0..s.channel_names.len().min(3)).collect() };
                let cols: Vec<Vec<f64>> = idx.iter().map(|&c| read(media, s, c)).collect::<io::Result<_>>()?;
                let n = cols.first().map_or(0, Vec::len);
                let values = (0..n).map(|i| cols.iter().map(|c| c[i] * c[i]).sum::<f64>().sqrt()).collect();
                Some(Series { times: times(media, s)?, values })
            }
            None => None,
        };
        let gripper_channel = |kinds: &[&str]| {
            e.streams.iter().find_map(|s| {
                if !kinds.contains(&s.kind.as_str()) {
                    return None;
                }
                if s.kind == "gripper" && arm.is_none_or(|a| s.name.contains(a)) {
                    return Some((s, 0));
                }
                s.channel_names.iter().position(|c| c.contains("gripper") && mine(s, c)).map(|c| (s, c))
            })
        };
        let series = |found: Option<(&Stream, usize)>| -> io::Result<Option<Series>> {
            found.map(|(s, c)| Ok(Series { times: times(media, s)?, values: read(media, s, c)? })).transpose()
        };
        let opening = series(gripper_channel(&["gripper", "joint_position"]))?;
        let command = series(gripper_channel(&["action"]))?;
        let joint_stream = e.streams.iter().find(|s| s.kind == "joint_position");
        let joint_idx: Vec<usize> = joint_stream.map_or_else(Vec::new, |s| {
            (0..s.channel_names.len())
                .filter(|&c| !s.channel_names[c].contains("gripper") && mine(s, &s.channel_names[c]))
                .collect()
        });
        let joints = match joint_stream {
            Some(s) if !joint_idx.is_empty() => Some(matrix(media, s, &joint_idx)?),
            _ => None,
        };
        // The efforts of the same joints, by channel name (ALOHA's `effort` stream beside its
        // `qpos`, a JointState's `…/effort` beside its `…/position`).
        let effort_stream = e.streams.iter().find(|s| s.kind != "joint_position" && s.name.ends_with("effort"));
        let effort = match (joint_stream, effort_stream) {
            (Some(j), Some(s)) if !joint_idx.is_empty() => {
                let idx: Option<Vec<usize>> =
                    joint_idx.iter().map(|&c| s.channel_names.iter().position(|n| *n == j.channel_names[c])).collect();
                idx.map(|idx| matrix(media, s, &idx)).transpose()?
            }
            _ => None,
        };
        out.push(ArmSignals { arm: arm.map(str::to_owned), force, opening, command, joints, effort });
    }
    Ok(out)
}

/// Channels `idx` of a stream, as (times, one row per sample).
fn matrix(media: &EpisodeMedia, s: &Stream, idx: &[usize]) -> io::Result<(Vec<i64>, Vec<Vec<f64>>)> {
    let cols: Vec<Vec<f64>> = idx.iter().map(|&c| read(media, s, c)).collect::<io::Result<_>>()?;
    let n = cols.first().map_or(0, Vec::len);
    let rows = (0..n).map(|i| cols.iter().map(|c| c[i]).collect()).collect();
    Ok((times(media, s)?, rows))
}

fn times(media: &EpisodeMedia, s: &Stream) -> io::Result<Vec<i64>> {
    let i = usize::try_from(s.index).unwrap_or(usize::MAX);
    media.sample_times(i, 0, media.sample_count(i))
}

fn read(media: &EpisodeMedia, s: &Stream, ch: usize) -> io::Result<Vec<f64>> {
    let i = usize::try_from(s.index).unwrap_or(usize::MAX);
    media.channel(i, ch, 0, media.sample_count(i))
}
