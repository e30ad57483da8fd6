//! Crash safety (issue 15): a real `cairn serve` process is killed with SIGKILL while sixteen
//! annotators send heartbeats and submit at once, restarted on the same data, and killed again,
//! a few times per database. Every submit the server acknowledged (201) must be stored
//! afterwards, with its assignment marked submitted and its accepted submit row: nothing lost,
//! nothing half-written. On SQLite the concurrent writes share commits (group commit,
//! `db/group_commit.rs`), so this is also the test that a shared commit acknowledges nobody
//! before its fsync.

mod common;

use cairn::auth::secret;
use cairn::db::Store;
use cairn::domain::status::{AssignmentStatus, SubmitStatus};
use cairn::domain::{Role, TaskType};
use serde_json::{Value, json};
use std::io::{Read, Write};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const ANNOTATORS: usize = 16;
const CYCLES: usize = 3;
const FRAMES: u64 = 30;

/// Starts `cairn serve` on the test database; returns the child and its address.
fn start(db: &common::TestDb) -> (Child, String) {
    common::serve(db).drain()
}

/// One HTTP/1.1 request on its own connection; the status and the body, or None when the
/// connection failed (the server is gone).
fn call(addr: &str, token: &str, path: &str, body: &Value) -> Option<(u16, Value)> {
    let mut conn = std::net::TcpStream::connect(addr).ok()?;
    conn.set_read_timeout(Some(Duration::from_secs(20))).ok()?;
    let body = body.to_string();
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {token}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    conn.write_all(head.as_bytes()).ok()?;
    conn.write_all(body.as_bytes()).ok()?;
    let mut resp = Vec::new();
    conn.read_to_end(&mut resp).ok()?;
    let text = String::from_utf8_lossy(&resp);
    let status = text.strip_prefix("HTTP/1.1 ")?.get(..3)?.parse().ok()?;
    let json = text.split_once("\r\n\r\n").and_then(|(_, b)| serde_json::from_str(b).ok()).unwrap_or(Value::Null);
    Some((status, json))
}

/// A record every gate passes on a 30-frame episode; the instruction names the episode so the
/// copy-paste gate stays quiet.
fn record(episode: i64) -> Value {
    common::flows::record(
        true,
        90,
        json!({"confidence": 0.9, "difficulty": 0.3,
        "instruction": format!("pick up the cube number {episode} and place it on the tray"),
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 8}, {"phase": "grasp", "start_frame": 8, "end_frame": 15},
                     {"phase": "transport", "start_frame": 15, "end_frame": 22}, {"phase": "place", "start_frame": 22, "end_frame": 30}]}),
    )
}

/// A project of `episodes` media-less episodes whose protocol needs no viewing (this test is
/// about durability; the view gates have their own tests), and one API token per annotator.
async fn setup(store: &Store, episodes: usize) -> (i64, Vec<String>) {
    let lead = store.create_user("lee", "h", Role::Lead, 0).await.expect("lead");
    let p = store.create_project("Crash", TaskType::PickPlace, Some(lead.id), 0).await.expect("project");
    let mut protocol = store.current_protocol(p.id, p.task_type, 0).await.expect("protocol").protocol;
    protocol.thresholds.coverage = 0.0;
    protocol.thresholds.speed = 0.0;
    store.save_protocol(p.id, p.task_type, &protocol, lead.id, 0).await.expect("save protocol");
    common::insert_episodes(store, p.id, "b", episodes, FRAMES).await;
    let mut tokens = Vec::new();
    for i in 0..ANNOTATORS {
        let u = store.create_user(&format!("ann{i}"), "h", Role::Annotator, 0).await.expect("user");
        store.add_member(p.id, u.id, 0).await.expect("member");
        let token = secret::new_api_token();
        store.create_token(u.id, &secret::storage_hash(&token), "crash", 0).await.expect("token");
        tokens.push(token);
    }
    (p.id, tokens)
}

