//! `cairn bench workflow`: the annotation loop at project scale. 1, then 8 annotators (or the
//! counts of `--annotators 1,8,32`) work concurrently on a project of media-less episodes
//! (2,000 in 4 batches, 300 frames each): `next`, one heartbeat, `submit` — through the router
//! in process, or over loopback TCP with `--http` (authentication, authorization, the quality
//! gates, and after each accepted submit the batch's agreement re-measured for the halt rule),
//! on the store the benchmark was given. Prints latency percentiles per call, the submit
//! figures of the last tenth separately (the batches are fullest then), and the process's CPU
//! time per loop.

use crate::auth::secret;
use crate::clock::system_ms;
use crate::db::NewEpisode;
use crate::domain::protocol_spec::Protocol;
use crate::domain::{Role, TaskType};
use crate::ingest::manifest::Manifest;
use crate::state::AppState;
use axum::body::Body;
use axum::http::{Request, header};
use http_body_util::BodyExt;
use std::time::Instant;
use tower::ServiceExt;

const EPISODES: usize = 2000;
const BATCHES: usize = 4;
const FRAMES: u64 = 300;

/// POSTs `body` to `path` through the router with a bearer token: status, ms, JSON answer.
pub(super) async fn call(
    router: &axum::Router,
    token: &str,
    path: &str,
    body: serde_json::Value,
) -> anyhow::Result<(u16, f64, serde_json::Value)> {
    let req = Request::post(path)
        .header(header::AUTHORIZATION, format!("Bearer {token}"))
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(body.to_string()))?;
    let t = Instant::now();
    let resp = router.clone().oneshot(req).await?;
    let status = resp.status().as_u16();
    let bytes = resp.into_body().collect().await?.to_bytes();
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let json = if bytes.is_empty() { serde_json::Value::Null } else { serde_json::from_slice(&bytes)? };
    Ok((status, ms, json))
}

/// A submit's record (passes the default gates).
pub(super) fn record(episode: i64) -> serde_json::Value {
    serde_json::json!({"success": true, "score": 90, "confidence": 0.9, "difficulty": 0.3,
        "instruction": format!("pick up the cube number {episode} and place it on the tray"),
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 80}, {"phase": "grasp", "start_frame": 80, "end_frame": 150},
                     {"phase": "transport", "start_frame": 150, "end_frame": 230}, {"phase": "place", "start_frame": 230, "end_frame": FRAMES}],
        "events": [{"type": "first_contact", "frame": 85}, {"type": "release", "frame": 240}], "metadata": {}})
}

/// The 1-minute load average, as `uptime` shows it.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_owned))
        .unwrap_or_default()
}

fn line(label: &str, ms: &mut [f64]) {
    ms.sort_by(f64::total_cmp);
    println!(
        "{label:<22} {:>6} calls  p50 {:>7.2} ms  p90 {:>7.2} ms  p99 {:>7.2} ms  max {:>7.2} ms",
        ms.len(),
        super::pct(ms, 0.5),
        super::pct(ms, 0.9),
        super::pct(ms, 0.99),
        ms.last().copied().unwrap_or(f64::NAN)
    );
}

/// How the annotators reach the server.
#[derive(Clone, Copy, Debug)]
pub enum Over {
    /// Through the router in process (`tower::oneshot`: the HTTP stack without sockets), on
    /// the server's runtime.
    Router,
    /// Over loopback TCP to the server listening at this address, one keep-alive connection
    /// per annotator, from a runtime of their own on a thread of its own.
    Http(std::net::SocketAddr),
}

/// Where one annotator's calls go.
enum Client {
    Router(axum::Router),
    Http(super::client::Conn),
}

impl Client {
    async fn post(
        &mut self,
        token: &str,
        path: &str,
        body: serde_json::Value,
    ) -> anyhow::Result<(u16, f64, serde_json::Value)> {
        match self {
            Client::Router(router) => call(router, token, path, body).await,
            Client::Http(conn) => {
                let t = Instant::now();
                let (status, bytes) = conn.post(path, token, body.to_string().as_bytes()).await?;
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let json = if bytes.is_empty() { serde_json::Value::Null } else { serde_json::from_slice(&bytes)? };
                Ok((status, ms, json))
            }
        }
    }
}

