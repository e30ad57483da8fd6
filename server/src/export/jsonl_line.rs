//! One line of `episodes.jsonl`, written field by field with the keys as literals.
//!
//! Why not `serde_json::to_writer` on a derived `Serialize`: that escapes every key as well
//! as every value (about 80 strings per line, each a call with its own setup), which was 7 %
//! of a 100 000-annotation export's CPU (`cairn bench export-jsonl`, `docs/benchmarks.md`).
//! Here the keys are constant bytes, a string without anything to escape is copied whole, and
//! numbers go through `itoa`; anything else (a string that needs escaping, a float, the
//! record's free-form `metadata`) is still written by `serde_json`, so the bytes are exactly
//! what `serde_json` writes for the same line: a unit test compares the two on records with
//! escapes, arms, failure causes and metadata.

use super::episode::Tier;
use crate::domain::annotation::Record;

/// One line of `episodes.jsonl`, borrowed from the episode (nothing is copied to write it).
#[cfg_attr(test, derive(serde::Serialize))]
pub struct Line<'a> {
    pub index: usize,
    pub episode_id: i64,
    pub project_id: i64,
    pub batch_id: i64,
    pub batch: &'a str,
    pub source_name: &'a str,
    pub source_sha256: &'a str,
    pub source_format: &'a str,
    pub reference_camera: &'a str,
    pub frame_count: i64,
    pub record: &'a Record,
    pub instructions: &'a [String],
    pub weight: f64,
    pub tier: Tier,
    pub annotators: &'a [String],
    pub annotation_ms: i64,
    pub protocol_version: i64,
    pub agreement: &'a serde_json::value::RawValue,
}

impl Line<'_> {
    /// Appends the line's JSON object (no line break) to `out`.
    pub fn write(&self, out: &mut Vec<u8>) -> Result<(), serde_json::Error> {
        raw(out, "{\"index\":");
        int(out, self.index);
        raw(out, ",\"episode_id\":");
        int(out, self.episode_id);
        raw(out, ",\"project_id\":");
        int(out, self.project_id);
        raw(out, ",\"batch_id\":");
        int(out, self.batch_id);
        raw(out, ",\"batch\":");
        string(out, self.batch)?;
        raw(out, ",\"source_name\":");
        string(out, self.source_name)?;
        raw(out, ",\"source_sha256\":");
        string(out, self.source_sha256)?;
        raw(out, ",\"source_format\":");
        string(out, self.source_format)?;
        raw(out, ",\"reference_camera\":");
        string(out, self.reference_camera)?;
        raw(out, ",\"frame_count\":");
        int(out, self.frame_count);
        raw(out, ",\"record\":");
        record(out, self.record)?;
        raw(out, ",\"instructions\":");
        strings(out, self.instructions)?;
        raw(out, ",\"weight\":");
        serde_json::to_writer(&mut *out, &self.weight)?;
        raw(out, ",\"tier\":");
        string(out, super::hdf5::tier_name(self.tier))?;
        raw(out, ",\"annotators\":");
        strings(out, self.annotators)?;
        raw(out, ",\"annotation_ms\":");
        int(out, self.annotation_ms);
        raw(out, ",\"protocol_version\":");
        int(out, self.protocol_version);
        raw(out, ",\"agreement\":");
        raw(out, self.agreement.get());
        out.push(b'}');
        Ok(())
    }
}

/// A record, in the field order of its `Serialize` derive.
fn record(out: &mut Vec<u8>, r: &Record) -> Result<(), serde_json::Error> {
    raw(out, if r.success { "{\"success\":true" } else { "{\"success\":false" });
    raw(out, ",\"score\":");
    int(out, r.score);
    raw(out, ",\"failure_cause\":");
    optional(out, r.failure_cause.as_deref())?;
    raw(out, if r.borderline { ",\"borderline\":true" } else { ",\"borderline\":false" });
    raw(out, ",\"confidence\":");
    serde_json::to_writer(&mut *out, &r.confidence)?;
    raw(out, ",\"difficulty\":");
    serde_json::to_writer(&mut *out, &r.difficulty)?;
    raw(out, ",\"instruction\":");
    string(out, &r.instruction)?;
    raw(out, ",\"segments\":[");
    for (i, s) in r.segments.iter().enumerate() {
        raw(out, if i == 0 { "{\"phase\":" } else { ",{\"phase\":" });
        string(out, &s.phase)?;
        raw(out, ",\"start_frame\":");
        int(out, s.start_frame);
        raw(out, ",\"end_frame\":");
        int(out, s.end_frame);
        raw(out, ",\"arm\":");
        optional(out, s.arm.as_deref())?;
        out.push(b'}');
    }
    raw(out, "],\"events\":[");
    for (i, e) in r.events.iter().enumerate() {
        raw(out, if i == 0 { "{\"type\":" } else { ",{\"type\":" });
        string(out, &e.kind)?;
        raw(out, ",\"frame\":");
        int(out, e.frame);
        raw(out, ",\"arm\":");
        optional(out, e.arm.as_deref())?;
        out.push(b'}');
    }
    raw(out, "],\"metadata\":");
    serde_json::to_writer(&mut *out, &r.metadata)?;
    out.push(b'}');
    Ok(())
}

