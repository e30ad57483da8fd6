//! The first pass over a bag's messages ([`super::ros_merge::each_message`]) that turns a bag's topics
//! into a [`Plan`]: cameras with their frame times, streams with their values, the topics
//! skipped and why. Time is each message's `header.stamp`; a type without a header falls back
//! to the log time, and the plan says which topics did.

use super::IngestError;
use super::cdr;
use super::ros_idl::{self, IdlError};
use super::ros_merge::each_message;
use super::ros_msg::{self, Registry};
use super::ros_plan::{Acc, Coding, TopicAcc};
use super::ros_topics::{Role, TopicMap, role};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// Where a message is, for messages: `topic /joint_states, message 6 (log time … s)`.
pub fn position(topic: &str, index: usize, log_time: u64) -> String {
    format!("topic {topic}, message {index} (log time {}.{:09} s)", log_time / 1_000_000_000, log_time % 1_000_000_000)
}

/// Why a topic's schema is not read.
#[derive(Debug)]
pub enum SchemaProblem {
    /// A schema Cairn does not read (another encoding, a construct not read): the topic is
    /// skipped and listed with the reason.
    Skip(String),
    /// A `ros2idl` schema that is not IDL: the bag is refused.
    Refuse(String),
}

/// The registry of a channel's schema (`ros2msg` or `ros2idl` text).
pub fn parse_schema(schema: &mcap::Schema<'_>) -> Result<Registry, SchemaProblem> {
    let text =
        std::str::from_utf8(&schema.data).map_err(|_| SchemaProblem::Skip("the schema is not UTF-8 text".into()))?;
    match schema.encoding.as_str() {
        "ros2msg" => ros_msg::parse(&schema.name, text)
            .map_err(|e| SchemaProblem::Skip(format!("the schema {} does not parse: {e}", schema.name))),
        "ros2idl" => ros_idl::parse(&schema.name, text).map_err(|e| match e {
            IdlError::Malformed(m) => {
                SchemaProblem::Refuse(format!("the ros2idl schema {} does not parse: {m}", schema.name))
            }
            IdlError::Unsupported(m) => SchemaProblem::Skip(format!("the ros2idl schema {}: {m}", schema.name)),
        }),
        other => Err(SchemaProblem::Skip(format!("schema encoding {other:?} is not read (ros2msg and ros2idl are)"))),
    }
}

/// A topic's decoder: its definitions, or why it is not read.
fn registry(message: &mcap::Message<'_>) -> Result<(String, Arc<Registry>), SchemaProblem> {
    let ch = &message.channel;
    let Some(schema) = ch.schema.as_ref() else { return Err(SchemaProblem::Skip("has no schema".into())) };
    if ch.message_encoding != "cdr" {
        return Err(SchemaProblem::Skip(format!("message encoding {:?} is not read (cdr is)", ch.message_encoding)));
    }
    let reg = parse_schema(schema)?;
    Ok((reg.root.clone(), Arc::new(reg)))
}

/// The first pass: every topic's messages decoded and accumulated.
#[derive(Debug)]
pub struct Survey {
    pub topics: Vec<TopicAcc>,
}

/// Reads every message once (all of them are decoded, so a bad one fails here, before
/// anything is stored).
pub fn survey(path: &Path, map: &TopicMap) -> Result<Survey, IngestError> {
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut topics: Vec<TopicAcc> = Vec::new();
    let mut regs: Vec<Option<Arc<Registry>>> = Vec::new();
    each_message(path, |m, i| {
        let topic = &m.channel.topic;
        let t = match index.get(topic) {
            Some(t) => *t,
            None => {
                let skipped = map.rule(topic).is_some_and(|r| r.skip);
                let (acc, reg) = match registry(m) {
                    _ if skipped => {
                        let name =
                            m.channel.schema.as_ref().map_or_else(|| "?".into(), |s| ros_msg::normalise(&s.name, ""));
                        (
                            TopicAcc::new(
                                topic,
                                &name,
                                Role::Generic,
                                false,
                                Some("skipped by the topic mapping".into()),
                            ),
                            None,
                        )
                    }
                    Ok((name, reg)) => (TopicAcc::new(topic, &name, role(&name), reg.has_header(), None), Some(reg)),
                    Err(SchemaProblem::Refuse(why)) => {
                        return Err(IngestError::invalid(format!("topic {topic}: {why}")));
                    }
                    Err(SchemaProblem::Skip(why)) => {
                        let name =
                            m.channel.schema.as_ref().map_or_else(|| "?".into(), |s| ros_msg::normalise(&s.name, ""));
                        (TopicAcc::new(topic, &name, Role::Generic, false, Some(why)), None)
                    }
                };
                topics.push(acc);
                regs.push(reg);
                index.insert(topic.clone(), topics.len() - 1);
                topics.len() - 1
            }
        };
        let (Some(reg), acc) = (&regs[t], &mut topics[t]) else {
            // Not decoded (skipped by the mapping, or unreadable): its log times still count.
            #[expect(clippy::cast_possible_wrap, reason = "log times are ns since 1970, far below 2^63")]
            topics[t].log_times.push(m.log_time as i64);
            return Ok(());
        };
        if let Some(schema) = &m.channel.schema
            && ros_msg::normalise(&schema.name, "") != reg.root
        {
            return Err(IngestError::invalid(format!(
                "{}: its channels carry two message types, {} and {}",
                position(topic, i, m.log_time),
                reg.root,
                schema.name
            )));
        }
        let value = cdr::decode(reg, &m.data).map_err(|e| {
            IngestError::invalid(format!(
                "{}: the {} message does not decode: {e}",
                position(topic, i, m.log_time),
                reg.root
            ))
        })?;
        #[expect(clippy::cast_possible_wrap, reason = "log times are ns since 1970, far below 2^63")]
        acc.add(&value, m.log_time as i64)
            .map_err(|e| IngestError::invalid(format!("{}: {e}", position(topic, i, m.log_time))))
    })?;
    Ok(Survey { topics })
}

/// A topic's sample times: header.stamp, else (no header, or every stamp zero) log time;
/// the flag says which.
pub fn times(t: &TopicAcc) -> Result<(Vec<i64>, bool), IngestError> {
    if !t.has_header || t.stamps.iter().all(|s| *s == 0) {
        return Ok((t.log_times.clone(), true));
    }
    if let Some(i) = t.stamps.iter().position(|s| *s == 0) {
        return Err(IngestError::invalid(format!(
            "topic {}, message {i}: header.stamp is zero while other messages of the topic are stamped",
            t.topic
        )));
    }
    Ok((t.stamps.clone(), false))
}

/// What the plan says of a topic that is read.
pub fn describe(t: &TopicAcc) -> Option<String> {
    match &t.acc {
        Acc::Skipped(why) => Some(format!("{} ({}): {why}", t.topic, t.type_name)),
        Acc::Camera(c) if c.coding.is_none() => Some(format!("{} ({}): no frame", t.topic, t.type_name)),
        _ => None,
    }
}

/// A camera's coding, once its first pass is done.
pub fn coding(t: &TopicAcc) -> Option<Coding> {
    match &t.acc {
        Acc::Camera(c) => c.coding,
        _ => None,
    }
}