/// Annotators submitting as fast as they can until the server disappears; returns the
/// assignments whose submit was acknowledged with 201.
fn annotate(addr: &str, project: i64, tokens: &[String], stop: &Arc<AtomicBool>) -> Vec<i64> {
    let acked = Arc::new(Mutex::new(Vec::new()));
    std::thread::scope(|s| {
        for token in tokens {
            let (acked, stop) = (acked.clone(), stop.clone());
            s.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let Some((200, a)) = call(addr, token, &format!("/api/v1/projects/{project}/next"), &json!({}))
                    else {
                        return;
                    };
                    let id = a["assignment"]["id"].as_i64().expect("id");
                    let episode = a["assignment"]["episode_id"].as_i64().expect("episode");
                    let beat = json!({"displayed": {}, "active_ms": 1000});
                    match call(addr, token, &format!("/api/v1/assignments/{id}/heartbeat"), &beat) {
                        Some((200, _)) => {}
                        Some((s, r)) => panic!("heartbeat answered {s}: {r}"),
                        None => return,
                    }
                    match call(addr, token, &format!("/api/v1/assignments/{id}/submit"), &record(episode)) {
                        Some((201, r)) => {
                            assert_eq!(r["status"], "accepted", "{r}");
                            acked.lock().expect("lock").push(id);
                        }
                        Some((s, r)) => panic!("submit answered {s}: {r}"),
                        None => return,
                    }
                }
            });
        }
    });
    Arc::try_unwrap(acked).expect("threads done").into_inner().expect("lock")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_9_during_concurrent_submits_loses_no_acknowledged_submit() {
    for db in common::backends().await {
        let backend = db.backend;
        let store = db.store().await;
        let (project, tokens) = setup(&store, 1_000).await;
        let mut acked = Vec::new();
        for cycle in 0..CYCLES {
            let (mut child, addr) = start(&db);
            let stop = Arc::new(AtomicBool::new(false));
            // Kill at a different moment each cycle, mid-stream of submits (a debug server on a
            // loaded machine takes a second or more before sixteen annotators get going).
            let delay = Duration::from_millis(3_000 + 700 * cycle as u64);
            let pid = child.id();
            let killer = std::thread::spawn(move || {
                std::thread::sleep(delay);
                let killed = Command::new("kill").args(["-KILL", &pid.to_string()]).status().expect("kill");
                assert!(killed.success());
            });
            let started = Instant::now();
            let got = tokio::task::block_in_place(|| annotate(&addr, project, &tokens, &stop));
            stop.store(true, Ordering::Relaxed);
            killer.join().expect("killer");
            let _ = child.wait();
            assert!(!got.is_empty(), "{backend}, cycle {cycle}: no submit got through in {:?}", started.elapsed());
            eprintln!("{backend}, cycle {cycle}: {} submits acknowledged before SIGKILL", got.len());
            acked.extend(got);
        }
        // A server starts cleanly on what the kills left behind and hands out work.
        let (mut child, addr) = start(&db);
        let ready = call(&addr, &tokens[0], &format!("/api/v1/projects/{project}/next"), &json!({}));
        assert!(matches!(ready, Some((200 | 204, _))), "{backend}: the restarted server answers: {ready:?}");
        let _ = child.kill();
        let _ = child.wait();
        // Every acknowledged submit is stored whole: the annotation, the assignment marked
        // submitted and the accepted submit row, written in one transaction.
        let annotations = store.project_annotations(project).await.expect("annotations");
        let accepted = store
            .project_submissions(project)
            .await
            .expect("submissions")
            .iter()
            .filter(|s| s.status == SubmitStatus::Accepted)
            .count();
        assert_eq!(annotations.len(), accepted, "{backend}: an annotation for every accepted submit, and no other");
        for id in &acked {
            let a = store.assignment(*id).await.expect("acknowledged assignment");
            assert_eq!(
                a.status,
                AssignmentStatus::Submitted,
                "{backend}: assignment {id} acknowledged but not submitted"
            );
            let last = store.latest_submission(*id).await.expect("latest").expect("a submit row");
            assert_eq!(last.status, SubmitStatus::Accepted, "{backend}: assignment {id}");
        }
        let mut stored: Vec<i64> = Vec::new();
        for a in &annotations {
            stored.push(a.episode_id * 100 + a.slot);
        }
        stored.sort_unstable();
        let before = stored.len();
        stored.dedup();
        assert_eq!(stored.len(), before, "{backend}: no episode slot annotated twice");
        assert!(
            annotations.len() >= acked.len(),
            "{backend}: {} stored < {} acknowledged",
            annotations.len(),
            acked.len()
        );
        eprintln!("{backend}: {} acknowledged over {CYCLES} kills, {} stored", acked.len(), annotations.len());
    }
}
