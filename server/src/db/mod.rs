//! The store: every query Cairn makes, written once and compiled for both backends.
//!
//! SQLite is the embedded default, PostgreSQL the production store. Rather than a trait with
//! two hand-copied implementations (which drift), each method's body is written once inside
//! [`with_pool!`], which expands it for `SqlitePool` and for `PgPool`; the compiler checks both
//! expansions and the contract tests in `tests/store.rs` run the same story on both databases.
//! The SQL is the common dialect of both (`$1` placeholders, `returning`, `on conflict`).
//! Schemas live in `migrations/sqlite` and `migrations/postgres` and are embedded here.

mod accounts;
mod aggregated;
mod annotations;
mod assignment_state;
mod assignments;
mod audit;
mod bench_seed;
mod browse;
mod browse_query;
mod bulk;
mod checks;
mod columns;
mod corrections;
mod detect;
mod episodes;
mod error;
mod export_reads;
mod exports;
mod group_commit;
mod holds;
mod jobs;
mod place_poses;
mod prelabels;
mod progress;
mod projects;
mod protocols;
mod reconciliation;
mod routes;
mod send_backs;
mod sessions;
mod skips;
mod submission_stats;
mod timing;

pub use accounts::{Credentials, TokenOwner};
pub use annotations::{BatchAnnotation, Fingerprint, QueueSizes, SubmissionRow};
pub use assignment_state::{AssignmentState, GateReads};
pub use assignments::{Assignment, AssignmentListed, LatestSubmission, Submitted, next_pick_sql};
pub use audit::{Actor, AuditEntry};
pub use browse::{BrowseAnnotation, BrowseAssignment, BrowseEpisode, BrowseItem, BrowseMarks, BrowsePrelabel, Scope};
pub use browse_query::BrowseOptions;
pub use bulk::BulkItem;
pub use checks::{BatchChecks, StoredFlag};
pub use columns::Json;
pub use corrections::{HumanRow, PrelabelRow};
pub use detect::{DetectProgress, DetectedLabel, DetectionRow, StoredPrelabel};
pub use episodes::{EpisodeList, MediaRef, NewEpisode};
pub use error::StoreError;
pub use export_reads::{BatchCounts, ItemRow, LabelRow, RouteRow};
pub use exports::ExportRow;
pub use holds::BatchHold;
pub use prelabels::{BestPrelabel, NewPrelabel};
pub use progress::BatchProgress;
pub use projects::ProjectAccess;
pub use protocols::{CurrentProtocol, ProtocolNote, ProtocolVersion};
pub use reconciliation::{EpisodeAnnotation, Reconciliation};
pub use routes::{BatchTier1, EpisodeRoute, OpenSlots};
pub use send_backs::SendBack;
pub use sessions::{LoginFailures, SessionRecord};
pub use skips::SkippedEpisode;
pub use submission_stats::{AnnotatorStats, SubmissionStats};
pub use timing::Series;

use sqlx::postgres::{PgConnectOptions, PgPool, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Postgres, Sqlite, Transaction};
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Runs `$body` with `$pool` bound to the concrete pool of the store's backend. The body is
/// expanded once per backend, so it must be valid for both.
macro_rules! with_pool {
    ($store:expr, |$pool:ident| $body:expr) => {
        match &$store.backend {
            $crate::db::Backend::Sqlite($pool) => $body,
            $crate::db::Backend::Postgres($pool) => $body,
        }
    };
}
pub(crate) use with_pool;

/// Runs `$body` (statements on `$conn`, evaluating to `Result<_, StoreError>`) as one write
/// transaction: on SQLite through the group commit (`db/group_commit.rs`: one fsync for every
/// transaction queued meanwhile, each under its own savepoint), on PostgreSQL in a transaction
/// of the pool, committed when the body succeeds. The body is expanded once per backend and
/// runs on its own task on SQLite: it may capture only owned values.
macro_rules! write_tx {
    ($store:expr, |$conn:ident| $body:expr) => {
        match &$store.backend {
            $crate::db::Backend::Sqlite(_) => {
                $store
                    .group_commit()?
                    .run(move |$conn: &mut sqlx::SqliteConnection| Box::pin($crate::db::typed(async move { $body })))
                    .await
            }
            $crate::db::Backend::Postgres(pool) => {
                let mut tx = pool.begin().await?;
                let r = {
                    let $conn: &mut sqlx::PgConnection = &mut *tx;
                    $crate::db::typed(async move { $body }).await
                };
                if r.is_ok() {
                    tx.commit().await?;
                }
                r
            }
        }
    };
}
pub(crate) use write_tx;

