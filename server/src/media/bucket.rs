//! Media in an S3-compatible bucket (`media_store = "s3"`), through the `object_store` crate.
//!
//! An episode's media folder becomes the objects `<s3_prefix>/<key>/<file>`, uploaded from the
//! staging folder once it is complete, and then `<s3_prefix>/<key>/.complete`, last: a key is
//! there when its marker is, so a crash mid-upload leaves a key that never counts as present
//! (and that the sweep removes). Reads are ranged GETs of single blocks through the
//! [`ReadCache`]; the small files (indexes, frame times, alignments) are read whole when the
//! episode is opened, as the local store reads them.
//!
//! The rest of the media code is blocking (positioned reads on the blocking pool, or inline for
//! a frame); a read here waits for its request with `block_in_place`, so a frame route on a
//! runtime worker hands that worker's other tasks off meanwhile. Cairn's runtime is the
//! multi-threaded one; on a current-thread runtime a read fails instead of blocking it.

use super::cache::{BLOCK, ReadCache};
use crate::config::S3Settings;
use anyhow::{Context, bail};
use bytes::{Bytes, BytesMut};
use futures_util::{StreamExt, TryStreamExt};
use object_store::aws::{AmazonS3, AmazonS3Builder};
use object_store::path::Path as ObjectPath;
use object_store::{ClientOptions, ObjectStore, ObjectStoreExt, RetryConfig};
use std::collections::HashMap;
use std::io;
use std::path::Path;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, SystemTime};
use tokio::runtime::{Handle, RuntimeFlavor};

/// The name of the marker object written after a key's files.
pub const COMPLETE: &str = ".complete";

/// The media bucket, shared by every opened object.
#[derive(Clone, Debug)]
pub struct Bucket(Arc<Inner>);

#[derive(Debug)]
struct Inner {
    store: Arc<AmazonS3>,
    settings: S3Settings,
    cache: ReadCache,
    handle: Handle,
    /// Object path → its number in the cache (so a reopened episode finds its blocks).
    ids: Mutex<HashMap<String, u64>>,
}

/// One object opened for reading: its path, length and number in the cache.
#[derive(Debug)]
pub struct Object {
    bucket: Bucket,
    path: ObjectPath,
    len: u64,
    id: u64,
}

/// What the bucket holds of one media key.
#[derive(Clone, Debug)]
pub struct KeyObjects {
    /// Whether its marker is there (the upload finished).
    pub complete: bool,
    /// The newest object's time.
    pub newest: SystemTime,
}

fn other(e: impl std::fmt::Display) -> io::Error {
    io::Error::other(e.to_string())
}

/// The bucket's credentials. Its `Debug` shows none of them.
#[derive(Clone)]
pub struct Credentials {
    /// `AWS_ACCESS_KEY_ID`.
    pub key_id: String,
    /// `AWS_SECRET_ACCESS_KEY`.
    pub secret: String,
    /// `AWS_SESSION_TOKEN`, for temporary credentials.
    pub token: Option<String>,
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Credentials(***)")
    }
}

impl Credentials {
    /// From the environment: `AWS_ACCESS_KEY_ID` and `AWS_SECRET_ACCESS_KEY` (both required:
    /// without them the AWS client would ask the instance-metadata service, and an explicit
    /// error is better), `AWS_SESSION_TOKEN` if set.
    pub fn from_env() -> anyhow::Result<Credentials> {
        let var = |name: &str| std::env::var(name).ok().filter(|v| !v.is_empty());
        let (Some(key_id), Some(secret)) = (var("AWS_ACCESS_KEY_ID"), var("AWS_SECRET_ACCESS_KEY")) else {
            bail!("media_store = \"s3\" needs AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY in the environment");
        };
        Ok(Credentials { key_id, secret, token: var("AWS_SESSION_TOKEN") })
    }
}

/// reqwest is built without a TLS provider of its own: install ring's, which sqlx links
/// already. Fails only when a provider is installed already, which is as good.
#[expect(
    deprecated,
    reason = "ring's provider lacks post-quantum key exchange; aws-lc would be a second crypto library to build"
)]
pub fn install_tls_provider() {
    let _ = rustls::crypto::ring::default_provider().install_default();
}

