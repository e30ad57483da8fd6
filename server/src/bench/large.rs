//! `cairn bench large` (issue 14, target 4): a project of 100 000 episodes and 200 000
//! annotations — 100 batches of 1 000 media-less episodes, each labelled by two annotators,
//! seeded in bulk (`db/bench_seed.rs`) — plus an open batch of 2 000 episodes for the
//! annotation loop. Measured through the router in process, as a lead's browser or script asks:
//! the dashboard page, the agreement report, the episode list (first and last page), each
//! once cold (every batch's agreement measured) and then warm; `next` + heartbeat + submit
//! on the open batch; and the process's resident memory at rest and at its peak, against the
//! target of staying within 64 MiB of idle.

use super::export::{Sampler, cpu_s, record, rss_kib};
use super::workflow::{call, record as submit_record};
use crate::auth::secret;
use crate::clock::system_ms;
use crate::db::NewEpisode;
use crate::domain::{Role, TaskType};
use crate::ingest::manifest::Manifest;
use crate::state::AppState;
use axum::body::Body;
use axum::http::{Request, header};
use http_body_util::BodyExt;
use std::time::Instant;
use tower::ServiceExt;

const BATCHES: usize = 100;
const PER_BATCH: usize = 1000;
const OPEN: usize = 2000;
const FRAMES: u64 = 300;
/// Warm repetitions of each read.
const WARM: usize = 5;

/// GETs `path` with a bearer token: status, ms, body bytes.
async fn get(router: &axum::Router, token: &str, path: &str) -> anyhow::Result<(u16, f64, usize)> {
    let req = Request::get(path).header(header::AUTHORIZATION, format!("Bearer {token}")).body(Body::empty())?;
    let t = Instant::now();
    let resp = router.clone().oneshot(req).await?;
    let status = resp.status().as_u16();
    let bytes = resp.into_body().collect().await?.to_bytes();
    Ok((status, t.elapsed().as_secs_f64() * 1e3, bytes.len()))
}

fn mib(kib: u64) -> f64 {
    kib as f64 / 1024.0
}