/// Fixes the output type of a [`write_tx!`] body, so that `?` in it knows its error type.
pub(crate) fn typed<R, F: std::future::Future<Output = Result<R, StoreError>>>(f: F) -> F {
    f
}

/// Which database a store talks to.
#[derive(Clone, Debug)]
pub(crate) enum Backend {
    Sqlite(SqlitePool),
    Postgres(PgPool),
}

/// A handle on the database; cheap to clone (it wraps a connection pool).
#[derive(Clone, Debug)]
pub struct Store {
    pub(crate) backend: Backend,
    /// Bumped by every write through this handle that can revoke or change access (sessions,
    /// tokens, users, memberships): the in-process access cache
    /// ([`crate::state::Access`]) drops what it read before, so this instance's own
    /// revocations take effect at once. Shared by clones, not by other processes.
    access_epoch: Arc<AtomicU64>,
    /// SQLite: the writer task of the group commit (`db/group_commit.rs`).
    group: Option<Arc<group_commit::GroupCommit>>,
}

/// Pool figures for `/metrics`.
#[derive(Clone, Copy, Debug)]
pub struct PoolStats {
    /// Open connections.
    pub size: u32,
    /// Open connections not in use.
    pub idle: u32,
    /// The configured maximum.
    pub max: u32,
}

/// Opening a write transaction. SQLite's plain `BEGIN` is deferred: a transaction that reads
/// before it writes can fail with `SQLITE_BUSY` when another writer commits in between, busy
/// timeout or not. `BEGIN IMMEDIATE` takes the write lock up front, so write transactions wait
/// for each other instead of failing.
pub(crate) trait BeginWrite {
    type Db: sqlx::Database;
    fn begin_write(&self) -> impl Future<Output = Result<Transaction<'static, Self::Db>, sqlx::Error>> + Send;
}

impl BeginWrite for SqlitePool {
    type Db = Sqlite;
    async fn begin_write(&self) -> Result<Transaction<'static, Sqlite>, sqlx::Error> {
        self.begin_with("BEGIN IMMEDIATE").await
    }
}

impl BeginWrite for PgPool {
    type Db = Postgres;
    async fn begin_write(&self) -> Result<Transaction<'static, Postgres>, sqlx::Error> {
        self.begin().await
    }
}

/// SQLite's durability settings as a pooled connection sees them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SqlitePragmas {
    /// `wal` expected.
    pub journal_mode: String,
    /// 2 is `FULL`.
    pub synchronous: i64,
    /// 1 is on.
    pub foreign_keys: i64,
}

impl Store {
    fn over(backend: Backend) -> Store {
        let group = match &backend {
            Backend::Sqlite(pool) => Some(Arc::new(group_commit::GroupCommit::new(pool.clone()))),
            Backend::Postgres(_) => None,
        };
        Store { backend, access_epoch: Arc::default(), group }
    }

    /// SQLite: (commits, write transactions in them) of the group commit since start; `None`
    /// on PostgreSQL.
    pub fn group_commit_counts(&self) -> Option<(u64, u64)> {
        self.group.as_ref().map(|g| g.counts())
    }

    /// The group commit of a SQLite store.
    pub(crate) fn group_commit(&self) -> Result<&group_commit::GroupCommit, StoreError> {
        self.group.as_deref().ok_or_else(|| StoreError::Other(anyhow::anyhow!("group commit is SQLite's")))
    }

    /// The access epoch: changes whenever a write through this store may have revoked or
    /// changed someone's access (see the field's doc).
    pub fn access_epoch(&self) -> u64 {
        self.access_epoch.load(Ordering::Acquire)
    }

    /// Marks that access may have changed; called after such writes commit.
    pub(crate) fn access_changed(&self) {
        self.access_epoch.fetch_add(1, Ordering::AcqRel);
    }

