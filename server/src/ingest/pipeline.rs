//! The server side of ingest: identity by content ([`super::identity`]), the parser child,
//! and the atomic commit of media and rows, once per episode of a file (a robomimic file
//! holds many: each is parsed, checked, committed and inserted on its own).

use super::child::{Job, Limits, Parsed, parse_in_child};
use super::identity::{content_id, media_key};
use super::leases::{self, KeyLease, StagingLease};
use super::manifest::{Manifest, verify};
use super::session::Session;
use super::source::{ReadOptions, by_format};
use super::staging::Progress;
use super::{IngestError, refusal};
use crate::db::{NewEpisode, Store, StoreError};
use crate::media::MediaStore;
use serde::Serialize;
use std::collections::HashSet;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use utoipa::ToSchema;

pub use super::identity::{collect_files, hash_file};
pub use super::names_dataset;

/// Everything ingest needs, shared by the server and the CLI.
#[derive(Clone)]
pub struct Ingestor {
    pub store: Store,
    /// The media store.
    pub media: Arc<MediaStore>,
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
    /// The name to record (the upload's file name, or the path); an episode of a file of
    /// several is recorded as `<name>#<part>`.
    pub source_name: String,
    /// Who.
    pub created_by: Option<i64>,
    /// How to read it.
    pub options: ReadOptions,
}

/// What became of one episode of a file (of the file, when it holds one).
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

impl Ingestor {
    /// The ingestor of a process with `config`.
    pub fn new(store: Store, media: Arc<MediaStore>, config: &crate::config::Config) -> Ingestor {
        Ingestor {
            store,
            media,
            exe: super::child::exe_path(config.ingest_exe.as_ref()),
            limits: config.ingest_limits.clone(),
            spool_dir: config.data_dir.join("uploads"),
            parsers: Arc::new(tokio::sync::Semaphore::new(config.ingest_max_parsers.max(1))),
        }
    }

    /// Ingests one file: one outcome per episode it holds (one, except for robomimic's many
    /// demos). Errors in the file become [`Outcome::Failed`]; only a failure of the store
    /// itself is an `Err`. At most [`Ingestor::parsers`] parses run at once; others wait here
    /// in arrival order. If this future is dropped (the client went away), the parser is
    /// killed and its staging folder removed.
    pub async fn ingest_file(
        &self,
        req: Request,
        on_progress: impl FnMut(Progress) + Send + 'static,
    ) -> Result<Vec<Outcome>, StoreError> {
        self.ingest_file_with(req, on_progress, &mut Parser::OneShot).await
    }

    /// [`Ingestor::ingest_file`] with the parses done by `parser`.
    pub(super) async fn ingest_file_with(
        &self,
        req: Request,
        on_progress: impl FnMut(Progress) + Send + 'static,
        parser: &mut Parser,
    ) -> Result<Vec<Outcome>, StoreError> {
        let name = req.source_name.clone();
        let path = req.path.clone();
        let hashed =
            tokio::task::spawn_blocking(move || hash_file(&path)).await.map_err(|e| StoreError::Other(e.into()))?;
        let (hash, bytes) = match hashed {
            Ok(h) => h,
            Err(e) => {
                let error = refusal(&name, &IngestError::Io(format!("cannot read: {e}")));
                return Ok(vec![Outcome::Failed { source: name, error }]);
            }
        };
        if let Some(id) = self.store.episode_by_hash(req.project_id, &hash).await? {
            return Ok(vec![Outcome::AlreadyPresent { source: name, episode_id: id }]);
        }
        let progress: SharedProgress = Arc::new(Mutex::new(Box::new(on_progress)));
        let parts = match self.parse_and_store(&req, &hash, bytes, None, &progress, parser).await? {
            Step::Done(outcome) => return Ok(vec![outcome]),
            Step::Parts(parts) => parts,
        };
        // A file of several episodes: each part by itself, so that a re-ingest (or one after
        // an interruption) parses only the parts the project does not have yet.
        let mut out = Vec::with_capacity(parts.len());
        for part in &parts {
            let source = format!("{name}#{part}");
            if let Some(id) = self.store.episode_by_hash(req.project_id, &content_id(&hash, Some(part))).await? {
                out.push(Outcome::AlreadyPresent { source, episode_id: id });
                continue;
            }
            match self.parse_and_store(&req, &hash, bytes, Some(part), &progress, parser).await? {
                Step::Done(outcome) => out.push(outcome),
                Step::Parts(_) => {
                    let error = format!("{source}: file-level: the parser listed parts of a part");
                    out.push(Outcome::Failed { source, error });
                }
            }
        }
        if out.is_empty() {
            let error = refusal(&name, &IngestError::invalid("file-level: the file holds no episode"));
            out.push(Outcome::Failed { source: name, error });
        }
        Ok(out)
    }