/// CPU seconds (user and system) this process has used so far, from /proc/self/stat.
fn own_cpu_secs() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = after.split_whitespace().collect();
    // After the command name: state is field 3; utime and stime are fields 14 and 15.
    let get = |i: usize| fields.get(i - 3).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (get(14) + get(15)) / 100.0
}

/// Runs the benchmark on `state`'s store with each number of concurrent `annotators` (1 and 8
/// by default), each run on a fresh project; `submits` per run, spread over the annotators.
pub async fn run(state: &AppState, submits: usize, annotators: &[usize], over: Over) -> anyhow::Result<()> {
    for &annotators in annotators {
        run_with(state, annotators, submits, over).await?;
    }
    Ok(())
}

/// What one annotator measured: `next`, heartbeat and submit latencies (submits with when
/// they were answered).
type Measured = (Vec<f64>, Vec<f64>, Vec<(Instant, f64)>);

/// One annotator's loop: `per` times `next`, a heartbeat, `submit`.
async fn annotate(
    mut client: Client,
    state: AppState,
    token: String,
    pid: i64,
    per: usize,
    advance: i64,
) -> anyhow::Result<Measured> {
    let (mut next, mut beat, mut submit) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..per {
        let (s, ms, a) = client.post(&token, &format!("/api/v1/projects/{pid}/next"), serde_json::json!({})).await?;
        anyhow::ensure!(s == 200, "next answered {s}");
        next.push(ms);
        let id = a["assignment"]["id"].as_i64().unwrap_or(0);
        let episode = a["assignment"]["episode_id"].as_i64().unwrap_or(0);
        // The bench's episodes have no media: the delivery the frame endpoints would log is
        // logged here (frame serving has its own benchmark).
        let user = a["assignment"]["user_id"].as_i64().unwrap_or(0);
        state.deliveries.record(user, episode, "front", 0, i64::try_from(FRAMES).unwrap_or(0) - 1);
        state.clock.advance(advance);
        let active = if advance == 0 { ACTIVE_MS } else { advance };
        let hb = serde_json::json!({"displayed": {"front": [[0, FRAMES - 1]]}, "active_ms": active});
        let (s, ms, _) = client.post(&token, &format!("/api/v1/assignments/{id}/heartbeat"), hb).await?;
        anyhow::ensure!(s == 200, "heartbeat answered {s}");
        beat.push(ms);
        let (s, ms, r) = client.post(&token, &format!("/api/v1/assignments/{id}/submit"), record(episode)).await?;
        anyhow::ensure!(s == 201 && r["status"] == "accepted", "submit answered {s}: {r}");
        submit.push((Instant::now(), ms));
    }
    Ok((next, beat, submit))
}

/// Runs every annotator's loop to the end, as `over` says.
async fn drive(
    state: &AppState,
    over: Over,
    tokens: Vec<String>,
    pid: i64,
    per: usize,
    advance: i64,
) -> anyhow::Result<Vec<Measured>> {
    async fn all(
        state: AppState,
        over: Over,
        router: Option<axum::Router>,
        tokens: Vec<String>,
        pid: i64,
        per: usize,
        advance: i64,
    ) -> anyhow::Result<Vec<Measured>> {
        let mut tasks = tokio::task::JoinSet::new();
        for token in tokens {
            let client = match (over, &router) {
                (Over::Http(addr), _) => Client::Http(super::client::Conn::connect(addr).await?),
                (Over::Router, Some(r)) => Client::Router(r.clone()),
                (Over::Router, None) => anyhow::bail!("no router"),
            };
            tasks.spawn(annotate(client, state.clone(), token, pid, per, advance));
        }
        let mut out = Vec::new();
        while let Some(r) = tasks.join_next().await {
            out.push(r??);
        }
        Ok(out)
    }
    match over {
        Over::Router => {
            all(state.clone(), over, Some(crate::http::router(state.clone())), tokens, pid, per, advance).await
        }
        Over::Http(_) => {
            // The clients on a thread and runtime of their own, as in `client::load`.
            let (tx, rx) = tokio::sync::oneshot::channel();
            let state = state.clone();
            std::thread::spawn(move || {
                let result = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                    .map_err(anyhow::Error::from)
                    .and_then(|rt| rt.block_on(all(state, over, None, tokens, pid, per, advance)));
                let _ = tx.send(result);
            });
            rx.await?
        }
    }
}

/// Active time each heartbeat claims; the project's protocol expects one second of it.
const ACTIVE_MS: i64 = 1_500;

