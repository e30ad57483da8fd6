//! The server side of ingest: identity by content hash, the parser child, and the atomic
//! commit of media and rows.

use super::IngestError;
use super::child::{Limits, parse_in_child};
use super::leases::{self, KeyLease, StagingLease};
use super::manifest::{MANIFEST_VERSION, Manifest};
use super::source::ReadOptions;
use super::staging::Progress;
use crate::db::{NewEpisode, Store, StoreError};
use crate::media::LocalMedia;
use crate::media::framepack::FramePack;
use crate::media::streamfile::StreamFile;
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::collections::HashSet;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use utoipa::ToSchema;

/// Everything ingest needs, shared by the server and the CLI.
#[derive(Clone)]
pub struct Ingestor {
    pub store: Store,
    /// The media store.
    pub media: Arc<LocalMedia>,
    /// The `cairn` binary to run as the parser.
    pub exe: PathBuf,
    /// Limits for each parse.
    pub limits: Limits,
    /// Where incoming files are spooled (`<data-dir>/uploads`, see [`super::spool`]).
    pub spool_dir: PathBuf,
    /// Parses allowed at once (`ingest_max_parsers`): a queue, so that a burst of uploads
    /// cannot take every core.
    pub parsers: Arc<tokio::sync::Semaphore>,
}

/// One file to ingest.
#[derive(Clone, Debug)]
pub struct Request {
    pub project_id: i64,
    /// Batch name.
    pub batch: String,
    /// The file.
    pub path: PathBuf,
    /// The name to record (the upload's file name, or the path).
    pub source_name: String,
    /// Who.
    pub created_by: Option<i64>,
    /// How to read it.
    pub options: ReadOptions,
}

/// What became of one file.
#[derive(Clone, Debug, Serialize, ToSchema)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Outcome {
    /// A new episode.
    Ingested {
        /// The file.
        source: String,
        /// The new episode.
        episode_id: i64,
        /// Frames over all cameras.
        frames: u64,
        /// Source bytes.
        bytes: u64,
    },
    /// The project already has this content.
    AlreadyPresent {
        /// The file.
        source: String,
        /// The existing episode.
        episode_id: i64,
    },
    /// The file was refused; nothing was stored.
    Failed {
        /// The file.
        source: String,
        /// Why, naming the dataset or attribute at fault.
        error: String,
    },
}

/// SHA-256 and size of a file.
pub fn hash_file(path: &Path) -> std::io::Result<(String, u64)> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0u64;
    loop {
        let k = f.read(&mut buf)?;
        if k == 0 {
            break;
        }
        h.update(&buf[..k]);
        n += k as u64;
    }
    Ok((hex::encode(h.finalize()), n))
}

/// Checks the parser's manifest against the files it claims to have written: the server
/// trusts no number it has not seen on disk. `cairn fsck` runs it again on committed media.
pub(crate) fn verify(dir: &Path, m: &Manifest) -> Result<(), IngestError> {
    let bad = |msg: String| IngestError::Io(format!("parser output rejected: {msg}"));
    if m.version != MANIFEST_VERSION {
        return Err(bad(format!("manifest version {}", m.version)));
    }
    if m.cameras.is_empty() || m.reference_camera >= m.cameras.len() {
        return Err(bad("no reference camera".into()));
    }
    let ref_frames = m.cameras[m.reference_camera].frame_count;
    for (i, c) in m.cameras.iter().enumerate() {
        let pack = FramePack::open(dir, &format!("cam{i}")).map_err(|e| bad(e.to_string()))?;
        let thumbs = FramePack::open(dir, &format!("cam{i}.thumb")).map_err(|e| bad(e.to_string()))?;
        if pack.len() as u64 != c.frame_count || thumbs.len() as u64 != c.frame_count {
            return Err(bad(format!("camera {} frame count", c.name)));
        }
        let align = crate::media::read_u32_file(&dir.join(format!("cam{i}.align"))).map_err(|e| bad(e.to_string()))?;
        if align.len() as u64 != ref_frames || align.iter().any(|a| u64::from(*a) >= c.frame_count) {
            return Err(bad(format!("camera {} alignment", c.name)));
        }
    }
    for (i, s) in m.streams.iter().enumerate() {
        let f = StreamFile::open(&dir.join(format!("stream{i}.bin"))).map_err(|e| bad(e.to_string()))?;
        if f.samples() != s.sample_count || f.channels() != s.channel_names.len() {
            return Err(bad(format!("stream {} shape", s.name)));
        }
        let align =
            crate::media::read_u32_file(&dir.join(format!("stream{i}.align"))).map_err(|e| bad(e.to_string()))?;
        if align.len() as u64 != ref_frames || align.iter().any(|a| u64::from(*a) >= s.sample_count) {
            return Err(bad(format!("stream {} alignment", s.name)));
        }
    }
    Ok(())
}

