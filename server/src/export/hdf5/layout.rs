//! Where each of an episode's streams goes in the ALOHA layout. ACT reads
//! `/observations/qpos`, `/observations/qvel` and `/action`; ALOHA recorders also write
//! `/observations/effort` and Mobile ALOHA `/base_action`. Cairn's own ALOHA reader maps
//! those names back to streams of the same name, so an episode that came from an ALOHA file
//! goes back to the same paths. Streams of other formats are placed by kind; the rest go
//! under `/observations/<name>`, which ACT ignores.

use crate::domain::Stream;

/// Dataset names under `/observations` that are not free for other streams.
const RESERVED: [&str; 4] = ["qpos", "qvel", "effort", "images"];

/// A stream and the dataset path it is written to.
#[derive(Debug, PartialEq)]
pub struct Placed<'a> {
    /// `/observations/qpos`, `/action`, …
    pub path: String,
    /// The stream.
    pub stream: &'a Stream,
}

/// Places every stream: by name first (`qpos`, `qvel`, `effort`, `action`, `base_action`),
/// then the first stream of kind `joint_position` as qpos, `joint_velocity` as qvel and
/// `action` as action; every other stream under `/observations/<name>`
/// (`/observations/stream_<name>` when the name is one of ALOHA's own).
pub fn place(streams: &[Stream]) -> Vec<Placed<'_>> {
    let mut taken = vec![false; streams.len()];
    let mut out = Vec::new();
    let slots = [
        ("/observations/qpos", "qpos", Some("joint_position")),
        ("/observations/qvel", "qvel", Some("joint_velocity")),
        ("/observations/effort", "effort", None),
        ("/action", "action", Some("action")),
        ("/base_action", "base_action", None),
    ];
    for (path, name, _) in slots {
        if let Some(i) = streams.iter().position(|s| s.name == name) {
            taken[i] = true;
            out.push(Placed { path: path.into(), stream: &streams[i] });
        }
    }
    for (path, _, kind) in slots {
        let Some(kind) = kind else { continue };
        if out.iter().any(|p| p.path == path) {
            continue;
        }
        // base_action is a velocity command of the mobile base, never the arm's action.
        let found =
            (0..streams.len()).find(|&i| !taken[i] && streams[i].kind == kind && streams[i].name != "base_action");
        if let Some(i) = found {
            taken[i] = true;
            out.push(Placed { path: path.into(), stream: &streams[i] });
        }
    }
    for (i, s) in streams.iter().enumerate() {
        if !taken[i] {
            let name = if RESERVED.contains(&s.name.as_str()) { format!("stream_{}", s.name) } else { s.name.clone() };
            out.push(Placed { path: format!("/observations/{name}"), stream: s });
        }
    }
    out.sort_by_key(|p| p.stream.index);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::media::timing::timing;

    fn stream(index: i64, name: &str, kind: &str) -> Stream {
        Stream {
            index,
            name: name.into(),
            kind: kind.into(),
            channel_names: vec!["a".into()],
            rate_hz: 1.0,
            sample_count: 1,
            value_type: "f32".into(),
            lower: None,
            upper: None,
            timing: timing(&[0]),
            clock_offset_ns: 0,
        }
    }

    fn paths(streams: &[Stream]) -> Vec<(String, String)> {
        place(streams).into_iter().map(|p| (p.stream.name.clone(), p.path)).collect()
    }

    #[test]
    fn aloha_streams_go_back_to_their_own_paths() {
        let s = [
            stream(0, "qpos", "joint_position"),
            stream(1, "qvel", "joint_velocity"),
            stream(2, "effort", "other"),
            stream(3, "action", "action"),
            stream(4, "base_action", "action"),
        ];
        let got = paths(&s);
        let want = [
            ("qpos", "/observations/qpos"),
            ("qvel", "/observations/qvel"),
            ("effort", "/observations/effort"),
            ("action", "/action"),
            ("base_action", "/base_action"),
        ];
        assert_eq!(got, want.map(|(a, b)| (a.to_owned(), b.to_owned())));
    }

    #[test]
    fn other_formats_are_placed_by_kind_and_the_rest_kept_aside() {
        let s = [
            stream(0, "joints", "joint_position"),
            stream(1, "wrench", "wrench"),
            stream(2, "gripper", "gripper"),
            stream(3, "joints2", "joint_position"),
            stream(4, "images", "other"),
            stream(5, "base_action", "action"),
        ];
        let got = paths(&s);
        let want = [
            ("joints", "/observations/qpos"),
            ("wrench", "/observations/wrench"),
            ("gripper", "/observations/gripper"),
            ("joints2", "/observations/joints2"),
            ("images", "/observations/stream_images"),
            ("base_action", "/base_action"),
        ];
        assert_eq!(got, want.map(|(a, b)| (a.to_owned(), b.to_owned())));
    }
}