    /// Connects to `url` (`sqlite:` or `postgres://`). For SQLite the file is created if
    /// missing and configured for durability: WAL, `synchronous=FULL` (an acknowledged commit
    /// survives power loss), foreign keys, a busy timeout.
    pub async fn connect(url: &str, max_connections: u32) -> Result<Store, StoreError> {
        if url.starts_with("sqlite:") {
            let opts = SqliteConnectOptions::from_str(url)?
                .create_if_missing(true)
                .journal_mode(SqliteJournalMode::Wal)
                .synchronous(SqliteSynchronous::Full)
                .foreign_keys(true)
                .busy_timeout(Duration::from_secs(10));
            if let Some(parent) = opts.get_filename().parent() {
                std::fs::create_dir_all(parent).map_err(|e| StoreError::Other(e.into()))?;
            }
            // SQLite runs each connection on a thread of its own; more connections than about
            // twice the cores only adds context switches (measured in docs/benchmarks.md).
            let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
            let max = max_connections.clamp(1, u32::try_from(2 * cores).unwrap_or(4).max(2));
            let pool = SqlitePoolOptions::new().max_connections(max).connect_with(opts).await?;
            Ok(Store::over(Backend::Sqlite(pool)))
        } else {
            Self::connect_postgres(PgConnectOptions::from_str(url)?, max_connections).await
        }
    }

    /// The database file of a `sqlite:` URL (`None` for PostgreSQL or a bad URL).
    pub fn sqlite_file(url: &str) -> Option<std::path::PathBuf> {
        url.starts_with("sqlite:")
            .then(|| SqliteConnectOptions::from_str(url).ok().map(|o| o.get_filename().to_path_buf()))
            .flatten()
    }

    /// Writes a transactionally consistent copy of the SQLite database to `file` (which must
    /// not exist) while the server keeps running: `VACUUM INTO`. PostgreSQL is dumped with
    /// `pg_dump` instead; asked of it, this says so.
    pub async fn backup_into(&self, file: &std::path::Path) -> Result<(), StoreError> {
        match &self.backend {
            Backend::Sqlite(pool) => {
                sqlx::query("vacuum into $1").bind(file.to_string_lossy().into_owned()).execute(pool).await?;
                Ok(())
            }
            Backend::Postgres(_) => {
                Err(StoreError::Other(anyhow::anyhow!("PostgreSQL is backed up with pg_dump (docs/operations.md)")))
            }
        }
    }

    /// Connects to PostgreSQL with explicit options (tests use this to pin a schema).
    pub async fn connect_postgres(opts: PgConnectOptions, max_connections: u32) -> Result<Store, StoreError> {
        let pool = PgPoolOptions::new()
            .max_connections(max_connections.max(1))
            .acquire_timeout(Duration::from_secs(10))
            .connect_with(opts)
            .await?;
        Ok(Store::over(Backend::Postgres(pool)))
    }

    /// Applies the embedded migrations of this backend that have not run yet.
    pub async fn migrate(&self) -> Result<(), StoreError> {
        match &self.backend {
            Backend::Sqlite(pool) => sqlx::migrate!("../migrations/sqlite").run(pool).await?,
            Backend::Postgres(pool) => sqlx::migrate!("../migrations/postgres").run(pool).await?,
        }
        Ok(())
    }

    /// `"sqlite"` or `"postgres"`, for logs and metrics.
    pub fn backend_name(&self) -> &'static str {
        match self.backend {
            Backend::Sqlite(_) => "sqlite",
            Backend::Postgres(_) => "postgres",
        }
    }

    /// A round trip to the database, for `/readyz`.
    pub async fn ping(&self) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            sqlx::query("select 1").execute(pool).await?;
        });
        Ok(())
    }

    /// Current pool figures.
    pub fn pool_stats(&self) -> PoolStats {
        with_pool!(self, |pool| PoolStats {
            size: pool.size(),
            idle: u32::try_from(pool.num_idle()).unwrap_or(u32::MAX),
            max: pool.options().get_max_connections(),
        })
    }

    /// SQLite's `journal_mode`, `synchronous` and `foreign_keys` as a pooled connection sees
    /// them; used to verify the durability settings. `NotFound` on PostgreSQL.
    pub async fn sqlite_pragmas(&self) -> Result<SqlitePragmas, StoreError> {
        let Backend::Sqlite(pool) = &self.backend else {
            return Err(StoreError::NotFound);
        };
        let mut conn = pool.acquire().await?;
        let journal_mode: String = sqlx::query_scalar("pragma journal_mode").fetch_one(&mut *conn).await?;
        let synchronous: i64 = sqlx::query_scalar("pragma synchronous").fetch_one(&mut *conn).await?;
        let foreign_keys: i64 = sqlx::query_scalar("pragma foreign_keys").fetch_one(&mut *conn).await?;
        Ok(SqlitePragmas { journal_mode, synchronous, foreign_keys })
    }

    /// Closes every connection (graceful shutdown).
    pub async fn close(&self) {
        with_pool!(self, |pool| pool.close().await);
    }
}