impl Bucket {
    /// The bucket of `settings` with `credentials`, caching `cache_bytes`. Builds the client
    /// only; [`Bucket::check`] is the first request.
    pub fn connect(settings: &S3Settings, credentials: Credentials, cache_bytes: u64) -> anyhow::Result<Bucket> {
        let handle = Handle::try_current().context("the media bucket needs a Tokio runtime")?;
        install_tls_provider();
        let Credentials { key_id, secret, token } = credentials;
        let mut b = AmazonS3Builder::new()
            .with_bucket_name(&settings.bucket)
            .with_region(&settings.region)
            .with_access_key_id(key_id)
            .with_secret_access_key(secret)
            // The client options first: `with_allow_http` sets a field of them.
            .with_client_options(ClientOptions::new().with_connect_timeout(Duration::from_secs(5)))
            .with_allow_http(settings.allow_http)
            // A dead endpoint is an error in seconds, not after the default three minutes.
            .with_retry(RetryConfig { max_retries: 3, retry_timeout: Duration::from_secs(15), ..Default::default() });
        if let Some(token) = token {
            b = b.with_token(token);
        }
        if let Some(endpoint) = &settings.endpoint {
            b = b.with_endpoint(endpoint);
        }
        let store = b.build().with_context(|| format!("s3_endpoint / s3_bucket {:?}", settings.bucket))?;
        Ok(Bucket(Arc::new(Inner {
            store: Arc::new(store),
            settings: settings.clone(),
            cache: ReadCache::new(cache_bytes),
            handle,
            ids: Mutex::default(),
        })))
    }

    /// One listing request: the bucket exists and answers with these credentials. The error
    /// names the configuration key at fault.
    pub async fn check(&self) -> anyhow::Result<()> {
        let s = &self.0.settings;
        let endpoint = s.endpoint.as_deref().unwrap_or("(AWS)");
        let Err(e) = self.0.store.list_with_delimiter(Some(&self.prefix())).await else { return Ok(()) };
        let text = e.to_string();
        if matches!(e, object_store::Error::NotFound { .. }) || text.contains("NoSuchBucket") {
            bail!("s3_bucket {:?} does not exist at s3_endpoint {endpoint}", s.bucket);
        }
        if ["SignatureDoesNotMatch", "InvalidAccessKeyId", "AccessDenied"].iter().any(|c| text.contains(c)) {
            bail!(
                "s3_bucket {:?} at s3_endpoint {endpoint} refused the credentials of AWS_ACCESS_KEY_ID and \
                 AWS_SECRET_ACCESS_KEY: {e}",
                s.bucket
            );
        }
        bail!("s3_endpoint {endpoint} (s3_bucket {:?}) cannot be used: {e}", s.bucket)
    }

    /// The read cache (for the benchmarks' figures).
    pub fn cache(&self) -> &ReadCache {
        &self.0.cache
    }

    /// The settings it was connected with.
    pub fn settings(&self) -> &S3Settings {
        &self.0.settings
    }

    fn prefix(&self) -> ObjectPath {
        ObjectPath::from(self.0.settings.prefix.as_str())
    }

    fn path(&self, key: &str, file: &str) -> ObjectPath {
        ObjectPath::from(format!("{}/{key}/{file}", self.0.settings.prefix))
    }

    /// Runs `f` to completion from blocking code (see the module doc).
    fn wait<F: Future>(&self, f: F) -> io::Result<F::Output> {
        match Handle::try_current().map(|h| h.runtime_flavor()) {
            Ok(RuntimeFlavor::CurrentThread) => {
                Err(other("bucket media are read on a multi-threaded runtime, not a current-thread one"))
            }
            Ok(_) => Ok(tokio::task::block_in_place(|| self.0.handle.block_on(f))),
            Err(_) => Ok(self.0.handle.block_on(f)),
        }
    }

    /// Object `file` of key `key`, opened (one HEAD for its length). Blocking.
    pub fn open(&self, key: &str, file: &str) -> io::Result<Object> {
        let path = self.path(key, file);
        let meta = self.wait(self.0.store.head(&path))?.map_err(|e| other(format!("{path}: {e}")))?;
        let id = {
            let mut ids = self.0.ids.lock().unwrap_or_else(PoisonError::into_inner);
            let next = ids.len() as u64;
            *ids.entry(path.to_string()).or_insert(next)
        };
        Ok(Object { bucket: self.clone(), path, len: meta.size, id })
    }

    /// The whole of object `file` of key `key` (small files). Blocking.
    pub fn read_whole(&self, key: &str, file: &str) -> io::Result<Bytes> {
        let path = self.path(key, file);
        let got = self.wait(async { self.0.store.get(&path).await?.bytes().await })?;
        got.map_err(|e| other(format!("{path}: {e}")))
    }

    /// Whether key `key` was uploaded completely.
    pub async fn exists(&self, key: &str) -> io::Result<bool> {
        match self.0.store.head(&self.path(key, COMPLETE)).await {
            Ok(_) => Ok(true),
            Err(object_store::Error::NotFound { .. }) => Ok(false),
            Err(e) => Err(other(e)),
        }
    }