fn raw(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(s.as_bytes());
}

/// An integer, as `serde_json` (and the CSV summary) write it.
pub(super) fn int(out: &mut Vec<u8>, v: impl itoa::Integer) {
    out.extend_from_slice(itoa::Buffer::new().format(v).as_bytes());
}

/// A JSON string: copied whole when nothing in it needs escaping (the common case: names,
/// hashes, instructions), else escaped by `serde_json`.
fn string(out: &mut Vec<u8>, s: &str) -> Result<(), serde_json::Error> {
    if s.bytes().all(|b| b >= 0x20 && b != b'"' && b != b'\\') {
        out.reserve(s.len() + 2);
        out.push(b'"');
        out.extend_from_slice(s.as_bytes());
        out.push(b'"');
        Ok(())
    } else {
        serde_json::to_writer(&mut *out, s)
    }
}

fn optional(out: &mut Vec<u8>, s: Option<&str>) -> Result<(), serde_json::Error> {
    match s {
        Some(s) => string(out, s),
        None => {
            raw(out, "null");
            Ok(())
        }
    }
}

fn strings(out: &mut Vec<u8>, v: &[String]) -> Result<(), serde_json::Error> {
    out.push(b'[');
    for (i, s) in v.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        string(out, s)?;
    }
    out.push(b']');
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{Line, Tier};
    use crate::domain::annotation::{Event, Record, Segment};

    fn record(instruction: &str, cause: Option<&str>, arm: Option<&str>, metadata: serde_json::Value) -> Record {
        Record {
            success: cause.is_none(),
            score: if cause.is_none() { 87 } else { 12 },
            failure_cause: cause.map(str::to_owned),
            borderline: cause.is_some(),
            confidence: 0.1 + 0.2,
            difficulty: 1.0 / 3.0,
            instruction: instruction.into(),
            segments: vec![
                Segment { phase: "reach".into(), start_frame: 0, end_frame: 41, arm: arm.map(str::to_owned) },
                Segment { phase: "gr\"asp".into(), start_frame: 41, end_frame: 99, arm: None },
            ],
            events: vec![Event { kind: "first_contact".into(), frame: -1, arm: arm.map(str::to_owned) }],
            metadata: metadata.as_object().cloned().unwrap_or_default(),
        }
    }

    /// The hand-written line is byte for byte what `serde_json` writes for the derived
    /// `Serialize` of the same line, on plain strings and strings that need escaping (quotes,
    /// backslashes, control characters, line breaks, non-ASCII, `</script>`).
    #[test]
    fn the_line_is_what_serde_json_writes() {
        let agreement =
            serde_json::value::to_raw_value(&serde_json::json!([{"kind": "success", "value": 0.81}])).expect("raw");
        let texts = ["pick up the red cube", "say \"hi\"\\", "tab\there\nnew line\r\u{1}", "größer 🤖 </script>", ""];
        let meta = [serde_json::json!({}), serde_json::json!({"surface": "wet \"glass\"", "n": [1, 2.5, null]})];
        let sha = "ab".repeat(32);
        let mut cases = 0;
        for (i, text) in texts.iter().enumerate() {
            for cause in [None, Some("grasp"), Some("a\\b")] {
                for arm in [None, Some("left")] {
                    for m in &meta {
                        let r = record(text, cause, arm, m.clone());
                        let instructions = vec![text.to_string(), "second \"one\"".to_owned()];
                        let annotators = vec!["ann-a".to_owned(), format!("ann \"{i}\"")];
                        let line = Line {
                            index: i * 1_000_003,
                            episode_id: -7,
                            project_id: i64::MAX,
                            batch_id: 3,
                            batch: text,
                            source_name: "episode_0.hdf5",
                            source_sha256: &sha,
                            source_format: "aloha-hdf5",
                            reference_camera: text,
                            frame_count: 400,
                            record: &r,
                            instructions: &instructions,
                            weight: [0.0, 0.35, 1.0][i % 3],
                            tier: [Tier::Reconciled, Tier::Tier1, Tier::Consensus][i % 3],
                            annotators: &annotators,
                            annotation_ms: i64::MIN,
                            protocol_version: 2,
                            agreement: &agreement,
                        };
                        let mut got = Vec::new();
                        line.write(&mut got).expect("write");
                        let want = serde_json::to_vec(&line).expect("serde");
                        assert_eq!(String::from_utf8_lossy(&got), String::from_utf8_lossy(&want));
                        cases += 1;
                    }
                }
            }
        }
        assert_eq!(cases, 60);
    }
}
