//! ROS 2 bags in MCAP storage (a bare `.mcap`, or the one of a rosbag2 directory): image
//! topics become cameras, JointState, WrenchStamped, Imu, std_msgs arrays and any other
//! numeric message become streams, all on the messages' `header.stamp`. A first pass decodes
//! every message ([`super::ros_bag::survey`]); then each camera's frames are read in a pass
//! of their own, so frames never all sit in memory. A bag split into episodes (time ranges or
//! a split topic in the topic mapping) is a file of several parts. See `docs/formats.md`.

use super::IngestError;
use super::ros_bag::{Survey, coding, describe, each_message, position, survey, times};
use super::ros_plan::{Acc, Coding};
use super::ros_topics::{TopicMap, camera_name, stream_name};
use super::source::{
    CameraHeader, EpisodeFacts, EpisodeSink, EpisodeSource, FrameCoding, Input, ReadOptions, StreamData,
};
use super::{cdr, ros_images, ros_msg};
use std::collections::BTreeMap;
use std::path::Path;

/// The MCAP reader.
pub struct Mcap;

/// A camera of the bag.
struct Camera {
    name: String,
    topic: usize,
    times: Vec<i64>,
    coding: Coding,
    depth: (u16, u16),
}

/// Everything read from a bag in the first pass, named.
struct Plan {
    survey: Survey,
    cameras: Vec<Camera>,
    streams: Vec<StreamData>,
    attrs: BTreeMap<String, String>,
    start_ns: i64,
    split: Option<Vec<i64>>,
}

fn unique(name: String, taken: &mut Vec<String>) -> String {
    let mut out = name.clone();
    let mut n = 2;
    while taken.contains(&out) {
        out = format!("{name}_{n}");
        n += 1;
    }
    taken.push(out.clone());
    out
}

/// Streams sorted by time; two samples at the same time are refused.
fn stream(
    name: String,
    kind: &str,
    names: Vec<String>,
    times: &[i64],
    rows: &[Vec<f64>],
    f64: bool,
    topic: &str,
) -> Result<StreamData, IngestError> {
    let mut order: Vec<usize> = (0..times.len()).collect();
    order.sort_by_key(|i| times[*i]);
    if let Some(w) = order.windows(2).find(|w| times[w[0]] == times[w[1]]) {
        return Err(IngestError::invalid(format!(
            "topic {topic}, messages {} and {}: the same time {} ns twice",
            w[0], w[1], times[w[0]]
        )));
    }
    let values = (0..names.len()).map(|c| order.iter().map(|i| rows[*i][c]).collect()).collect();
    Ok(StreamData {
        name,
        kind: kind.to_owned(),
        channel_names: names,
        timestamps: order.iter().map(|i| times[*i]).collect(),
        values,
        f64,
        lower: None,
        upper: None,
    })
}

fn plan(path: &Path, map: &TopicMap) -> Result<Plan, IngestError> {
    super::child::phase("decoding every message of the bag (file-level)");
    let survey = survey(path, map)?;
    let (mut cameras, mut streams, mut skipped, mut by_log) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut taken, mut split) = (Vec::new(), None);
    let mut attrs = BTreeMap::new();
    for (ti, t) in survey.topics.iter().enumerate() {
        if map.split_topic.as_deref() == Some(t.topic.as_str()) {
            split = Some(times(t)?.0);
            continue;
        }
        if let Some(why) = describe(t) {
            skipped.push(why);
            continue;
        }
        let rule = map.rule(&t.topic);
        let (ts, log) = times(t)?;
        if log {
            by_log.push(t.topic.clone());
        }
        match &t.acc {
            Acc::Camera(c) => {
                if let Some(w) = ts.windows(2).position(|w| w[1] <= w[0]) {
                    return Err(IngestError::invalid(format!(
                        "topic {}, message {}: its time {} ns is not after the previous frame's {} ns",
                        t.topic,
                        w + 1,
                        ts[w + 1],
                        ts[w]
                    )));
                }
                let name =
                    unique(rule.and_then(|r| r.name.clone()).unwrap_or_else(|| camera_name(&t.topic)), &mut taken);
                let coding = coding(t).ok_or_else(|| IngestError::invalid(format!("topic {}: no frame", t.topic)))?;
                if let Some((lo, hi)) = c.depth {
                    attrs.insert(
                        format!("depth_range_{name}"),
                        format!("{lo}..{hi} (colour map: near blue to far red; 0 black)"),
                    );
                }
                cameras.push(Camera { name, topic: ti, times: ts, coding, depth: c.depth.unwrap_or((0, 1)) });
            }
            Acc::Streams(list) => {
                let base = rule.and_then(|r| r.name.clone()).unwrap_or_else(|| stream_name(&t.topic));
                for s in list {
                    let filled = s.rows.iter().filter(|r| !r.is_empty()).count();
                    if filled == 0 {
                        continue;
                    }
                    if filled < s.rows.len() {
                        skipped.push(format!(
                            "{} {}: empty in {} of {} messages",
                            t.topic,
                            s.suffix,
                            s.rows.len() - filled,
                            s.rows.len()
                        ));
                        continue;
                    }
                    let name = if s.suffix.is_empty() { base.clone() } else { format!("{base}_{}", s.suffix) };
                    let kind = rule
                        .and_then(|r| r.kind.as_deref())
                        .filter(|k| s.suffix.is_empty() && *k != "camera")
                        .unwrap_or(s.kind);
                    streams.push(stream(
                        unique(name, &mut taken),
                        kind,
                        s.channel_names.clone(),
                        &ts,
                        &s.rows,
                        s.f64,
                        &t.topic,
                    )?);
                }
            }
            Acc::Skipped(_) => {}
        }
    }
    let start_ns = cameras
        .iter()
        .flat_map(|c| c.times.first())
        .chain(streams.iter().flat_map(|s| s.timestamps.first()))
        .copied()
        .min()
        .unwrap_or(0);
    attrs.insert("time".into(), "header.stamp of each message (never the log or publish time)".into());
    if !by_log.is_empty() {
        attrs.insert(
            "log_time_topics".into(),
            format!("{} (no header.stamp: log time, which includes the transport delay)", by_log.join(", ")),
        );
    }
    if !skipped.is_empty() {
        attrs.insert("skipped_topics".into(), skipped.join("; "));
    }
    attrs.insert("bag_start_ns".into(), start_ns.to_string());
    Ok(Plan { survey, cameras, streams, attrs, start_ns, split })
}

