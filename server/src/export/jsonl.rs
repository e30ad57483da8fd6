//! JSONL export (`docs/export-hdf5-jsonl.md`): `episodes.jsonl`, one JSON object per
//! episode — ids, source file and SHA-256, the final record, weight, tier, annotators,
//! annotation time, the batch's agreement — and `episodes.csv`, one summary row per episode
//! (RFC 4180 quoting: instructions hold commas, quotes and line breaks). This is what people
//! join with a dataset they already hold, by source file name or SHA-256; no media is read.
//!
//! Streaming and allocation-light: each line is written ([`super::jsonl_line`]) into one
//! reused buffer and written whole to a [`HashedFile`], which writes and hashes on a second thread
//! (`cairn bench export`).

use super::episode::{ExportContext, ExportEpisode, TypeAgreementSummary};
use super::hashed::HashedFile;
use super::hdf5::tier_name;
use super::jsonl_line::Line;
use super::writer::{ExportError, FormatWriter, WrittenFile};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The JSONL file's name.
pub const JSONL: &str = "episodes.jsonl";
/// The CSV summary's name.
pub const CSV: &str = "episodes.csv";

/// The CSV summary's columns, in order.
pub const CSV_COLUMNS: [&str; 19] = [
    "index",
    "episode_id",
    "batch",
    "source_name",
    "source_sha256",
    "tier",
    "weight",
    "success",
    "score",
    "failure_cause",
    "borderline",
    "confidence",
    "difficulty",
    "instruction",
    "segments",
    "events",
    "annotators",
    "annotation_ms",
    "protocol_version",
];

/// Writes `episodes.jsonl` and `episodes.csv`.
pub struct JsonlWriter {
    jsonl: (PathBuf, HashedFile),
    csv: (PathBuf, HashedFile),
    line: Vec<u8>,
    scratch: String,
    /// The last batch's agreement and its JSON: every episode of a batch carries the same
    /// summary, serialized once per batch instead of once per line.
    agreement: Option<(Arc<[TypeAgreementSummary]>, Box<serde_json::value::RawValue>)>,
}

fn create(path: PathBuf) -> Result<(PathBuf, HashedFile), ExportError> {
    let f = HashedFile::create(&path).map_err(|source| ExportError::Io { path: path.clone(), source })?;
    Ok((path, f))
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> ExportError + '_ {
    move |source| ExportError::Io { path: path.to_path_buf(), source }
}

impl JsonlWriter {
    /// A writer of `dir/episodes.jsonl` and `dir/episodes.csv` (`dir` is created if
    /// missing); the CSV header is written at once.
    pub fn create(dir: &Path) -> Result<Self, ExportError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mut w = JsonlWriter {
            jsonl: create(dir.join(JSONL))?,
            csv: create(dir.join(CSV))?,
            line: Vec::with_capacity(4096),
            scratch: String::new(),
            agreement: None,
        };
        w.line.clear();
        for (i, c) in CSV_COLUMNS.iter().enumerate() {
            if i > 0 {
                w.line.push(b',');
            }
            w.line.extend_from_slice(c.as_bytes());
        }
        w.line.extend_from_slice(b"\r\n");
        w.csv.1.write_all(&w.line).map_err(io(&w.csv.0))?;
        Ok(w)
    }
}