impl Ingestor {
    /// The ingestor of a process with `config`.
    pub fn new(store: Store, media: Arc<LocalMedia>, config: &crate::config::Config) -> Ingestor {
        Ingestor {
            store,
            media,
            exe: super::child::exe_path(config.ingest_exe.as_ref()),
            limits: config.ingest_limits.clone(),
            spool_dir: config.data_dir.join("uploads"),
            parsers: Arc::new(tokio::sync::Semaphore::new(config.ingest_max_parsers.max(1))),
        }
    }

    /// Ingests one file. Errors in the file become [`Outcome::Failed`]; only a failure of the
    /// store itself is an `Err`. At most [`Ingestor::parsers`] parses run at once; others wait
    /// here in arrival order. If this future is dropped (the client went away), the parser is
    /// killed and its staging folder removed.
    pub async fn ingest(
        &self,
        req: Request,
        on_progress: impl FnMut(Progress) + Send + 'static,
    ) -> Result<Outcome, StoreError> {
        let source = req.source_name.clone();
        let failed = |e: IngestError| Outcome::Failed { source: source.clone(), error: refusal(&source, &e) };
        let path = req.path.clone();
        let hashed =
            tokio::task::spawn_blocking(move || hash_file(&path)).await.map_err(|e| StoreError::Other(e.into()))?;
        let (hash, bytes) = match hashed {
            Ok(h) => h,
            Err(e) => return Ok(failed(IngestError::Io(format!("cannot read: {e}")))),
        };
        if let Some(id) = self.store.episode_by_hash(req.project_id, &hash).await? {
            return Ok(Outcome::AlreadyPresent { source, episode_id: id });
        }
        let permit = self.parsers.clone().acquire_owned().await.map_err(|e| StoreError::Other(e.into()))?;
        let staging = StagingLease::create(&self.media.staging_root()).map_err(|e| StoreError::Other(e.into()))?;
        let (exe, limits, input, opts) = (self.exe.clone(), self.limits.clone(), req.path.clone(), req.options.clone());
        let cancel = Arc::new(AtomicBool::new(false));
        let _cancel_on_drop = CancelOnDrop(cancel.clone());
        let parsed = tokio::task::spawn_blocking(move || {
            // The lease and the permit live here, not in the future: a dropped request stops
            // the child (through `cancel`), and only then is the folder removed.
            let _permit = permit;
            let out = staging.path().to_path_buf();
            let m = parse_in_child(&exe, &input, &out, &opts, &limits, &cancel, on_progress)?;
            verify(&out, &m)?;
            Ok::<_, IngestError>((m, staging))
        })
        .await
        .map_err(|e| StoreError::Other(e.into()))?;
        let (manifest, staging) = match parsed {
            Ok(m) => m,
            Err(e) => return Ok(failed(e)),
        };
        // Media first, then the row: a row never points at missing media. The key lease keeps
        // another process's sweep off the folder between the two; a crash between them leaves
        // an unreferenced folder, which the next sweep removes.
        let (media, key) = (self.media.clone(), hash.clone());
        let committed = tokio::task::spawn_blocking(move || {
            let lease = KeyLease::hold(&media.staging_root(), &key)?;
            let existed = media.dir(&key).exists();
            media.commit(staging.path(), &key)?;
            Ok::<_, std::io::Error>((lease, existed))
        })
        .await
        .map_err(|e| StoreError::Other(e.into()))?;
        let (_key_lease, existed) = committed.map_err(|e| StoreError::Other(e.into()))?;
        let new = NewEpisode {
            project_id: req.project_id,
            batch: &req.batch,
            content_hash: &hash,
            media_key: &hash,
            source_name: &req.source_name,
            source_bytes: i64::try_from(bytes).unwrap_or(i64::MAX),
            created_by: req.created_by,
            manifest: &manifest,
            now_ms: crate::clock::system_ms(),
        };
        match self.store.insert_episode(&new).await {
            Ok(id) => Ok(Outcome::Ingested {
                source,
                episode_id: id,
                frames: manifest.cameras.iter().map(|c| c.frame_count).sum(),
                bytes,
            }),
            Err(StoreError::Conflict(_)) => {
                // The same file arrived concurrently; the other ingest won.
                let id = self.store.episode_by_hash(req.project_id, &hash).await?.unwrap_or(0);
                Ok(Outcome::AlreadyPresent { source, episode_id: id })
            }
            Err(e) => {
                if !existed {
                    let _ = std::fs::remove_dir_all(self.media.dir(&hash));
                }
                Err(e)
            }
        }
    }

