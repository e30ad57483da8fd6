//! The interface every export format implements, and the error they share.

use super::episode::{ExportContext, ExportEpisode};
use std::path::PathBuf;

/// Why writing an export failed. Every variant names what it was writing.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The video encoder (a child process) failed or was killed.
    #[error("encoding {what}: {message}")]
    Encoder {
        /// What was being encoded (`episode 3, camera top`).
        what: String,
        /// The encoder's message or the signal that ended it.
        message: String,
    },
    /// The media of an episode is not what its description says.
    #[error("episode {episode}: {message}")]
    Media {
        /// Episode id.
        episode: i64,
        /// What is wrong.
        message: String,
    },
    /// Anything else (an HDF5 or Parquet library error), with context.
    #[error("{0}")]
    Other(String),
}

/// A file a writer produced: its path relative to the output directory, and its size and
/// SHA-256 when the writer hashed it as it wrote it ([`super::hashed::HashedFile`]); the
/// manifest hashes the others.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WrittenFile {
    /// Relative path.
    pub path: PathBuf,
    /// Size and SHA-256 (hex), if known.
    pub hashed: Option<(u64, String)>,
}

impl From<PathBuf> for WrittenFile {
    fn from(path: PathBuf) -> WrittenFile {
        WrittenFile { path, hashed: None }
    }
}

/// A format writer: receives the episodes in export order, then completes the dataset.
pub trait FormatWriter: Send {
    /// Writes one episode.
    fn episode(&mut self, ctx: &ExportContext, ep: &ExportEpisode) -> Result<(), ExportError>;
    /// Completes the dataset (tables, metadata, statistics) and returns every file written,
    /// in a stable order.
    fn finish(self: Box<Self>, ctx: &ExportContext) -> Result<Vec<WrittenFile>, ExportError>;
}
