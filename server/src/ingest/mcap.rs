//! ROS 2 bags in MCAP storage (a bare `.mcap`, or the one of a rosbag2 directory): image
//! topics become cameras, JointState, WrenchStamped, Imu, std_msgs arrays and any other
//! numeric message become streams, all on the messages' `header.stamp`. A first pass decodes
//! every message ([`super::ros_bag::survey`]); then each camera's frames are read in a pass
//! of their own, so frames never all sit in memory. A bag split into episodes (time ranges or
//! a split topic in the topic mapping) is a file of several parts. See `docs/formats.md`.

use super::IngestError;
use super::ros_bag::position;
use super::ros_compressed::{self, Frame};
use super::ros_episode::{Camera, Plan, parts, plan};
use super::ros_merge::each_message;
use super::ros_plan::Coding;
use super::ros_topics::TopicMap;
use super::source::{
    CameraHeader, EpisodeFacts, EpisodeSink, EpisodeSource, FrameCoding, Input, ReadOptions, StreamData,
};
use super::{cdr, ros_images, ros_msg};
use std::path::Path;

/// The MCAP reader.
pub struct Mcap;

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
        Coding::Decoded { width, height, .. } => (FrameCoding::Raw, Some((width, height))),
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
            reg = Some(super::ros_bag::parse_schema(schema).map_err(|e| match e {
                super::ros_bag::SchemaProblem::Skip(m) | super::ros_bag::SchemaProblem::Refuse(m) => fail(m),
            })?);
        }
        let Some(reg) = reg.as_ref() else { return Ok(()) };
        let v = cdr::decode(reg, &m.data).map_err(fail)?;
        let frame = match cam.coding {
            Coding::Jpeg | Coding::Decoded { .. } => match ros_compressed::read(&v).map_err(fail)?.map_err(fail)? {
                Frame::Jpeg(bytes) if cam.coding == Coding::Jpeg => bytes.to_vec(),
                Frame::Pixels(p)
                    if cam.coding == Coding::Decoded { width: p.width, height: p.height, kind: p.kind() } =>
                {
                    p.to_rgb(cam.depth)
                }
                _ => return Err(fail(format!("is not coded as the first frame was ({:?})", cam.coding))),
            },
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
        if map.episodes.is_empty() && map.split_topic.is_none() {
            // One episode: no first pass here (read makes it).
            return Ok(None);
        }
        let plan = plan(path, &map)?;
        let Some(parts) = parts(&plan, &map)? else { return Ok(None) };
        // Every part needs a frame, checked before any is stored.
        for p in &parts {
            if !plan.cameras.iter().any(|c| c.times.iter().any(|t| (p.lo..p.hi).contains(t))) {
                return Err(IngestError::invalid(format!(
                    "file-level: episode {:?} of the topic mapping holds no camera frame",
                    p.name
                )));
            }
        }
        Ok(Some(parts.into_iter().map(|p| p.name).collect()))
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
            let found = parts(&plan, &map)?
                .unwrap_or_default()
                .into_iter()
                .find(|p| p.name == part)
                .ok_or_else(|| IngestError::invalid(format!("file-level: the bag has no part {part:?}")))?;
            (lo, hi) = (found.lo, found.hi);
            let end = if hi == i64::MAX { "end".into() } else { hi.to_string() };
            attrs.insert("part".into(), found.name);
            attrs.insert("part_range_ns".into(), format!("{lo}..{end}"));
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
                "file-level: the bag holds no camera topic Cairn reads (sensor_msgs/Image rgb8, bgr8, mono8, mono16/16UC1; CompressedImage JPEG, PNG, compressedDepth png){}",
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