    /// Removes what crashed processes left, and only that: staging folders and spooled files
    /// no process holds, and media folders no episode refers to and no ingest is committing.
    /// Safe to run while other processes ingest into the same data folder.
    pub async fn sweep(&self) -> Result<usize, StoreError> {
        let other = |e: std::io::Error| StoreError::Other(e.into());
        let (root, staging) = (self.media.root().to_path_buf(), self.media.staging_root());
        let mut removed = leases::sweep_staging(&staging).map_err(other)?;
        let keep: HashSet<String> = self.store.media_keys().await?.into_iter().collect();
        let locked = leases::lock_unreferenced(&root, &staging, &keep).map_err(other)?;
        // Read again with the candidates locked: an ingest that committed a row since the
        // first read has released its lease, and its key is now in the set.
        let keep: HashSet<String> = self.store.media_keys().await?.into_iter().collect();
        removed += leases::remove_unreferenced(&root, &staging, locked, &keep).map_err(other)?;
        removed += super::spool::sweep(&self.spool_dir).map_err(other)?;
        Ok(removed)
    }
}

/// Sets the flag when dropped: the future of an ingest was dropped before the parse ended.
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// The message of a refused file: `<file>: <why>`, where the reason names the dataset at
/// fault or says `file-level`.
fn refusal(source: &str, e: &IngestError) -> String {
    let why = e.to_string();
    // A full disk is the server's problem, not the file's: say so instead of "file-level".
    if why.contains("os error 28") || why.contains("No space left on device") {
        return format!(
            "{source}: not stored: the data folder ran out of space ({why}); free some and ingest it again"
        );
    }
    if names_dataset(&why) { format!("{source}: {why}") } else { format!("{source}: file-level: {why}") }
}

/// Whether a refusal names an HDF5 object (a word starting with `/`) or says `file-level`.
pub fn names_dataset(msg: &str) -> bool {
    msg.contains("file-level")
        || msg.split_whitespace().any(|w| w.trim_start_matches(['(', '"', '\'']).starts_with('/'))
}

/// The episode files under `path`: the file itself, or every `*.hdf5`/`*.h5` below a folder,
/// sorted. Symbolic links are not followed.
pub fn collect_files(path: &Path) -> std::io::Result<Vec<PathBuf>> {
    let meta = std::fs::symlink_metadata(path)?;
    if meta.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut out = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir)?.flatten() {
            let p = entry.path();
            let Ok(ft) = entry.file_type() else { continue };
            if ft.is_dir() {
                stack.push(p);
            } else if ft.is_file() && p.extension().is_some_and(|e| e == "hdf5" || e == "h5") {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}
