//! A loopback HTTP/1.1 load generator for the benchmarks: keep-alive connections, one
//! request in flight per connection, latencies from the client and from `Server-Timing`.

use crate::state::AppState;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;

/// The server under test, running in this process on an ephemeral loopback port.
pub struct Server {
    /// Where it listens.
    pub addr: SocketAddr,
    stop: tokio::sync::oneshot::Sender<()>,
    task: tokio::task::JoinHandle<anyhow::Result<()>>,
}

impl Server {
    /// Binds 127.0.0.1:0 and serves `state`.
    pub async fn start(state: AppState) -> anyhow::Result<Server> {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
        let addr = listener.local_addr()?;
        let (stop, rx) = tokio::sync::oneshot::channel::<()>();
        let task = tokio::spawn(crate::serve::serve_on(state, listener, async move {
            let _ = rx.await;
        }));
        Ok(Server { addr, stop, task })
    }

    /// Shuts the server down.
    pub async fn stop(self) {
        let _ = self.stop.send(());
        let _ = self.task.await;
    }
}

/// What a load run measured.
pub struct Report {
    requests: usize,
    secs: f64,
    client_ms: Vec<f64>,
    server_ms: Vec<f64>,
    bytes: u64,
}

impl Report {
    /// Prints one line of figures.
    pub fn print(&self, label: &str) {
        let (c, s) = (&self.client_ms, &self.server_ms);
        println!(
            "{label}: {:>6} requests {:>8.0} req/s  server p50 {:>6.3} ms p99 {:>6.3} ms  client p50 {:>6.3} ms p99 {:>7.3} ms  {:>6.1} MB/s",
            self.requests,
            self.requests as f64 / self.secs,
            super::pct(s, 0.5),
            super::pct(s, 0.99),
            super::pct(c, 0.5),
            super::pct(c, 0.99),
            self.bytes as f64 / 1e6 / self.secs
        );
    }
}

/// One keep-alive connection to the server under test.
pub(super) struct Conn {
    reader: BufReader<TcpStream>,
}

impl Conn {
    /// Connects to `addr` (no Nagle: requests are small and answered one at a time).
    pub(super) async fn connect(addr: SocketAddr) -> anyhow::Result<Conn> {
        let stream = TcpStream::connect(addr).await?;
        stream.set_nodelay(true)?;
        Ok(Conn { reader: BufReader::new(stream) })
    }

    /// POSTs a JSON `body` with a bearer token: status and the answer's body.
    pub(super) async fn post(&mut self, path: &str, token: &str, body: &[u8]) -> anyhow::Result<(u16, Vec<u8>)> {
        let head = format!(
            "POST {path} HTTP/1.1\r\nHost: bench\r\nAuthorization: Bearer {token}\r\n\
             Content-Type: application/json\r\nContent-Length: {}\r\n\r\n",
            body.len()
        );
        let mut req = head.into_bytes();
        req.extend_from_slice(body);
        self.reader.get_mut().write_all(&req).await?;
        let (status, _, len) = self.head().await?;
        let mut out = vec![0u8; usize::try_from(len)?];
        self.reader.read_exact(&mut out).await?;
        Ok((status, out))
    }

    /// Reads a response's status line and headers: status, `Server-Timing` ms, body length.
    async fn head(&mut self) -> anyhow::Result<(u16, f64, u64)> {
        let mut line = String::new();
        self.reader.read_line(&mut line).await?;
        let status: u16 = line
            .split_whitespace()
            .nth(1)
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| anyhow::anyhow!("bad status line {line:?}"))?;
        let (mut len, mut server_ms) = (0u64, f64::NAN);
        loop {
            line.clear();
            self.reader.read_line(&mut line).await?;
            let l = line.trim_end();
            if l.is_empty() {
                break;
            }
            let (k, v) = l.split_once(':').unwrap_or((l, ""));
            match k.to_ascii_lowercase().as_str() {
                "content-length" => len = v.trim().parse()?,
                "server-timing" => {
                    server_ms = v.split("dur=").nth(1).and_then(|d| d.trim().parse().ok()).unwrap_or(f64::NAN);
                }
                _ => {}
            }
        }
        Ok((status, server_ms, len))
    }

    async fn get(&mut self, host: &str, path: &str, token: &str) -> anyhow::Result<(u16, f64, u64)> {
        let req = format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nAuthorization: Bearer {token}\r\n\r\n");
        self.reader.get_mut().write_all(req.as_bytes()).await?;
        let (status, server_ms, len) = self.head().await?;
        let mut body = vec![0u8; usize::try_from(len)?];
        self.reader.read_exact(&mut body).await?;
        Ok((status, server_ms, len))
    }
}

/// Sends `total` GETs over `conc` connections, cycling through `paths`. The clients run on a
/// runtime of their own, on their own thread, so they never queue behind the server's tasks
/// (they still share the machine's cores, as a client on the same host does).
pub async fn load(server: &Server, token: &str, paths: &[String], conc: usize, total: usize) -> anyhow::Result<Report> {
    let (addr, token, paths) = (server.addr, token.to_owned(), paths.to_vec());
    let (tx, rx) = tokio::sync::oneshot::channel();
    std::thread::spawn(move || {
        let result = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(anyhow::Error::from)
            .and_then(|rt| rt.block_on(load_on(addr, &token, &paths, conc, total)));
        let _ = tx.send(result);
    });
    rx.await?
}

async fn load_on(addr: SocketAddr, token: &str, paths: &[String], conc: usize, total: usize) -> anyhow::Result<Report> {
    let next = Arc::new(AtomicUsize::new(0));
    let paths = Arc::new(paths.to_vec());
    let start = Instant::now();
    let mut tasks = Vec::new();
    for _ in 0..conc {
        let (next, paths, token) = (next.clone(), paths.clone(), token.to_owned());
        tasks.push(tokio::spawn(async move {
            let mut conn = Conn { reader: BufReader::new(TcpStream::connect(addr).await?) };
            conn.reader.get_ref().set_nodelay(true)?;
            let host = addr.to_string();
            let (mut client, mut srv, mut bytes) = (Vec::new(), Vec::new(), 0u64);
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= total {
                    break;
                }
                let t = Instant::now();
                let (status, server_ms, len) = conn.get(&host, &paths[i % paths.len()], &token).await?;
                anyhow::ensure!(status == 200, "GET {} answered {status}", paths[i % paths.len()]);
                client.push(t.elapsed().as_secs_f64() * 1e3);
                srv.push(server_ms);
                bytes += len;
            }
            Ok::<_, anyhow::Error>((client, srv, bytes))
        }));
    }
    let (mut client_ms, mut server_ms, mut bytes) = (Vec::new(), Vec::new(), 0);
    for t in tasks {
        let (c, s, b) = t.await??;
        client_ms.extend(c);
        server_ms.extend(s);
        bytes += b;
    }
    let secs = start.elapsed().as_secs_f64();
    client_ms.sort_by(f64::total_cmp);
    server_ms.sort_by(f64::total_cmp);
    Ok(Report { requests: client_ms.len(), secs, client_ms, server_ms, bytes })
}