/// The parts of a bag, as `(name, [lo, hi))` in ns; `None` for a bag of one episode.
fn windows(plan: &Plan, map: &TopicMap) -> Result<Option<Vec<(String, i64, i64)>>, IngestError> {
    #[expect(clippy::cast_possible_truncation, reason = "checked: finite, non-negative seconds")]
    let ns = |s: f64| plan.start_ns.saturating_add((s * 1e9).round() as i64);
    if !map.episodes.is_empty() {
        return Ok(Some(map.episodes.iter().map(|r| (r.name.clone(), ns(r.start), ns(r.end))).collect()));
    }
    let Some(topic) = &map.split_topic else { return Ok(None) };
    let marks = plan
        .split
        .as_ref()
        .ok_or_else(|| IngestError::invalid(format!("split_topic {topic}: the bag has no such topic")))?;
    let mut marks = marks.clone();
    marks.sort_unstable();
    marks.dedup();
    Ok(Some(
        marks
            .iter()
            .enumerate()
            .map(|(i, t)| (format!("episode_{i}"), *t, marks.get(i + 1).copied().unwrap_or(i64::MAX)))
            .collect(),
    ))
}

/// One camera's frames in `[lo, hi)`, read in a pass of their own.
fn send_camera(
    path: &Path,
    plan: &Plan,
    cam: &Camera,
    lo: i64,
    hi: i64,
    sink: &mut dyn EpisodeSink,
) -> Result<(), IngestError> {
    let t = &plan.survey.topics[cam.topic];
    let keep: Vec<usize> = (0..cam.times.len()).filter(|i| (lo..hi).contains(&cam.times[*i])).collect();
    let (coding, size) = match cam.coding {
        Coding::Jpeg => (FrameCoding::Jpeg, None),
        Coding::Raw(s) => (FrameCoding::Raw, Some((s.width, s.height))),
    };
    super::child::phase(&format!("reading the frames of topic {} (file-level)", t.topic));
    sink.begin_camera(CameraHeader {
        name: cam.name.clone(),
        timestamps: keep.iter().map(|i| cam.times[*i]).collect(),
        coding,
        bgr: false,
        size,
    })?;
    let mut next = keep.iter().peekable();
    let mut reg: Option<ros_msg::Registry> = None;
    each_message(path, |m, i| {
        if m.channel.topic != t.topic || next.peek() != Some(&&i) {
            return Ok(());
        }
        next.next();
        let fail = |e: String| IngestError::invalid(format!("{}: {e}", position(&t.topic, i, m.log_time)));
        if reg.is_none() {
            let schema = m.channel.schema.as_ref().ok_or_else(|| fail("has no schema".into()))?;
            let text = String::from_utf8_lossy(&schema.data);
            reg = Some(ros_msg::parse(&schema.name, &text).map_err(fail)?);
        }
        let Some(reg) = reg.as_ref() else { return Ok(()) };
        let v = cdr::decode(reg, &m.data).map_err(fail)?;
        let frame = match cam.coding {
            Coding::Jpeg => ros_images::jpeg(&v).map_err(fail)?.map_err(fail)?.to_vec(),
            Coding::Raw(shape) => {
                let (s, data) = ros_images::raw(&v).map_err(fail)?.map_err(fail)?;
                if s != shape {
                    return Err(fail(format!("is {s:?}, the first frame was {shape:?}")));
                }
                ros_images::to_rgb(&s, data, cam.depth)
            }
        };
        sink.frame(frame)
    })?;
    sink.end_camera()
}

