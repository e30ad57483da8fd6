//! What each topic of a ROS 2 bag becomes: a role by message type, a name from the topic
//! (`/camera/top/image_raw` → camera `top`), and the topic mapping file (`cairn ingest
//! --topics FILE`, TOML or JSON) that renames, re-kinds or skips topics and splits a bag into
//! episodes by time ranges or at the messages of a topic.

use super::manifest::STREAM_KINDS;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The topic mapping file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicMap {
    /// Per topic (`/camera/top/image_raw`): its name, kind, or that it is skipped.
    #[serde(default)]
    pub topics: BTreeMap<String, TopicRule>,
    /// The camera the episode's timeline follows (else the camera with the most frames).
    #[serde(default)]
    pub reference_camera: Option<String>,
    /// Episodes by time range: each range one episode.
    #[serde(default)]
    pub episodes: Vec<TimeRange>,
    /// Episodes split at the messages of this topic: each message starts one.
    #[serde(default)]
    pub split_topic: Option<String>,
}

/// What one topic becomes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicRule {
    /// The camera or stream name (a JointState topic's three streams get `_position` etc.).
    #[serde(default)]
    pub name: Option<String>,
    /// `camera` for image topics, else a stream kind (`joint_position`, `wrench`, …).
    #[serde(default)]
    pub kind: Option<String>,
    /// Not read at all.
    #[serde(default)]
    pub skip: bool,
}

/// One episode of a bag: seconds from the bag's first message, `[start, end)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeRange {
    /// The part's name (the episode is `<file>#<name>`).
    pub name: String,
    /// Seconds from the first message (by header.stamp) of the bag.
    pub start: f64,
    /// Seconds from the first message; the range ends before it.
    pub end: f64,
}

impl TopicMap {
    /// Reads and checks a mapping file: JSON for `*.json`, else TOML.
    pub fn load(path: &Path) -> Result<TopicMap, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let json = path.extension().is_some_and(|e| e == "json");
        TopicMap::parse(&text, Some(json)).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses and checks a mapping's text: JSON if `json` says so, TOML if it says not, and
    /// without a say JSON when the text starts with `{` (what an upload's `topics` field
    /// holds). The error is the one `cairn ingest --topics` gives, without the file name.
    pub fn parse(text: &str, json: Option<bool>) -> Result<TopicMap, String> {
        let map: TopicMap = if json.unwrap_or_else(|| text.trim_start().starts_with('{')) {
            serde_json::from_str(text).map_err(|e| e.to_string())?
        } else {
            toml::from_str(text).map_err(|e| e.to_string())?
        };
        map.check()?;
        Ok(map)
    }

    /// Names are safe, kinds are known, ranges are ordered and named once.
    pub fn check(&self) -> Result<(), String> {
        for (topic, rule) in &self.topics {
            if let Some(name) = &rule.name
                && (name.is_empty() || name.len() > 64 || sanitise(name) != *name)
            {
                return Err(format!("topics.{topic:?}.name = {name:?}: use 1 to 64 letters, digits, '_' and '-'"));
            }
            if let Some(kind) = &rule.kind
                && kind != "camera"
                && !STREAM_KINDS.contains(&kind.as_str())
            {
                return Err(format!(
                    "topics.{topic:?}.kind = {kind:?}: expected camera or one of {}",
                    STREAM_KINDS.join(", ")
                ));
            }
        }
        let mut names = std::collections::HashSet::new();
        for r in &self.episodes {
            if !(r.start.is_finite() && r.end.is_finite() && r.start >= 0.0 && r.end > r.start) {
                return Err(format!(
                    "episodes {:?}: start {} and end {} must be seconds with 0 <= start < end",
                    r.name, r.start, r.end
                ));
            }
            if r.name.is_empty() || r.name.len() > 64 || sanitise(&r.name) != r.name || !names.insert(&r.name) {
                return Err(format!("episodes: the name {:?} is empty, unsafe or used twice", r.name));
            }
        }
        if self.split_topic.is_some() && !self.episodes.is_empty() {
            return Err("give either episodes (time ranges) or split_topic, not both".into());
        }
        Ok(())
    }

    /// The rule for `topic`, if any.
    pub fn rule(&self, topic: &str) -> Option<&TopicRule> {
        self.topics.get(topic)
    }
}

/// Letters, digits, `_` and `-`; anything else becomes `_`.
pub fn sanitise(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' || c == '-' { c } else { '_' }).collect()
}

