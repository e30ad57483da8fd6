//! HTTP served by one single-threaded runtime per core, all accepting on one socket.
//!
//! Profiled at 32 connections on frames, about a quarter of the server's CPU went to the
//! kernel parking and waking threads: tokio's work-stealing workers wake each other whenever a
//! task becomes ready while its worker is busy, so one request crossed threads several times.
//! nginx runs one event loop per core, each owning its connections; this does the same. Each
//! of [`crate::config::Config::http_threads`] threads runs a current-thread runtime whose
//! accept loop ([`super::listen`]) takes connections from a duplicate of the listening socket:
//! whichever loop is idle wakes first and accepts, and a connection then stays on its thread
//! from its first byte to its close. (A duplicated descriptor rather than `SO_REUSEPORT`
//! sockets: no other process of the same user can bind the port beside Cairn, and an idle
//! thread picks up new connections instead of a hash.)
//!
//! What stays on the process's multi-threaded runtime: the background workers, the janitor,
//! and the database pool's shutdown. A task a handler spawns runs on its connection's thread;
//! blocking work goes to that runtime's own blocking pool, as before.
//!
//! Database connections may be created on any of these runtimes (the pool opens them where
//! they are first needed), and a PostgreSQL connection's socket is registered with the runtime
//! that opened it. So every runtime keeps running, serving nothing, until the pool is closed:
//! [`Running::release`] ends them after [`crate::db::Store::close`].

use super::listen::{Limits, accept_loop, log_limits};
use axum::Router;
use std::io;
use std::sync::Arc;
use tokio::net::TcpListener;
use tokio::sync::{Semaphore, oneshot, watch};

/// The event-loop threads, once they have stopped serving; see [`Running::release`].
#[derive(Debug)]
pub struct Running {
    releases: Vec<oneshot::Sender<()>>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Running {
    /// Ends the threads' runtimes (call it after closing the database pool) and waits for them.
    pub async fn release(self) {
        for r in self.releases {
            let _ = r.send(());
        }
        let threads = self.threads;
        let _ = tokio::task::spawn_blocking(move || {
            for t in threads {
                let _ = t.join();
            }
        })
        .await;
    }
}

/// Serves `router` on `listener` from `threads` event-loop threads (at least one) until
/// `shutdown` resolves; then each stops accepting and finishes its open connections, as
/// [`super::listen::serve`] does. Returns the first loop's error, if any, and the threads to
/// release.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    limits: Limits,
    threads: usize,
    shutdown: impl Future<Output = ()>,
) -> (io::Result<()>, Running) {
    log_limits(limits, threads);
    let mut running = Running { releases: Vec::new(), threads: Vec::new() };
    let mut done = Vec::new();
    let (stop_tx, mut result) = start(listener, router, limits, threads.max(1), &mut running, &mut done);
    if result.is_ok() {
        shutdown.await;
    }
    let _ = stop_tx.send(true);
    for d in done {
        let ended = d.await.unwrap_or_else(|_| Err(io::Error::other("an HTTP thread stopped unexpectedly")));
        if result.is_ok() {
            result = ended;
        }
    }
    (result, running)
}

/// Starts the threads; a failure to start one stops those already started (through the
/// returned stop channel) and is returned.
fn start(
    listener: TcpListener,
    router: Router,
    limits: Limits,
    threads: usize,
    running: &mut Running,
    done: &mut Vec<oneshot::Receiver<io::Result<()>>>,
) -> (watch::Sender<bool>, io::Result<()>) {
    let (stop_tx, stop_rx) = watch::channel(false);
    let result = (|| {
        // Leaves this runtime's I/O driver; each thread registers its own duplicate.
        let socket = listener.into_std()?;
        let slots = Arc::new(Semaphore::new(limits.max_connections));
        for i in 0..threads {
            let socket = socket.try_clone()?;
            let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            let (router, slots, mut stop) = (router.clone(), Arc::clone(&slots), stop_rx.clone());
            let (done_tx, done_rx) = oneshot::channel();
            let (release_tx, release_rx) = oneshot::channel::<()>();
            let thread = std::thread::Builder::new().name(format!("cairn-http-{i}")).spawn(move || {
                runtime.block_on(async move {
                    let stopped = async move {
                        let _ = stop.wait_for(|s| *s).await;
                    };
                    let result = match TcpListener::from_std(socket) {
                        Ok(listener) => accept_loop(listener, router, limits, slots, stopped).await,
                        Err(e) => Err(e),
                    };
                    let _ = done_tx.send(result);
                    // Serving nothing now, but driving the I/O of whatever database
                    // connections were opened here until the pool is closed (module doc).
                    let _ = release_rx.await;
                });
            })?;
            done.push(done_rx);
            running.releases.push(release_tx);
            running.threads.push(thread);
        }
        Ok(())
    })();
    (stop_tx, result)
}