fn mcap_input<'a>(input: &'a Input<'_>) -> Result<(&'a Path, Option<&'a str>, TopicMap), IngestError> {
    match input {
        Input::Mcap { path, part, topics } => Ok((path, *part, topics.cloned().unwrap_or_default())),
        _ => Err(IngestError::invalid("file-level: not an MCAP file")),
    }
}

impl EpisodeSource for Mcap {
    fn format(&self) -> &'static str {
        "ros2_mcap"
    }

    fn label(&self) -> &'static str {
        "ROS 2 bag (MCAP)"
    }

    fn looks_for(&self) -> &'static str {
        "the MCAP magic \\x89MCAP0\\r\\n"
    }

    fn accepts(&self, input: &Input<'_>) -> bool {
        matches!(input, Input::Mcap { .. })
    }

    fn parts(&self, input: &Input<'_>) -> Result<Option<Vec<String>>, IngestError> {
        let (path, _, map) = mcap_input(input)?;
        let plan = plan(path, &map)?;
        let Some(parts) = windows(&plan, &map)? else { return Ok(None) };
        // Every part needs a frame, checked before any is stored.
        for (name, lo, hi) in &parts {
            if !plan.cameras.iter().any(|c| c.times.iter().any(|t| (*lo..*hi).contains(t))) {
                return Err(IngestError::invalid(format!(
                    "file-level: episode {name:?} of the topic mapping holds no camera frame"
                )));
            }
        }
        Ok(Some(parts.into_iter().map(|p| p.0).collect()))
    }

    fn media_options(&self, opts: &ReadOptions) -> Vec<(&'static str, String)> {
        opts.topics.as_ref().map(|m| vec![("topics", serde_json::to_string(m).unwrap_or_default())]).unwrap_or_default()
    }

    fn read(
        &self,
        input: &Input<'_>,
        _opts: &ReadOptions,
        sink: &mut dyn EpisodeSink,
    ) -> Result<EpisodeFacts, IngestError> {
        let (path, part, map) = mcap_input(input)?;
        let plan = plan(path, &map)?;
        let (mut lo, mut hi) = (i64::MIN, i64::MAX);
        let mut attrs = plan.attrs.clone();
        if let Some(part) = part {
            let parts = windows(&plan, &map)?.unwrap_or_default();
            let (name, a, b) = parts
                .into_iter()
                .find(|p| p.0 == part)
                .ok_or_else(|| IngestError::invalid(format!("file-level: the bag has no part {part:?}")))?;
            (lo, hi) = (a, b);
            attrs.insert("part".into(), name);
            attrs.insert(
                "part_range_ns".into(),
                format!("{a}..{}", if b == i64::MAX { "end".into() } else { b.to_string() }),
            );
        }
        let mut sent: Vec<(&str, usize)> = Vec::new();
        let mut cameras: Vec<&Camera> = plan.cameras.iter().collect();
        cameras.sort_by(|a, b| a.name.cmp(&b.name));
        for cam in cameras {
            let n = cam.times.iter().filter(|t| (lo..hi).contains(*t)).count();
            if n == 0 {
                continue;
            }
            send_camera(path, &plan, cam, lo, hi, sink)?;
            sent.push((&cam.name, n));
        }
        if sent.is_empty() {
            return Err(IngestError::invalid(format!(
                "file-level: the bag holds no camera topic Cairn reads (sensor_msgs/Image rgb8, bgr8, mono8, mono16/16UC1; CompressedImage JPEG){}",
                plan.attrs.get("skipped_topics").map(|s| format!("; skipped: {s}")).unwrap_or_default()
            )));
        }
        for s in &plan.streams {
            let keep: Vec<usize> = (0..s.timestamps.len()).filter(|i| (lo..hi).contains(&s.timestamps[*i])).collect();
            if keep.is_empty() {
                continue;
            }
            sink.stream(StreamData {
                timestamps: keep.iter().map(|i| s.timestamps[*i]).collect(),
                values: s.values.iter().map(|ch| keep.iter().map(|i| ch[*i]).collect()).collect(),
                ..s.clone()
            })?;
        }
        let reference = match &map.reference_camera {
            Some(r) if sent.iter().any(|(n, _)| n == r) => r.clone(),
            Some(r) => {
                return Err(IngestError::invalid(format!(
                    "file-level: reference_camera {r:?} of the topic mapping is not a camera of the bag"
                )));
            }
            None => {
                sent.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
                sent[0].0.to_owned()
            }
        };
        Ok(EpisodeFacts {
            format: self.format().into(),
            task: None,
            robot: None,
            operator: None,
            attrs,
            reference_camera: reference,
        })
    }
}