/// Topic segments that name the image pipeline's stage, not the camera.
const IMAGE_WORDS: [&str; 14] = [
    "camera",
    "cameras",
    "image",
    "image_raw",
    "image_rect",
    "image_rect_raw",
    "image_rect_color",
    "image_color",
    "image_mono",
    "compressed",
    "compressedDepth",
    "compressed_depth",
    "raw",
    "color",
];

/// A camera's name from its topic: `/camera/top/image_raw` → `top`,
/// `/wrist_cam/image_raw/compressed` → `wrist_cam`; `camera` when nothing is left.
pub fn camera_name(topic: &str) -> String {
    let kept: Vec<&str> = topic.split('/').filter(|s| !s.is_empty() && !IMAGE_WORDS.contains(s)).collect();
    if kept.is_empty() { "camera".into() } else { sanitise(&kept.join("_")) }
}

/// A stream's name from its topic: `/ft_sensor/wrench` → `ft_sensor_wrench`.
pub fn stream_name(topic: &str) -> String {
    let kept: Vec<&str> = topic.split('/').filter(|s| !s.is_empty()).collect();
    if kept.is_empty() { "stream".into() } else { sanitise(&kept.join("_")) }
}

/// How a message type is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// `sensor_msgs/Image`.
    Image,
    /// `sensor_msgs/CompressedImage`.
    Compressed,
    /// `sensor_msgs/JointState`: three streams, the names as channels.
    Joints,
    /// `geometry_msgs/WrenchStamped`: one `wrench` stream.
    Wrench,
    /// `sensor_msgs/Imu`: orientation, angular velocity, linear acceleration (no covariances).
    Imu,
    /// `std_msgs/*MultiArray`: the `data` values.
    Array,
    /// Any other type: its numeric fields.
    Generic,
}

/// The role of a (normalised) message type name.
pub fn role(type_name: &str) -> Role {
    match type_name {
        "sensor_msgs/Image" => Role::Image,
        "sensor_msgs/CompressedImage" => Role::Compressed,
        "sensor_msgs/JointState" => Role::Joints,
        "geometry_msgs/WrenchStamped" => Role::Wrench,
        "sensor_msgs/Imu" => Role::Imu,
        t if t.starts_with("std_msgs/") && t.ends_with("MultiArray") => Role::Array,
        _ => Role::Generic,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_from_topics_and_mapping_checks() {
        assert_eq!(camera_name("/camera/top/image_raw"), "top");
        assert_eq!(camera_name("/wrist_cam/image_raw/compressed"), "wrist_cam");
        assert_eq!(camera_name("/camera/depth/image_rect_raw"), "depth");
        assert_eq!(camera_name("/image_raw"), "camera");
        assert_eq!(camera_name("/camera/depth/image_raw/compressedDepth"), "depth");
        assert_eq!(stream_name("/ft_sensor/wrench"), "ft_sensor_wrench");
        assert_eq!(role("std_msgs/Float64MultiArray"), Role::Array);
        let map: TopicMap = toml::from_str(
            "reference_camera = \"top\"\n[topics.\"/a\"]\nname = \"x\"\nkind = \"wrench\"\n[[episodes]]\nname = \"e1\"\nstart = 0\nend = 1.5\n",
        )
        .expect("toml");
        assert!(map.check().is_ok());
        assert_eq!(map.rule("/a").and_then(|r| r.name.as_deref()), Some("x"));
        let mut bad = map.clone();
        bad.episodes[0].end = 0.0;
        assert!(bad.check().is_err());
        let mut bad = map;
        bad.topics.insert("/b".into(), TopicRule { kind: Some("video".into()), ..TopicRule::default() });
        assert!(bad.check().expect_err("kind").contains("video"));
        assert!(toml::from_str::<TopicMap>("[topics.\"/a\"]\nnmae = \"x\"\n").is_err(), "typos are refused");
        let json = TopicMap::parse("{\"split_topic\": \"/s\"}", None).expect("json by its brace");
        assert_eq!(json.split_topic.as_deref(), Some("/s"));
        assert!(TopicMap::parse("split_topic = \"/s\"", None).is_ok(), "else TOML");
        let e = TopicMap::parse("[topics.\"/a\"]\nkind = \"video\"\n", None).expect_err("checked");
        assert!(e.contains("topics.\"/a\".kind = \"video\""), "{e}");
    }
}