impl FormatWriter for JsonlWriter {
    fn episode(&mut self, _ctx: &ExportContext, ep: &ExportEpisode) -> Result<(), ExportError> {
        let e = &ep.detail.episode;
        let l = &ep.label;
        let r = &l.record;
        if !matches!(&self.agreement, Some((a, _)) if Arc::ptr_eq(a, &ep.agreement)) {
            let json = serde_json::value::to_raw_value(&*ep.agreement)
                .map_err(|err| ExportError::Other(format!("episode {}: agreement: {err}", e.id)))?;
            self.agreement = Some((ep.agreement.clone(), json));
        }
        let Some((_, agreement)) = &self.agreement else {
            return Err(ExportError::Other("the batch's agreement was not serialized".into()));
        };
        let line = Line {
            index: ep.index,
            episode_id: e.id,
            project_id: e.project_id,
            batch_id: e.batch_id,
            batch: &ep.batch,
            source_name: &e.source_name,
            source_sha256: crate::ingest::identity::file_sha256(&e.content_hash),
            source_format: &e.format,
            reference_camera: &e.reference_camera,
            frame_count: e.frame_count,
            record: r,
            instructions: &l.instructions,
            weight: ep.weight,
            tier: l.tier,
            annotators: &l.annotators,
            annotation_ms: l.annotation_ms,
            protocol_version: l.protocol_version,
            agreement,
        };
        self.line.clear();
        line.write(&mut self.line).map_err(|err| ExportError::Other(format!("episode {}: {err}", e.id)))?;
        self.line.push(b'\n');
        self.jsonl.1.write_all(&self.line).map_err(io(&self.jsonl.0))?;

        self.line.clear();
        let b = &mut self.line;
        let num = |b: &mut Vec<u8>, v: &dyn std::fmt::Display| {
            let _ = write!(b, "{v},");
        };
        int(b, ep.index);
        int(b, e.id);
        field(b, &ep.batch);
        field(b, &e.source_name);
        field(b, crate::ingest::identity::file_sha256(&e.content_hash));
        field(b, tier_name(l.tier));
        num(b, &ep.weight);
        num(b, &r.success);
        int(b, r.score);
        field(b, r.failure_cause.as_deref().unwrap_or(""));
        num(b, &r.borderline);
        num(b, &r.confidence);
        num(b, &r.difficulty);
        field(b, &r.instruction);
        int(b, r.segments.len());
        int(b, r.events.len());
        self.scratch.clear();
        for (i, a) in l.annotators.iter().enumerate() {
            if i > 0 {
                self.scratch.push(';');
            }
            self.scratch.push_str(a);
        }
        field(b, &self.scratch);
        int(b, l.annotation_ms);
        super::jsonl_line::int(b, l.protocol_version);
        b.extend_from_slice(b"\r\n");
        self.csv.1.write_all(&self.line).map_err(io(&self.csv.0))
    }

    fn finish(self: Box<Self>, _ctx: &ExportContext) -> Result<Vec<WrittenFile>, ExportError> {
        let mut names = Vec::new();
        for (path, w) in [self.csv, self.jsonl] {
            let hashed = w.finish().map_err(io(&path))?;
            names.push(WrittenFile { path: PathBuf::from(path.file_name().unwrap_or_default()), hashed: Some(hashed) });
        }
        Ok(names)
    }
}

/// Appends an integer and its comma.
fn int(out: &mut Vec<u8>, v: impl itoa::Integer) {
    super::jsonl_line::int(out, v);
    out.push(b',');
}

/// Appends one CSV field and its comma, quoted when it holds a comma, a quote or a line
/// break (quotes doubled), as RFC 4180 and Python's `csv` module read it.
pub fn field(out: &mut Vec<u8>, s: &str) {
    if s.bytes().any(|c| matches!(c, b',' | b'"' | b'\n' | b'\r')) {
        out.push(b'"');
        for c in s.bytes() {
            if c == b'"' {
                out.push(b'"');
            }
            out.push(c);
        }
        out.push(b'"');
    } else {
        out.extend_from_slice(s.as_bytes());
    }
    out.push(b',');
}

#[cfg(test)]
mod tests {
    use super::field;

    #[test]
    fn fields_are_quoted_only_when_needed() {
        let mut b = Vec::new();
        field(&mut b, "plain text");
        field(&mut b, "a, b");
        field(&mut b, "say \"hi\"");
        field(&mut b, "two\nlines");
        field(&mut b, "");
        assert_eq!(String::from_utf8(b).expect("utf8"), "plain text,\"a, b\",\"say \"\"hi\"\"\",\"two\nlines\",,");
    }
}
