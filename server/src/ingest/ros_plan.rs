//! The first pass over a ROS 2 bag: every message of every topic decoded and checked, the
//! stream values kept, each camera's frame times and shape noted (its frames are read again,
//! camera by camera, by [`super::mcap`]). A message that does not decode fails the whole
//! bag, naming the topic and the message's position.

use super::cdr::Value;
use super::ros_compressed::{self, Decoded, Frame};
use super::ros_images::{self, Shape};
use super::ros_topics::Role;
use super::ros_values::{leaves, numbers, stamp, strings};

/// How a camera's frames are stored in the bag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coding {
    Raw(Shape),
    Jpeg,
    /// A CompressedImage decoded at ingest (PNG, compressedDepth): its size and pixels.
    Decoded {
        width: usize,
        height: usize,
        kind: Decoded,
    },
}

/// A camera topic after the first pass.
#[derive(Debug)]
pub struct CameraAcc {
    pub coding: Option<Coding>,
    /// Smallest and largest reading over the bag (depth cameras only; 0 and NaN are none).
    pub depth: Option<(f64, f64)>,
}

/// A stream (or one of a JointState's three) after the first pass.
#[derive(Debug)]
pub struct ValuesAcc {
    pub suffix: &'static str,
    pub kind: &'static str,
    pub channel_names: Vec<String>,
    /// `rows[i]` = message i's values (empty for a JointState field left empty).
    pub rows: Vec<Vec<f64>>,
    pub f64: bool,
    shape: Vec<usize>,
}

/// What a topic holds, as the first pass sees it.
#[derive(Debug)]
pub enum Acc {
    Camera(CameraAcc),
    Streams(Vec<ValuesAcc>),
    /// Not read, and why.
    Skipped(String),
}

/// One topic's messages, first pass.
#[derive(Debug)]
pub struct TopicAcc {
    pub topic: String,
    pub type_name: String,
    pub role: Role,
    pub has_header: bool,
    /// header.stamp (ns) of each message, when the type has a header.
    pub stamps: Vec<i64>,
    /// Log time of each message.
    pub log_times: Vec<i64>,
    pub acc: Acc,
}

impl TopicAcc {
    /// A topic of `role` (`skip` = why it is not read).
    pub fn new(topic: &str, type_name: &str, role: Role, has_header: bool, skip: Option<String>) -> TopicAcc {
        let acc = match (skip, role) {
            (Some(why), _) => Acc::Skipped(why),
            (None, Role::Image | Role::Compressed) => Acc::Camera(CameraAcc { coding: None, depth: None }),
            (None, _) => Acc::Streams(Vec::new()),
        };
        TopicAcc {
            topic: topic.to_owned(),
            type_name: type_name.to_owned(),
            role,
            has_header,
            stamps: Vec::new(),
            log_times: Vec::new(),
            acc,
        }
    }

    /// Takes message `i` (decoded as `v`). `Err` fails the bag; a layout the topic cannot be
    /// read in turns the topic into [`Acc::Skipped`].
    pub fn add(&mut self, v: &Value<'_, '_>, log_time: i64) -> Result<(), String> {
        // Times are kept for skipped topics too: a split topic need not be data.
        let i = self.log_times.len();
        self.log_times.push(log_time);
        if self.has_header {
            self.stamps.push(stamp(v).ok_or("has no header.stamp")?);
        }
        if matches!(self.acc, Acc::Skipped(_)) {
            return Ok(());
        }
        let outcome = match (&mut self.acc, self.role) {
            (Acc::Camera(cam), Role::Image) => camera_raw(cam, v, i)?,
            (Acc::Camera(cam), _) => compressed(cam, v, i)?,
            (Acc::Streams(s), Role::Joints) => joints(s, v, i),
            (Acc::Streams(s), role) => values(s, v, role, i),
            (Acc::Skipped(_), _) => Ok(()),
        };
        if let Err(why) = outcome {
            self.acc = Acc::Skipped(why);
        }
        Ok(())
    }
}

