//! Group commit on SQLite: the write transactions of the annotation loop (`next`'s pick, the
//! heartbeat, the submit, the autosave) go to one writer task, which runs every transaction
//! that arrived while the previous commit was in flight inside one database transaction, each
//! under its own savepoint, and commits once — one fsync (`synchronous=FULL`) for the group
//! instead of one per call.
//!
//! **Each caller gets its own result.** A job whose body fails is rolled back to its savepoint
//! and answers its error; the others go on. The jobs of a group run one after the other on one
//! connection, so each sees the writes of those before it, exactly as if they had committed
//! one by one in that order (SQLite has one writer anyway: nothing that could run in parallel
//! is serialised by this).
//!
//! **Durability.** No result leaves the writer before the group's `COMMIT` has returned, so an
//! acknowledged call is in the fsync'd WAL (`tests/crash.rs` kills the server with `kill -9`
//! under concurrent submits and finds every acknowledged one). A failed `COMMIT` fails every
//! job of the group, including those whose body succeeded.
//!
//! **Latency.** A lone call is not delayed: the writer starts a group as soon as a job is
//! queued; only calls that arrive during a commit wait for the next one, which takes them all
//! (at most [`MAX_GROUP`]). Other writes (ingest, admin) keep their own transactions and queue
//! on SQLite's write lock as before. PostgreSQL commits through its pool as before: concurrent
//! transactions there are committed by the server's own group commit.

use super::StoreError;
use sqlx::{Connection, SqliteConnection, SqlitePool};
use std::any::Any;
use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::{mpsc, oneshot};

/// Jobs in one group at most (a bound on the latency a group adds to its last member).
pub const MAX_GROUP: usize = 256;

type Output = Result<Box<dyn Any + Send>, StoreError>;
type Body =
    Box<dyn for<'c> FnOnce(&'c mut SqliteConnection) -> Pin<Box<dyn Future<Output = Output> + Send + 'c>> + Send>;

struct Job {
    body: Body,
    done: oneshot::Sender<Output>,
}

/// The queue to the writer task of one SQLite pool.
#[derive(Debug)]
pub struct GroupCommit {
    pool: SqlitePool,
    queue: Mutex<mpsc::UnboundedSender<Job>>,
    counts: Arc<Counts>,
}

/// Transactions committed and jobs run in them, since start.
#[derive(Debug, Default)]
struct Counts {
    groups: AtomicU64,
    jobs: AtomicU64,
}

fn stopped() -> StoreError {
    StoreError::Other(anyhow::anyhow!("the group-commit writer stopped"))
}

impl GroupCommit {
    /// A writer over `pool` (started on first use, and again if it ever stops).
    pub fn new(pool: SqlitePool) -> GroupCommit {
        let (tx, rx) = mpsc::unbounded_channel();
        drop(rx);
        GroupCommit { pool, queue: Mutex::new(tx), counts: Arc::default() }
    }

    /// (commits, jobs) since start: jobs / commits is the mean group size.
    pub fn counts(&self) -> (u64, u64) {
        (self.counts.groups.load(Ordering::Relaxed), self.counts.jobs.load(Ordering::Relaxed))
    }

    fn send(&self, job: Job) -> Result<(), StoreError> {
        let mut queue = self.queue.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        match queue.send(job) {
            Ok(()) => Ok(()),
            Err(mpsc::error::SendError(job)) => {
                // Not started yet, or a job panicked and took the task down: a new writer.
                let (tx, rx) = mpsc::unbounded_channel();
                tokio::spawn(writer(self.pool.clone(), rx, self.counts.clone()));
                *queue = tx;
                queue.send(job).map_err(|_| stopped())
            }
        }
    }

    /// Runs `body` as a write transaction of its own, committed with whatever else is queued.
    pub async fn run<R, F>(&self, body: F) -> Result<R, StoreError>
    where
        R: Send + 'static,
        F: for<'c> FnOnce(&'c mut SqliteConnection) -> Pin<Box<dyn Future<Output = Result<R, StoreError>> + Send + 'c>>
            + Send
            + 'static,
    {
        let (done, wait) = oneshot::channel();
        let body: Body =
            Box::new(move |conn| Box::pin(async move { body(conn).await.map(|r| Box::new(r) as Box<dyn Any + Send>) }));
        self.send(Job { body, done })?;
        let out = wait.await.map_err(|_| stopped())??;
        out.downcast::<R>().map(|r| *r).map_err(|_| StoreError::Other(anyhow::anyhow!("group commit: result type")))
    }
}

async fn writer(pool: SqlitePool, mut rx: mpsc::UnboundedReceiver<Job>, counts: Arc<Counts>) {
    while let Some(first) = rx.recv().await {
        let mut jobs = vec![first];
        while jobs.len() < MAX_GROUP {
            match rx.try_recv() {
                Ok(job) => jobs.push(job),
                Err(_) => break,
            }
        }
        let results = group(&pool, &mut jobs).await;
        counts.groups.fetch_add(1, Ordering::Relaxed);
        counts.jobs.fetch_add(jobs.len() as u64, Ordering::Relaxed);
        for (job, out) in jobs.into_iter().zip(results) {
            let _ = job.done.send(out);
        }
    }
}

/// Runs the jobs in one transaction; their results, or every job failing when the
/// transaction as a whole did.
async fn group(pool: &SqlitePool, jobs: &mut [Job]) -> Vec<Output> {
    let failed = |e: &dyn std::fmt::Display, n: usize| -> Vec<Output> {
        (0..n).map(|_| Err(StoreError::Other(anyhow::anyhow!("group commit: {e}")))).collect()
    };
    let mut conn = match pool.acquire().await {
        Ok(c) => c,
        Err(e) => return failed(&e, jobs.len()),
    };
    let mut tx = match conn.begin_with("BEGIN IMMEDIATE").await {
        Ok(tx) => tx,
        Err(e) => return failed(&e, jobs.len()),
    };
    let mut out = Vec::with_capacity(jobs.len());
    for (i, job) in jobs.iter_mut().enumerate() {
        let body = std::mem::replace(&mut job.body, Box::new(|_| Box::pin(async { Err(stopped()) })));
        // One statement between two jobs (each one is a round trip to the connection's
        // thread, on the path every queued caller waits on): the previous job's savepoint
        // released and this one's opened together. The last one is not released: `COMMIT`
        // commits what is inside open savepoints too.
        let open = if i == 0 { "SAVEPOINT job" } else { "RELEASE job; SAVEPOINT job" };
        if let Err(e) = sqlx::query(open).execute(&mut *tx).await {
            return failed(&e, jobs.len());
        }
        let r = body(&mut tx).await;
        if r.is_err()
            && let Err(e) = sqlx::query("ROLLBACK TO job").execute(&mut *tx).await
        {
            return failed(&e, jobs.len());
        }
        out.push(r);
    }
    match tx.commit().await {
        Ok(()) => out,
        Err(e) => failed(&e, jobs.len()),
    }
}
