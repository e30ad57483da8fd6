//! The HTTP/1 connection loop: accepting, the connection cap, timeouts, graceful shutdown.
//!
//! `axum::serve` takes no settings, and without them a client that opens a connection and
//! never finishes its request holds it (and a file descriptor) forever: about 20 000 of them
//! starved every other client. Here each connection is served by hyper directly, with
//!
//! - a **header-read timeout** ([`Limits::header_read`]): a client must send a request's
//!   complete headers within it, counted from the connection's start or from the end of the
//!   previous response (hyper starts the timer as soon as it waits for the next request), so
//!   the same timeout closes idle keep-alive connections;
//! - an **idle timeout** ([`Limits::idle`]) wherever the server waits on the client mid-request:
//!   a request body that delivers nothing for that long fails (the handler answers 400 and the
//!   connection closes), and a response the client stops reading for that long ends the
//!   connection ([`WriteDeadline`]);
//! - a **connection cap** ([`Limits::max_connections`]): a permit is taken *before* `accept`,
//!   so at the cap new connections wait in the kernel's listen backlog (no descriptor is used
//!   for them) until a served connection closes. Waiting rather than refusing means a burst
//!   is slowed down instead of failed; the timeouts bound how long a slot can be held by a
//!   client that sends nothing.
//!
//! Only HTTP/1.1 is served, as before (axum's `http2` feature is off; TLS ends at a proxy).

use axum::Router;
use axum::extract::ConnectInfo;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore, watch};
use tower::ServiceExt;
use tower_http::timeout::RequestBodyTimeout;

/// The connection limits, from [`crate::config::Config`].
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Time allowed for a request's complete headers (and for an idle keep-alive connection).
    pub header_read: Duration,
    /// Longest silence of a request body.
    pub idle: Duration,
    /// Connections served at once.
    pub max_connections: usize,
}

impl Limits {
    /// The limits `config` asks for.
    pub fn of(config: &crate::config::Config) -> Limits {
        Limits {
            header_read: config.http_header_read_timeout,
            idle: config.http_idle_timeout,
            max_connections: config.http_max_connections,
        }
    }
}

/// Serves `router` on `listener` until `shutdown` resolves; then stops accepting, lets every
/// open connection finish its request in flight (idle ones close at once), and returns when
/// all have closed.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    limits: Limits,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    tracing::info!(
        header_read_timeout_secs = limits.header_read.as_secs_f64(),
        idle_timeout_secs = limits.idle.as_secs_f64(),
        max_connections = limits.max_connections,
        "HTTP connection limits"
    );
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        let permit = tokio::select! {
            () = &mut shutdown => break,
            permit = Arc::clone(&slots).acquire_owned() => match permit {
                Ok(permit) => permit,
                Err(_) => break, // the semaphore is never closed
            },
        };
        let (stream, addr) = tokio::select! {
            () = &mut shutdown => break,
            accepted = listener.accept() => match accepted {
                Ok(accepted) => accepted,
                Err(e) => {
                    // Out of descriptors or similar: wait instead of spinning; per-connection
                    // errors (a reset before accept) just move on.
                    tracing::warn!(error = %e, "accepting a connection failed");
                    if !is_connection_error(&e) {
                        tokio::time::sleep(Duration::from_secs(1)).await;
                    }
                    continue;
                }
            },
        };
        tokio::spawn(connection(stream, addr, router.clone(), limits, stop_rx.clone(), permit));
    }
    drop(listener);
    let _ = stop_tx.send(true);
    // Every connection holds a permit until it closes: all permits back means all closed.
    let all = u32::try_from(limits.max_connections).unwrap_or(u32::MAX);
    let _ = slots.acquire_many(all).await;
    Ok(())
}

fn is_connection_error(e: &std::io::Error) -> bool {
    use std::io::ErrorKind::{ConnectionAborted, ConnectionRefused, ConnectionReset};
    matches!(e.kind(), ConnectionRefused | ConnectionAborted | ConnectionReset)
}