/// Runs the large-project figures on `state` (a fresh store).
pub async fn run(state: &AppState) -> anyhow::Result<()> {
    let store = &state.store;
    let before = rss_kib();
    let now = system_ms();
    let hash = crate::auth::password::hash("bench password!".into()).await?;
    let lead = store.create_user("large-lead", &hash, Role::Lead, now).await?;
    let (a, b) = (
        store.create_user("large-a", &hash, Role::Annotator, now).await?,
        store.create_user("large-b", &hash, Role::Annotator, now).await?,
    );
    let project = store.create_project("large", TaskType::PickPlace, Some(lead.id), now).await?;
    let t = Instant::now();
    for k in 0..BATCHES {
        store.seed_annotated_batch(project.id, &format!("L{k:03}"), PER_BATCH, 300, &[a.id, b.id], record).await?;
    }
    let m = Manifest::synthetic(FRAMES);
    for i in 0..OPEN {
        let key = format!("large-open-{i}");
        store
            .insert_episode(&NewEpisode {
                project_id: project.id,
                batch: "open",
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
    // Media-less: nothing for the checks and detectors to read (the few they claimed while
    // the batch was being stored fail and are logged).
    store.seed_automation_done(project.id).await?;
    println!(
        "({} episodes in {} batches, {} annotations, seeded in {:.1} s)",
        BATCHES * PER_BATCH + OPEN,
        BATCHES + 1,
        BATCHES * PER_BATCH * 2,
        t.elapsed().as_secs_f64()
    );
    let token = secret::new_api_token();
    store.create_token(lead.id, &secret::storage_hash(&token), "bench", now).await?;
    let router = crate::http::router(state.clone());
    let idle = rss_kib();
    let sampler = Sampler::start();

    let pid = project.id;
    let pages = (BATCHES * PER_BATCH + OPEN).div_ceil(50);
    let reads = [
        ("dashboard page", format!("/projects/{pid}/dashboard")),
        ("agreement report (API)", format!("/api/v1/projects/{pid}/agreement")),
        ("episode list page 1", format!("/projects/{pid}/episodes")),
        ("episode list, last page", format!("/projects/{pid}/episodes?page={pages}")),
        ("episodes (API)", format!("/api/v1/projects/{pid}/episodes")),
    ];
    for (label, path) in &reads {
        let cpu = cpu_s();
        let (s, cold, bytes) = get(&router, &token, path).await?;
        let cold_cpu = cpu_s() - cpu;
        anyhow::ensure!(s == 200, "{label}: {path} answered {s}");
        let mut warm = Vec::new();
        let cpu = cpu_s();
        for _ in 0..WARM {
            warm.push(get(&router, &token, path).await?.1);
        }
        let warm_cpu = (cpu_s() - cpu) / WARM as f64;
        warm.sort_by(f64::total_cmp);
        println!(
            "{label:<26} first {cold:>8.1} ms (CPU {:>6.1} ms)   then p50 {:>7.1} ms, max {:>7.1} ms (CPU {:>6.1} ms)   {:>8} bytes",
            cold_cpu * 1e3,
            super::pct(&warm, 0.5),
            warm.last().copied().unwrap_or(f64::NAN),
            warm_cpu * 1e3,
            bytes
        );
    }

    // The annotation loop on the open batch, one annotator at a time: the figures of
    // `cairn bench workflow`, now in a project 50 times its size.
    let ann = store.create_user("large-annotator", &hash, Role::Annotator, now).await?;
    store.add_member(pid, ann.id, now).await?;
    let ann_token = secret::new_api_token();
    store.create_token(ann.id, &secret::storage_hash(&ann_token), "bench", now).await?;
    let (mut next, mut submit) = (Vec::new(), Vec::new());
    for _ in 0..200 {
        let (s, ms, a) =
            call(&router, &ann_token, &format!("/api/v1/projects/{pid}/next"), serde_json::json!({})).await?;
        anyhow::ensure!(s == 200, "next answered {s}: {a}");
        next.push(ms);
        let id = a["assignment"]["id"].as_i64().unwrap_or(0);
        let episode = a["assignment"]["episode_id"].as_i64().unwrap_or(0);
        state.deliveries.record(ann.id, episode, "front", 0, i64::try_from(FRAMES).unwrap_or(0) - 1);
        state.clock.advance(40_000);
        let hb = serde_json::json!({"displayed": {"front": [[0, FRAMES - 1]]}, "active_ms": 40_000});
        let (s, _, _) = call(&router, &ann_token, &format!("/api/v1/assignments/{id}/heartbeat"), hb).await?;
        anyhow::ensure!(s == 200, "heartbeat answered {s}");
        let (s, ms, r) =
            call(&router, &ann_token, &format!("/api/v1/assignments/{id}/submit"), submit_record(episode)).await?;
        anyhow::ensure!(s == 201 && r["status"] == "accepted", "submit answered {s}: {r}");
        submit.push(ms);
    }
    for (label, ms) in [("POST next", &mut next), ("POST submit", &mut submit)] {
        ms.sort_by(f64::total_cmp);
        println!(
            "{label:<26} {} calls, one annotator: p50 {:>7.2} ms  p99 {:>7.2} ms",
            ms.len(),
            super::pct(ms, 0.5),
            super::pct(ms, 0.99)
        );
    }
    let peak = sampler.peak();
    println!(
        "memory: RSS {:.1} MiB before seeding, {:.1} MiB at rest after it, peak {:.1} MiB during the reads and \
         the loop (+{:.1} MiB over the rest after seeding, +{:.1} MiB over before; target: within 64 MiB)",
        mib(before),
        mib(idle),
        mib(peak),
        mib(peak.saturating_sub(idle)),
        mib(peak.saturating_sub(before))
    );
    Ok(())
}
