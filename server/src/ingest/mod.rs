//! Episode ingest: from an episode file to a complete, immutable episode in the media store
//! and the database.
//!
//! 1. [`pipeline`] (in the server or CLI process) hashes the file; the same content in the
//!    same project is reported as already present ([`identity`]). A file of several episodes
//!    (robomimic's demos) is listed by the child first, then each episode goes through the
//!    steps below on its own.
//! 2. [`child`] re-runs this binary as `cairn internal parse-episode` with memory, CPU and
//!    wall-clock limits ([`watch`]: by the file's size), HDF5 plugin loading disabled, tied
//!    to its parent's life, at most `ingest_max_parsers` at once. The child opens the
//!    untrusted file, audits it ([`audit`]: no external links, external storage or unknown
//!    filters, no absurd or hollow dimensions, a bounded walk), reads it through the matching
//!    [`source::EpisodeSource`] ([`aloha`], [`native`], [`flat`], [`robomimic`], [`lerobot`]; ROS 2 bags,
//!    recognised by the MCAP signature, by [`mcap`]) into a [`staging::Staging`]
//!    sink that writes frame packs, thumbnails and stream files into a staging folder, and
//!    returns a [`manifest`].
//!    A batch of files (`cairn ingest DIR`, [`batch`]) runs files side by side, each worker
//!    keeping one child for all its files (`cairn internal parse-episodes`, [`session`]),
//!    with the same limits per file.
//! 3. The parent checks the manifest against the files, moves the folder into place and
//!    inserts the episode with its cameras and streams in one transaction. The staging
//!    folder is synced once, whole, when the child has written it
//!    ([`crate::media::sync_folder`]), not file by file.
//!
//! Uploads and imported files are first copied into the [`spool`]; files from server folders
//! are opened by [`import`] without following links. Work in progress is held under
//! [`leases`], so that a start-up sweep removes only what crashed processes left.
//!
//! A file that fails at any step leaves no row and no media behind.

pub mod aloha;
pub mod audit;
pub mod batch;
pub mod cdr;
pub mod child;
pub mod flat;
pub mod frames;
pub mod h5;
pub mod identity;
pub mod imaging;
pub mod import;
pub mod import_dataset;
pub mod leases;
pub mod lerobot;
pub mod limits;
pub mod manifest;
pub mod mcap;
pub mod native;
pub mod pipeline;
pub mod robomimic;
pub mod robomimic_plan;
pub mod ros_bag;
pub mod ros_compressed;
pub mod ros_episode;
pub mod ros_files;
pub mod ros_idl;
pub mod ros_images;
pub mod ros_merge;
pub mod ros_msg;
pub mod ros_plan;
pub mod ros_topics;
pub mod ros_values;
pub mod session;
pub mod source;
pub mod spool;
pub mod staging;
pub mod upload_tree;
pub mod watch;

use std::fmt;

/// Why one file could not be ingested.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IngestError {
    /// The file's content is wrong; the message names the dataset or attribute.
    Invalid(String),
    /// The parser exceeded its time or memory limit.
    Limit(String),
    /// Reading or writing failed for reasons other than the content.
    Io(String),
}

impl IngestError {
    /// An [`IngestError::Invalid`].
    pub fn invalid(msg: impl Into<String>) -> Self {
        IngestError::Invalid(msg.into())
    }
}

impl fmt::Display for IngestError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IngestError::Invalid(m) | IngestError::Limit(m) | IngestError::Io(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for IngestError {}

impl From<std::io::Error> for IngestError {
    fn from(e: std::io::Error) -> Self {
        IngestError::Io(e.to_string())
    }
}

/// The message of a refused file: `<file>: <why>`, where the reason names the dataset at
/// fault or says `file-level`.
pub(crate) fn refusal(source: &str, e: &IngestError) -> String {
    let why = e.to_string();
    // A full disk is the server's problem, not the file's: say so instead of "file-level".
    if why.contains("os error 28") || why.contains("No space left on device") {
        return format!(
            "{source}: not stored: the data folder ran out of space ({why}); free some and ingest it again"
        );
    }
    if names_dataset(&why) { format!("{source}: {why}") } else { format!("{source}: file-level: {why}") }
}

/// Whether a refusal names an HDF5 object (a word starting with `/`), a file of a dataset
/// folder (`dataset file meta/info.json: …`, [`lerobot`]) or says `file-level`.
pub fn names_dataset(msg: &str) -> bool {
    msg.contains("file-level")
        || msg.starts_with("dataset")
        || msg.split_whitespace().any(|w| w.trim_start_matches(['(', '"', '\'']).starts_with('/'))
}