    /// [`Ingestor::ingest_file`] for a file of one episode: its outcome. Of a file of several,
    /// the first refusal, else the first episode's outcome; callers that take any file (the
    /// API, the command line, imports) use [`Ingestor::ingest_file`].
    pub async fn ingest(
        &self,
        req: Request,
        on_progress: impl FnMut(Progress) + Send + 'static,
    ) -> Result<Outcome, StoreError> {
        let mut all = self.ingest_file(req, on_progress).await?;
        let first_failure = all.iter().position(|o| matches!(o, Outcome::Failed { .. })).unwrap_or(0);
        Ok(all.swap_remove(first_failure))
    }

    /// Parses the file (its episode `part`) in a child, checks the result and stores it: the
    /// media under its key, then the rows. For a file of several episodes read without a
    /// part, the child only lists the parts.
    async fn parse_and_store(
        &self,
        req: &Request,
        hash: &str,
        bytes: u64,
        part: Option<&str>,
        progress: &SharedProgress,
        parser: &mut Parser,
    ) -> Result<Step, StoreError> {
        let source = part.map_or_else(|| req.source_name.clone(), |p| format!("{}#{p}", req.source_name));
        let failed =
            |e: IngestError| Step::Done(Outcome::Failed { source: source.clone(), error: refusal(&source, &e) });
        let content = content_id(hash, part);
        let permit = self.parsers.clone().acquire_owned().await.map_err(|e| StoreError::Other(e.into()))?;
        let staging = StagingLease::create(&self.media.staging_root()).map_err(|e| StoreError::Other(e.into()))?;
        let (exe, limits, input, opts) = (self.exe.clone(), self.limits.clone(), req.path.clone(), req.options.clone());
        let (part_arg, progress) = (part.map(str::to_owned), progress.clone());
        let cancel = Arc::new(AtomicBool::new(false));
        let _cancel_on_drop = CancelOnDrop(cancel.clone());
        let mut taken = std::mem::replace(parser, Parser::OneShot);
        let (parsed, back) = tokio::task::spawn_blocking(move || {
            // The lease and the permit live here, not in the future: a dropped request stops
            // the child (through `cancel`), and only then is the folder removed.
            let _permit = permit;
            let out = staging.path().to_path_buf();
            let report = |p: Progress| {
                if let Ok(mut f) = progress.lock() {
                    f(p);
                }
            };
            let job = Job { input: &input, part: part_arg.as_deref(), output: &out };
            let parsed = match &mut taken {
                Parser::OneShot => parse_in_child(&exe, &job, &opts, &limits, &cancel, report),
                Parser::Shared(session) => session.parse(&job, &opts, &cancel, report),
            };
            let checked = parsed.and_then(|p| match p {
                Parsed::Parts(parts) => Ok(Child::Parts(parts)),
                Parsed::Episode(m) => {
                    verify(&out, &m)?;
                    Ok::<_, IngestError>(Child::Episode(m, staging))
                }
            });
            (checked, taken)
        })
        .await
        .map_err(|e| StoreError::Other(e.into()))?;
        *parser = back;
        let (manifest, staging) = match parsed {
            Ok(Child::Episode(m, s)) => (m, s),
            Ok(Child::Parts(parts)) => return Ok(Step::Parts(parts)),
            Err(e) => return Ok(failed(e)),
        };
        // The folder is named by the content and the options that shaped this media: the same
        // file read otherwise elsewhere gets a folder of its own, never this one's frames.
        let options = by_format(&manifest.format).map(|s| s.media_options(&req.options)).unwrap_or_default();
        let key = media_key(hash, part, &options);
        // Media first, then the row: a row never points at missing media. The key lease keeps
        // another process's sweep off the folder between the two; a crash between them leaves
        // an unreferenced folder, which the next sweep removes.
        let other = |e: std::io::Error| StoreError::Other(e.into());
        let (root, k) = (self.media.staging_root(), key.clone());
        let held = tokio::task::spawn_blocking(move || KeyLease::hold(&root, &k)).await;
        let _key_lease = held.map_err(|e| StoreError::Other(e.into()))?.map_err(other)?;
        let existed = self.media.exists(&key).await.map_err(other)?;
        self.media.commit(staging.path(), &key).await.map_err(other)?;
        let new = NewEpisode {
            project_id: req.project_id,
            batch: &req.batch,
            content_hash: &content,
            media_key: &key,
            source_name: &source,
            source_bytes: i64::try_from(bytes).unwrap_or(i64::MAX),
            created_by: req.created_by,
            manifest: &manifest,
            now_ms: crate::clock::system_ms(),
        };
        match self.store.insert_episode(&new).await {
            Ok(id) => Ok(Step::Done(Outcome::Ingested {
                source,
                episode_id: id,
                frames: manifest.cameras.iter().map(|c| c.frame_count).sum(),
                bytes,
            })),
            Err(StoreError::Conflict(_)) => {
                // The same file arrived concurrently; the other ingest won.
                let id = self.store.episode_by_hash(req.project_id, &content).await?.unwrap_or(0);
                Ok(Step::Done(Outcome::AlreadyPresent { source, episode_id: id }))
            }
            Err(e) => {
                if !existed {
                    let _ = self.media.remove(&key).await;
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
        let (root, staging) = (self.media.local().root().to_path_buf(), self.media.staging_root());
        let mut removed = leases::sweep_staging(&staging).map_err(other)?;
        let keep: HashSet<String> = self.store.media_keys().await?.into_iter().collect();
        let locked = leases::lock_unreferenced(&root, &staging, &keep).map_err(other)?;
        // Read again with the candidates locked: an ingest that committed a row since the
        // first read has released its lease, and its key is now in the set.
        let keep: HashSet<String> = self.store.media_keys().await?.into_iter().collect();
        removed += leases::remove_unreferenced(&root, &staging, locked, &keep).map_err(other)?;
        if let Some(bucket) = self.media.bucket() {
            removed += self.sweep_bucket(bucket, &staging).await?;
        }
        removed += super::spool::sweep(&self.spool_dir).map_err(other)?;
        Ok(removed)
    }

    /// The bucket's part of [`Ingestor::sweep`]: keys no episode refers to, whose newest object
    /// is older than `s3_sweep_grace_secs`. Another machine's ingest holds no lock here, so
    /// the grace period is what keeps its upload, between the marker and its row, alive.
    async fn sweep_bucket(
        &self,
        bucket: &crate::media::bucket::Bucket,
        staging: &std::path::Path,
    ) -> Result<usize, StoreError> {
        let other = |e: std::io::Error| StoreError::Other(e.into());
        let keep: HashSet<String> = self.store.media_keys().await?.into_iter().collect();
        let grace = bucket.settings().sweep_grace;
        let now = std::time::SystemTime::now();
        let old = |t: std::time::SystemTime| now.duration_since(t).is_ok_and(|age| age >= grace);
        let candidates: Vec<String> = bucket
            .inventory()
            .await
            .map_err(other)?
            .into_iter()
            .filter(|(key, objects)| !keep.contains(key) && old(objects.newest))
            .map(|(key, _)| key)
            .collect();
        let locked = leases::lock_keys(staging, candidates).map_err(other)?;
        let keep: HashSet<String> = self.store.media_keys().await?.into_iter().collect();
        let mut removed = 0;
        for (key, _) in &locked {
            if !keep.contains(key) {
                bucket.remove(key).await.map_err(other)?;
                removed += 1;
            }
        }
        leases::unlock_keys(staging, locked);
        Ok(removed)
    }
}

/// What parses a file: a child of its own, or the child of a [`Session`] that serves a
/// batch's files one after another.
pub(super) enum Parser {
    /// A child for this parse alone (`cairn internal parse-episode`).
    OneShot,
    /// A child kept between parses (`cairn internal parse-episodes`).
    Shared(Box<Session>),
}

/// The caller's progress callback, shared by the parses of a file's episodes.
type SharedProgress = Arc<Mutex<Box<dyn FnMut(Progress) + Send>>>;

/// What one parse left to do: nothing more (an outcome), or the parts to ingest one by one.
enum Step {
    Done(Outcome),
    Parts(Vec<String>),
}

/// What the child returned, checked: an episode's manifest with its staging folder, or parts.
enum Child {
    Episode(Box<Manifest>, StagingLease),
    Parts(Vec<String>),
}

/// Sets the flag when dropped: the future of an ingest was dropped before the parse ended.
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}
