//! `manifest.json`: what an export is and how it was made. The export id, who and when live
//! only here, never in the data files, so the same database state and options give
//! byte-identical data files.

use super::episode::Tier;
use crate::workflow::export::{BatchPlan, ExportOptions};
use serde::Serialize;
use std::path::Path;

/// An included episode.
#[derive(Clone, Debug, Serialize)]
pub struct Included {
    /// Position in the export (LeRobot's `episode_index`).
    pub index: usize,
    /// Cairn's episode id.
    pub episode_id: i64,
    /// Source file name as ingested.
    pub source: String,
    /// SHA-256 of the source file.
    pub source_sha256: String,
    /// Batch name.
    pub batch: String,
    /// Where the final label came from.
    pub tier: Tier,
    /// Training weight.
    pub weight: f64,
}

/// An excluded episode and why.
#[derive(Clone, Debug, Serialize)]
pub struct Excluded {
    /// Cairn's episode id.
    pub episode_id: i64,
    /// Batch name.
    pub batch: String,
    /// Reason code (`unresolved_disagreement`, `batch_not_ready`, …).
    pub reason: &'static str,
    /// What exactly.
    pub detail: String,
}

/// A written file and its SHA-256.
#[derive(Clone, Debug, Serialize)]
pub struct FileEntry {
    /// Path relative to the export folder, `/`-separated.
    pub path: String,
    /// Size, bytes.
    pub bytes: u64,
    /// SHA-256, hex.
    pub sha256: String,
}

/// The manifest.
#[derive(Clone, Debug, Serialize)]
pub struct Manifest {
    /// Export id (0 for a command-line export, which has no database row).
    pub export_id: i64,
    /// Cairn's version.
    pub cairn_version: &'static str,
    /// Who exported (login name, or `cli:<os user>`).
    pub created_by: String,
    /// When it started, unix ms.
    pub created_ms: i64,
    /// Project id and name.
    pub project: ProjectRef,
    /// The options.
    pub options: ExportOptions,
    /// Whether batches that are not ready were exported (`include_unready`).
    pub includes_unready: bool,
    /// Protocol versions: the current one (weights, tolerances, readiness) and those the
    /// exported labels were made under.
    pub protocol: ProtocolVersions,
    /// Per batch: agreement per type, readiness, whether included.
    pub batches: Vec<BatchPlan>,
    /// Included episodes, in export order.
    pub episodes: Vec<Included>,
    /// Excluded episodes with their reasons.
    pub excluded: Vec<Excluded>,
    /// Every data file with its SHA-256, in path order.
    pub files: Vec<FileEntry>,
}

/// A project reference.
#[derive(Clone, Debug, Serialize)]
pub struct ProjectRef {
    /// Id.
    pub id: i64,
    /// Name.
    pub name: String,
}

/// Protocol versions of an export.
#[derive(Clone, Debug, Serialize)]
pub struct ProtocolVersions {
    /// The version in force at export time.
    pub current: i64,
    /// Versions the exported labels were made under, ascending.
    pub labels: Vec<i64>,
}

/// Size and SHA-256 of a file (the ingest pipeline's hashing, in the manifest's order).
pub fn hash_file(path: &Path) -> std::io::Result<(u64, String)> {
    crate::ingest::pipeline::hash_file(path).map(|(hash, n)| (n, hash))
}

/// The manifest's entry of every file the writer reported, sorted by path; files the writer
/// did not hash as it wrote them are hashed here.
pub fn file_entries(dir: &Path, files: &[super::writer::WrittenFile]) -> std::io::Result<Vec<FileEntry>> {
    let mut out = Vec::with_capacity(files.len());
    for w in files {
        let rel = &w.path;
        let (bytes, sha256) = match &w.hashed {
            Some(known) => known.clone(),
            None => hash_file(&dir.join(rel))
                .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", rel.display())))?,
        };
        let path = rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/");
        out.push(FileEntry { path, bytes, sha256 });
    }
    out.sort_by(|a, b| a.path.cmp(&b.path));
    out.dedup_by(|a, b| a.path == b.path);
    Ok(out)
}