async fn run_with(state: &AppState, annotators: usize, submits: usize, over: Over) -> anyhow::Result<()> {
    let store = &state.store;
    let now = system_ms();
    let project = store.create_project(&format!("bench workflow {annotators}"), TaskType::PickPlace, None, now).await?;
    let m = Manifest::synthetic(FRAMES);
    let t = Instant::now();
    for i in 0..EPISODES {
        let key = format!("wf-{annotators}-{i}");
        let batch = format!("batch-{}", i % BATCHES);
        store
            .insert_episode(&NewEpisode {
                project_id: project.id,
                batch: &batch,
                content_hash: &key,
                media_key: &key,
                source_name: &key,
                source_bytes: 1,
                created_by: None,
                manifest: &m,
                now_ms: now,
            })
            .await?;
    }
    println!("\n({EPISODES} episodes in {BATCHES} batches stored in {:.1} s)", t.elapsed().as_secs_f64());
    let hash = crate::auth::password::hash("bench password!".into()).await?;
    let (mut tokens, mut by) = (Vec::new(), 0);
    for i in 0..annotators {
        let u = store.create_user(&format!("wf-{annotators}-annotator-{i}"), &hash, Role::Annotator, now).await?;
        store.add_member(project.id, u.id, now).await?;
        by = u.id;
        let token = secret::new_api_token();
        store.create_token(u.id, &secret::storage_hash(&token), "bench", now).await?;
        tokens.push(token);
    }
    // A protocol that expects one second of work per episode, so that the speed-run gate passes
    // without moving the server's clock: a clock moved by 40 s per loop would expire the access
    // cache (1 s) and ask for the token's last-use write on every request — costs that 32 real
    // annotators, whose 40 s pass in real time, never cause.
    // `CAIRN_BENCH_ADVANCE_MS=40000` runs the loop as the bench did before (the default
    // protocol, the clock moved by that much per loop), to compare.
    let advance: i64 = std::env::var("CAIRN_BENCH_ADVANCE_MS").ok().and_then(|v| v.parse().ok()).unwrap_or(0);
    if advance == 0 {
        let mut protocol = Protocol::for_task(TaskType::PickPlace);
        protocol.expected_secs.min = 1;
        protocol.thresholds.speed = 1.0;
        store.save_protocol(project.id, TaskType::PickPlace, &protocol, by, now).await?;
    } else {
        println!("(the clock moved by {advance} ms per loop, the default protocol)");
    }
    let per = submits.div_ceil(annotators);
    let commits_before = store.group_commit_counts();
    let cpu_before = own_cpu_secs();
    let start = Instant::now();
    let (mut next, mut beat, mut submit) = (Vec::new(), Vec::new(), Vec::new());
    for (n, b, s) in drive(state, over, tokens, project.id, per, advance).await? {
        next.extend(n);
        beat.extend(b);
        submit.extend(s);
    }
    let secs = start.elapsed().as_secs_f64();
    submit.sort_by_key(|(at, _)| *at);
    let mut late: Vec<f64> = submit[submit.len() - submit.len() / 10..].iter().map(|(_, ms)| *ms).collect();
    let mut all: Vec<f64> = submit.iter().map(|(_, ms)| *ms).collect();
    println!(
        "{annotators} annotator(s), {} submits in {secs:.1} s = {:.0} annotations/s",
        all.len(),
        all.len() as f64 / secs
    );
    let cpu = own_cpu_secs() - cpu_before;
    println!(
        "CPU {cpu:.1} s ({:.2} of the cores busy) = {:.2} ms per loop (next, heartbeat, submit; clients included), load average {}",
        cpu / secs,
        cpu * 1e3 / all.len() as f64,
        load_average()
    );
    if let (Some((g0, j0)), Some((g1, j1))) = (commits_before, store.group_commit_counts()) {
        let (groups, jobs) = (g1 - g0, j1 - j0);
        println!(
            "group commit: {jobs} write transactions in {groups} commits ({:.1} per fsync)",
            jobs as f64 / groups.max(1) as f64
        );
    }
    line("POST next", &mut next);
    line("POST heartbeat", &mut beat);
    line("POST submit", &mut all);
    line("POST submit, last 10%", &mut late);
    let submitted = store.queue_sizes(project.id).await?.submitted;
    println!("(batches then hold {submitted} annotations, {:.0} per batch)", submitted as f64 / BATCHES as f64);
    Ok(())
}