/// A raw image: the shape must stay that of message 0 (else the topic is skipped, the inner
/// `Err`); data too short for its declared size fails the bag (the outer one).
fn camera_raw(cam: &mut CameraAcc, v: &Value<'_, '_>, i: usize) -> Result<Result<(), String>, String> {
    let (shape, data) = match ros_images::raw(v)? {
        Ok(raw) => raw,
        Err(why) => return Ok(Err(why)),
    };
    match cam.coding {
        None => cam.coding = Some(Coding::Raw(shape)),
        Some(Coding::Raw(first)) if first == shape => {}
        Some(first) => return Ok(Err(format!("message {i} is {shape:?}, message 0 was {first:?}"))),
    }
    if let Some((lo, hi)) =
        (shape.pixels == ros_images::Pixels::Depth16).then(|| ros_images::depth_range(&shape, data)).flatten()
    {
        widen(cam, (f64::from(lo), f64::from(hi)));
    }
    Ok(Ok(()))
}

fn widen(cam: &mut CameraAcc, (lo, hi): (f64, f64)) {
    cam.depth = Some(cam.depth.map_or((lo, hi), |(a, b)| (a.min(lo), b.max(hi))));
}

/// A CompressedImage: every frame decoded (PNG, compressedDepth) or checked (JPEG) here, so a
/// bad one refuses the bag before anything is stored. A format not read at message 0 skips the
/// topic (the inner `Err`); a later message of another format or size refuses the bag.
fn compressed(cam: &mut CameraAcc, v: &Value<'_, '_>, i: usize) -> Result<Result<(), String>, String> {
    let frame = match ros_compressed::read(v)? {
        Ok(f) => f,
        Err(why) if i == 0 => return Ok(Err(why)),
        Err(why) => return Err(format!("{why}, while message 0 was read")),
    };
    let coding = match &frame {
        Frame::Jpeg(_) => Coding::Jpeg,
        Frame::Pixels(p) => Coding::Decoded { width: p.width, height: p.height, kind: p.kind() },
    };
    match cam.coding {
        None => cam.coding = Some(coding),
        Some(first) if first == coding => {}
        Some(first) => return Err(format!("message {i} is {coding:?}, message 0 was {first:?}")),
    }
    if let Frame::Pixels(p) = &frame
        && let Some(range) = p.depth_range()
    {
        widen(cam, range);
    }
    Ok(Ok(()))
}

/// JointState: position, velocity and effort, the names as channels; a field is read when
/// every message fills it, left out when every message leaves it empty.
fn joints(s: &mut Vec<ValuesAcc>, v: &Value<'_, '_>, i: usize) -> Result<(), String> {
    let names = strings(v, "name").ok_or("has no string[] name")?;
    if s.is_empty() {
        for (suffix, kind) in [("position", "joint_position"), ("velocity", "joint_velocity"), ("effort", "other")] {
            s.push(ValuesAcc {
                suffix,
                kind,
                channel_names: names.clone(),
                rows: Vec::new(),
                f64: true,
                shape: Vec::new(),
            });
        }
    }
    for acc in s.iter_mut() {
        if acc.channel_names != names {
            return Err(format!(
                "message {i} names the joints {names:?}, message 0 {:?} (map each publisher to a topic of its own)",
                acc.channel_names
            ));
        }
        let row = numbers(v, acc.suffix).ok_or_else(|| format!("has no float64[] {}", acc.suffix))?;
        if !row.is_empty() && row.len() != names.len() {
            return Err(format!("message {i} has {} {} values for {} names", row.len(), acc.suffix, names.len()));
        }
        acc.rows.push(row);
    }
    Ok(())
}

/// Any other stream: the numeric leaves, the same layout in every message.
fn values(s: &mut Vec<ValuesAcc>, v: &Value<'_, '_>, role: Role, i: usize) -> Result<(), String> {
    let first = s.is_empty();
    let l = leaves(v, role, first);
    if first {
        let names = l.names.unwrap_or_default();
        if names.is_empty() {
            return Err("has no numeric field".into());
        }
        let kind = if role == Role::Wrench { "wrench" } else { "other" };
        s.push(ValuesAcc {
            suffix: "",
            kind,
            channel_names: names,
            rows: Vec::new(),
            f64: false,
            shape: l.shape.clone(),
        });
    }
    let acc = &mut s[0];
    if l.shape != acc.shape || l.values.len() != acc.channel_names.len() {
        return Err(format!(
            "the number of values changes between messages ({} in message 0, {} in message {i})",
            acc.channel_names.len(),
            l.values.len()
        ));
    }
    acc.f64 |= l.f64;
    acc.rows.push(l.values);
    Ok(())
}