/// Serves one connection; the permit is released when it ends.
async fn connection(
    stream: TcpStream,
    addr: SocketAddr,
    router: Router,
    limits: Limits,
    mut stop: watch::Receiver<bool>,
    _permit: OwnedSemaphorePermit,
) {
    // The peer address for `ClientAddr`, as `into_make_service_with_connect_info` would add it.
    let service =
        RequestBodyTimeout::new(router, limits.idle).map_request(move |mut req: axum::http::Request<Incoming>| {
            req.extensions_mut().insert(ConnectInfo(addr));
            req
        });
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder.timer(TokioTimer::new()).header_read_timeout(limits.header_read);
    let io = TokioIo::new(WriteDeadline { inner: stream, idle: limits.idle, stalled: None });
    let conn = builder.serve_connection(io, TowerToHyperService::new(service)).with_upgrades();
    let mut conn = std::pin::pin!(conn);
    let mut stopping = false;
    loop {
        tokio::select! {
            result = conn.as_mut() => {
                if let Err(e) = result {
                    tracing::debug!(%addr, error = %e, "connection ended with an error");
                }
                return;
            }
            _ = stop.changed(), if !stopping => {
                // A send, or the server gone: either way, finish what is in flight and close.
                stopping = true;
                conn.as_mut().graceful_shutdown();
            }
        }
    }
}

/// A connection whose writes fail once they have been blocked for `idle`: a write is blocked
/// only while the client's receive window is full, i.e. while the client is not reading. A
/// slow but moving client resets the clock with every write that completes.
struct WriteDeadline<T> {
    inner: T,
    idle: Duration,
    /// Running while a write (or flush) is blocked.
    stalled: Option<Pin<Box<tokio::time::Sleep>>>,
}

impl<T> WriteDeadline<T> {
    /// Passes `result` on; a pending one arms (or polls) the stall timer.
    fn watch<R>(&mut self, cx: &mut Context<'_>, result: Poll<io::Result<R>>) -> Poll<io::Result<R>> {
        if result.is_ready() {
            self.stalled = None;
            return result;
        }
        let idle = self.idle;
        let timer = self.stalled.get_or_insert_with(|| Box::pin(tokio::time::sleep(idle)));
        match timer.as_mut().poll(cx) {
            Poll::Ready(()) => Poll::Ready(Err(io::Error::new(io::ErrorKind::TimedOut, "the client stopped reading"))),
            Poll::Pending => Poll::Pending,
        }
    }
}

impl<T: AsyncRead + Unpin> AsyncRead for WriteDeadline<T> {
    fn poll_read(self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_read(cx, buf)
    }
}

impl<T: AsyncWrite + Unpin> AsyncWrite for WriteDeadline<T> {
    fn poll_write(self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        let result = Pin::new(&mut this.inner).poll_write(cx, buf);
        this.watch(cx, result)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        let result = Pin::new(&mut this.inner).poll_write_vectored(cx, bufs);
        this.watch(cx, result)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let result = Pin::new(&mut this.inner).poll_flush(cx);
        this.watch(cx, result)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let result = Pin::new(&mut this.inner).poll_shutdown(cx);
        this.watch(cx, result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};

    const GUARD: Duration = Duration::from_secs(10);

    #[tokio::test]
    async fn a_write_blocked_longer_than_idle_fails_and_a_slow_reader_does_not() {
        // A 64-byte pipe stands in for a full TCP window.
        let (server, client) = tokio::io::duplex(64);
        let mut conn = WriteDeadline { inner: server, idle: Duration::from_millis(200), stalled: None };
        let blocked = tokio::time::timeout(GUARD, conn.write_all(&[7; 1024])).await.expect("not stuck");
        assert_eq!(blocked.map_err(|e| e.kind()), Err(io::ErrorKind::TimedOut), "nobody reads");

        // A reader that keeps taking a little, more often than `idle`, is served to the end.
        let (server, mut client2) = tokio::io::duplex(64);
        let mut conn = WriteDeadline { inner: server, idle: Duration::from_millis(200), stalled: None };
        let reader = tokio::spawn(async move {
            let mut got = Vec::new();
            let mut chunk = [0u8; 16];
            loop {
                tokio::time::sleep(Duration::from_millis(5)).await;
                match client2.read(&mut chunk).await {
                    Ok(0) | Err(_) => return got.len(),
                    Ok(n) => got.extend_from_slice(&chunk[..n]),
                }
            }
        });
        tokio::time::timeout(GUARD, conn.write_all(&[7; 1024])).await.expect("not stuck").expect("written");
        drop(conn);
        assert_eq!(reader.await.expect("reader"), 1024);
        drop(client); // kept open until here: the first write timed out, it was not refused
    }
}