    /// Uploads every file of the folder `dir` as key `key`, then the marker. Large files go up
    /// in parts (object_store's buffered writer), so memory stays bounded.
    pub async fn upload(&self, dir: &Path, key: &str) -> io::Result<()> {
        let mut names = Vec::new();
        for entry in std::fs::read_dir(dir)? {
            let entry = entry?;
            if entry.file_type()?.is_file() {
                names.push(entry.file_name().to_string_lossy().into_owned());
            }
        }
        names.sort();
        let store: Arc<dyn ObjectStore> = self.0.store.clone();
        for name in names {
            let mut file = tokio::fs::File::open(dir.join(&name)).await?;
            let mut out =
                object_store::buffered::BufWriter::with_capacity(store.clone(), self.path(key, &name), 8 << 20);
            tokio::io::copy(&mut file, &mut out).await?;
            tokio::io::AsyncWriteExt::shutdown(&mut out).await?;
        }
        self.0.store.put(&self.path(key, COMPLETE), Bytes::new().into()).await.map_err(other)?;
        Ok(())
    }

    /// Deletes every object of key `key`, the marker first (so a half-deleted key is absent).
    pub async fn remove(&self, key: &str) -> io::Result<usize> {
        match self.0.store.delete(&self.path(key, COMPLETE)).await {
            Ok(()) | Err(object_store::Error::NotFound { .. }) => {}
            Err(e) => return Err(other(e)),
        }
        let prefix = ObjectPath::from(format!("{}/{key}", self.0.settings.prefix));
        let paths: Vec<ObjectPath> =
            self.0.store.list(Some(&prefix)).map_ok(|m| m.location).try_collect().await.map_err(other)?;
        let n = paths.len();
        let stream = futures_util::stream::iter(paths.into_iter().map(Ok)).boxed();
        self.0.store.delete_stream(stream).try_collect::<Vec<_>>().await.map_err(other)?;
        Ok(n)
    }

    /// Every key the bucket holds objects of, with whether it is complete and its newest
    /// object's time (one listing of the prefix).
    pub async fn inventory(&self) -> io::Result<HashMap<String, KeyObjects>> {
        let mut keys: HashMap<String, KeyObjects> = HashMap::new();
        let mut list = self.0.store.list(Some(&self.prefix()));
        while let Some(meta) = list.next().await {
            let meta = meta.map_err(other)?;
            let mut parts = meta.location.parts().skip(self.prefix().parts().count());
            let (Some(key), Some(file)) = (parts.next(), parts.next()) else { continue };
            let at = SystemTime::from(meta.last_modified);
            let e = keys
                .entry(key.as_ref().to_owned())
                .or_insert(KeyObjects { complete: false, newest: SystemTime::UNIX_EPOCH });
            e.complete |= file.as_ref() == COMPLETE;
            e.newest = e.newest.max(at);
        }
        Ok(keys)
    }
}

impl Object {
    /// The object's length, bytes.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the object is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn fetch(&self, lo: u64, hi: u64) -> io::Result<Bytes> {
        let store = &self.bucket.0.store;
        self.bucket.wait(store.get_range(&self.path, lo..hi))?.map_err(|e| other(format!("{}: {e}", self.path)))
    }

    /// Block `b` of the object, from the cache or fetched and kept.
    fn block(&self, b: u64) -> io::Result<Bytes> {
        let cache = &self.bucket.0.cache;
        if let Some(hit) = cache.get(self.id, b) {
            return Ok(hit);
        }
        let bytes = self.fetch(b * BLOCK, ((b + 1) * BLOCK).min(self.len))?;
        cache.put(self.id, b, bytes.clone());
        Ok(bytes)
    }

    /// Bytes `lo..lo + n`: with the cache, slices of its blocks (no copy when they lie in one
    /// block); without it, one ranged GET of exactly those bytes.
    pub fn read(&self, lo: u64, n: usize) -> io::Result<Bytes> {
        let hi = lo.checked_add(n as u64).filter(|hi| *hi <= self.len);
        let Some(hi) = hi else {
            return Err(io::Error::new(io::ErrorKind::UnexpectedEof, format!("{}: read past the end", self.path)));
        };
        if n == 0 {
            return Ok(Bytes::new());
        }
        if !self.bucket.0.cache.enabled() {
            return self.fetch(lo, hi);
        }
        let (b0, b1) = (lo / BLOCK, (hi - 1) / BLOCK);
        let at = |p: u64, b: u64| usize::try_from(p - b * BLOCK).unwrap_or(0);
        if b0 == b1 {
            return Ok(self.block(b0)?.slice(at(lo, b0)..at(hi, b0)));
        }
        let mut out = BytesMut::with_capacity(n);
        for b in b0..=b1 {
            let block = self.block(b)?;
            let from = if b == b0 { at(lo, b) } else { 0 };
            let to = if b == b1 { at(hi, b) } else { block.len() };
            out.extend_from_slice(&block[from..to]);
        }
        Ok(out.freeze())
    }
}
