//! What a ROS 2 bag becomes, from its first pass ([`super::ros_bag::survey`]): cameras and
//! streams named from their topics (or the topic mapping), on header.stamp, with the topics
//! skipped and those timed by log time in the episode's attributes; and the parts of a bag
//! split by time ranges or at a split topic's messages.

use super::IngestError;
use super::ros_bag::{Survey, coding, describe, survey, times};
use super::ros_plan::{Acc, Coding};
use super::ros_topics::{TopicMap, camera_name, stream_name};
use super::source::StreamData;
use std::collections::BTreeMap;
use std::path::Path;

/// One episode of a bag split into several: its name and times, `[lo, hi)` ns.
#[derive(Clone, Debug)]
pub struct Part {
    pub name: String,
    pub lo: i64,
    pub hi: i64,
}

/// A camera of the bag.
#[derive(Debug)]
pub struct Camera {
    pub name: String,
    /// Index in [`Survey::topics`].
    pub topic: usize,
    /// Frame times (header.stamp), ns, strictly increasing.
    pub times: Vec<i64>,
    pub coding: Coding,
    /// The depth range the colour map spans (depth cameras only).
    pub depth: (f64, f64),
}

/// Everything read from a bag in the first pass, named.
#[derive(Debug)]
pub struct Plan {
    pub survey: Survey,
    pub cameras: Vec<Camera>,
    /// Every stream, whole (a part takes its window).
    pub streams: Vec<StreamData>,
    /// The episode attributes: time source, skipped topics, depth ranges.
    pub attrs: BTreeMap<String, String>,
    /// The bag's first sample time (what time ranges count from), ns.
    pub start_ns: i64,
    /// The split topic's message times, when the mapping names one.
    pub split: Option<Vec<i64>>,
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

pub fn plan(path: &Path, map: &TopicMap) -> Result<Plan, IngestError> {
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
                        format!("{lo}..{hi} (colour map: near blue to far red; no reading black)"),
                    );
                }
                cameras.push(Camera { name, topic: ti, times: ts, coding, depth: c.depth.unwrap_or((0.0, 1.0)) });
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

/// The parts of a bag; `None` for a bag of one episode.
pub fn parts(plan: &Plan, map: &TopicMap) -> Result<Option<Vec<Part>>, IngestError> {
    #[expect(clippy::cast_possible_truncation, reason = "checked: finite, non-negative seconds")]
    let ns = |s: f64| plan.start_ns.saturating_add((s * 1e9).round() as i64);
    if !map.episodes.is_empty() {
        return Ok(Some(
            map.episodes.iter().map(|r| Part { name: r.name.clone(), lo: ns(r.start), hi: ns(r.end) }).collect(),
        ));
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
            .map(|(i, t)| Part {
                name: format!("episode_{i}"),
                lo: *t,
                hi: marks.get(i + 1).copied().unwrap_or(i64::MAX),
            })
            .collect(),
    ))
}
