//! `cairn demo`: demo users (one per role, plus a second annotator for double annotation), a
//! demo project, and generated demo episodes in three batches, all created idempotently;
//! then serve.

use crate::auth::{password, secret};
use crate::clock::system_ms;
use crate::config::Config;
use crate::db::CurrentProtocol;
use crate::db::StoreError;
use crate::demo::Plan;
use crate::domain::{Role, TaskType};

/// The demo accounts.
pub const DEMO_USERS: [(&str, Role); 5] = [
    ("annotator", Role::Annotator),
    ("annotator2", Role::Annotator),
    ("reviewer", Role::Reviewer),
    ("lead", Role::Lead),
    ("admin", Role::Admin),
];

/// The demo project's name.
pub const DEMO_PROJECT: &str = "Demo pick-place";

/// How much demo data to generate.
#[derive(Clone, Copy, Debug)]
pub struct DemoSize {
    /// Episodes in all (spread over three batches).
    pub episodes: usize,
    /// Length of each, seconds.
    pub seconds: f64,
    /// Cameras per episode (front, wrist, side).
    pub cameras: usize,
}

/// The demo episodes: outcomes mixed, colours, positions and phase timings varied.
pub fn plans(size: DemoSize) -> Vec<(String, Plan)> {
    use crate::demo::Outcome::{Drop, Misplaced, MissedGrasp, Success};
    let outcomes = [
        Success,
        Success,
        MissedGrasp,
        Success,
        Success,
        Drop,
        Success,
        Misplaced,
        Success,
        Success,
        Success,
        MissedGrasp,
    ];
    let colours = [
        ("red", [210, 40, 40]),
        ("blue", [40, 80, 210]),
        ("green", [40, 160, 70]),
        ("yellow", [230, 200, 40]),
        ("orange", [235, 130, 30]),
        ("purple", [140, 60, 180]),
    ];
    let batches = ["demo-a", "demo-b", "demo-c"];
    let per_batch = size.episodes.div_ceil(3).max(1);
    (0..size.episodes)
        .map(|i| {
            let mut rng = crate::demo::signals_rng(i as u64 + 1);
            let plan = Plan {
                seed: i as u64 + 1,
                seconds: size.seconds,
                outcome: outcomes[i % outcomes.len()],
                colour: colours[i % colours.len()],
                start: (0.3 + rng.sym(0.06), 0.45 + rng.sym(0.08)),
                target: (0.72 + rng.sym(0.05), 0.55 + rng.sym(0.08)),
                phases: [0.25 + rng.sym(0.03), 0.42 + rng.sym(0.03), 0.75 + rng.sym(0.03)],
            };
            (batches[(i / per_batch).min(2)].to_owned(), plan)
        })
        .collect()
}

/// Sets up the demo, prints the new passwords once, then serves when `serve` is set.
pub async fn run(config: Config, serve: bool, size: DemoSize) -> anyhow::Result<()> {
    let store = crate::serve::open_store(&config).await?;
    let now = system_ms();
    println!("Cairn demo in {}", config.data_dir.display());
    let mut ids = Vec::new();
    for (name, role) in DEMO_USERS {
        match store.user_by_name(name).await {
            Ok(u) => {
                println!(
                    "  user {name:<11} {role:<9} exists (its password was printed when it was created; reset with `cairn user set-password {name}`)"
                );
                ids.push(u.id);
            }
            Err(StoreError::NotFound) => {
                let pw = secret::new_password();
                let hash = password::hash(pw.clone()).await?;
                let u = store.create_user(name, &hash, role, now).await?;
                println!("  user {name:<11} {role:<9} password {pw}");
                ids.push(u.id);
            }
            Err(e) => return Err(e.into()),
        }
    }
    let project = match store.project_by_name(DEMO_PROJECT).await {
        Ok(p) => p,
        Err(StoreError::NotFound) => store.create_project(DEMO_PROJECT, TaskType::PickPlace, None, now).await?,
        Err(e) => return Err(e.into()),
    };
    for id in ids.iter().copied() {
        store.add_member(project.id, id, now).await?;
    }
    // Version 2 of the demo protocol: the pick-place defaults plus a vocabulary for the demo
    // scenes and an optional metadata field (version 1 stays the task type's defaults).
    let CurrentProtocol { version, mut protocol } = store.current_protocol(project.id, project.task_type, now).await?;
    if version == 1 {
        protocol.vocabulary = serde_json::from_value(serde_json::json!({
            "objects": [{"name": "cube", "aliases": ["block", "box"]}, {"name": "tray"}],
            "colours": ["red", "blue", "green", "yellow", "orange", "purple", "white"],
            "shapes": ["small", "large", "big", "square"],
            "materials": ["plastic", "wooden"],
            "spatial": ["on", "in", "onto", "into", "left", "right", "top", "center", "upright"],
            "verbs": {"pick": ["grasp", "grab", "take", "lift"], "place": ["put", "set", "drop", "move"]},
            "other": ["the", "a", "an", "and", "it", "up", "of", "from", "then", "to", "side"]
        }))?;
        protocol.metadata_fields = serde_json::from_value(serde_json::json!([
            {"name": "lighting", "type": "choice", "required": false, "allowed": ["good", "dim", "glare"]}
        ]))?;
        protocol.validate()?;
        let lead = ids[3];
        store.save_protocol(project.id, project.task_type, &protocol, lead, now).await?;
    }
    println!("  project {:?} (id {}) with every demo user as a member", project.name, project.id);
    let state = crate::state::AppState::new(store.clone(), config.clone())?;
    state.ingestor.sweep().await?;
    let dir = config.data_dir.join("demo-episodes");
    let (mut new, mut present) = (0, 0);
    for (i, (batch, plan)) in plans(size).into_iter().enumerate() {
        let folder = dir.join(&batch);
        std::fs::create_dir_all(&folder)?;
        let path = folder.join(format!("episode_{i}.hdf5"));
        if !path.exists() {
            // Written under a temporary name first, so an interrupted run never leaves a
            // half-written file that a later run would ingest.
            let tmp = folder.join(format!(".episode_{i}.hdf5.tmp"));
            let p = plan.clone();
            let t = tmp.clone();
            tokio::task::spawn_blocking(move || crate::demo::write_episode(&t, &p, 480, 360, size.cameras)).await??;
            std::fs::rename(&tmp, &path)?;
        }
        let req = crate::ingest::pipeline::Request {
            project_id: project.id,
            batch: batch.clone(),
            source_name: format!("{batch}/episode_{i}.hdf5"),
            path,
            created_by: None,
            options: Default::default(),
        };
        match state.ingestor.ingest(req, |_| {}).await? {
            crate::ingest::pipeline::Outcome::Ingested { .. } => new += 1,
            crate::ingest::pipeline::Outcome::AlreadyPresent { .. } => present += 1,
            crate::ingest::pipeline::Outcome::Failed { error, .. } => {
                anyhow::bail!("demo episode failed to ingest: {error}")
            }
        }
    }
    println!(
        "  {} demo episodes in batches demo-a, demo-b, demo-c ({new} new, {present} already present)",
        new + present
    );
    simulated_agreement(&state, &dir, size, &ids, now).await?;
    store.close().await;
    if serve {
        println!("Open http://{} and log in with one of the users above.", config.listen);
        crate::serve::run(config).await?;
    }
    Ok(())
}

/// Scores of the two simulated annotators per batch: close (ship), noisy (reconcile), and a
/// batch where they also disagree on success (halt).
const SIM_SCORES: [([i64; 4], [i64; 4]); 3] =
    [([90, 85, 15, 88], [92, 80, 20, 86]), ([90, 30, 85, 50], [78, 42, 66, 64]), ([90, 85, 88, 20], [30, 82, 35, 75])];

/// A second demo project, "Demo agreement (simulated)", holding the same episodes annotated by
/// two simulated annotators, so that the dashboard, the agreement report and the
/// reconciliation queue have something to show from the first run: one batch that ships, one
/// to reconcile, one halted. The main demo project stays untouched for real annotators.
async fn simulated_agreement(
    state: &crate::state::AppState,
    dir: &std::path::Path,
    size: DemoSize,
    people: &[i64],
    now: i64,
) -> anyhow::Result<()> {
    let store = &state.store;
    let name = "Demo agreement (simulated)";
    let project = match store.project_by_name(name).await {
        Ok(p) => p,
        Err(StoreError::NotFound) => store.create_project(name, TaskType::PickPlace, None, now).await?,
        Err(e) => return Err(e.into()),
    };
    for id in people.iter().skip(2) {
        store.add_member(project.id, *id, now).await?; // reviewer, lead, admin
    }
    let mut sims = Vec::new();
    for sim in ["sim-annotator-1", "sim-annotator-2"] {
        let u = match store.user_by_name(sim).await {
            Ok(u) => u,
            Err(StoreError::NotFound) => {
                let hash = password::hash(secret::new_password()).await?;
                let u = store.create_user(sim, &hash, Role::Annotator, now).await?;
                store.disable_user(sim).await?; // simulated: nobody logs in as them
                u
            }
            Err(e) => return Err(e.into()),
        };
        store.add_member(project.id, u.id, now).await?;
        sims.push(u.id);
    }
    // Version 2: batches of four episodes are enough evidence to halt one (the default is ten).
    let CurrentProtocol { version, mut protocol } = store.current_protocol(project.id, project.task_type, now).await?;
    if version == 1 {
        protocol.thresholds.min_items = 4;
        store.save_protocol(project.id, project.task_type, &protocol, people[3], now).await?;
    }
    let plans = plans(size);
    for (i, (batch, _)) in plans.iter().enumerate() {
        let req = crate::ingest::pipeline::Request {
            project_id: project.id,
            batch: batch.clone(),
            source_name: format!("{batch}/episode_{i}.hdf5"),
            path: dir.join(batch).join(format!("episode_{i}.hdf5")),
            created_by: None,
            options: Default::default(),
        };
        if let crate::ingest::pipeline::Outcome::Failed { error, .. } = state.ingestor.ingest(req, |_| {}).await? {
            anyhow::bail!("demo episode failed to ingest: {error}");
        }
    }
    let episodes = store.list_episodes(project.id, None, 1000, 0).await?.episodes;
    // The simulated work is spread over the last hours (one submit every five minutes), so the
    // dashboard's agreement-over-time lines have a course to show.
    let mut at = now - 2 * episodes.len() as i64 * 300_000;
    for (slot, user) in sims.iter().enumerate() {
        while let Some(a) = store.next_assignment_with(project.id, *user, 2, now).await? {
            let Some(e) = episodes.iter().find(|e| e.id == a.episode_id) else { break };
            let i: usize = e
                .source_name
                .split("episode_")
                .nth(1)
                .and_then(|r| r.trim_end_matches(".hdf5").parse().ok())
                .unwrap_or(0);
            let plan = &plans[i.min(plans.len() - 1)].1;
            let batch = ["demo-a", "demo-b", "demo-c"].iter().position(|b| *b == e.batch).unwrap_or(0);
            let score = if slot == 0 { SIM_SCORES[batch].0[i % 4] } else { SIM_SCORES[batch].1[i % 4] };
            let record = simulated_record(plan, e.frame_count, slot, batch, score);
            let success = record["success"].as_bool().unwrap_or(true);
            at += 300_000;
            store.submit(&a, &record.to_string(), success, "[]", 2, at).await?;
        }
    }
    // As an accepted submit does: the batch whose agreement is too low halts, and the
    // disagreements open reconciliation items.
    let CurrentProtocol { version, protocol } = store.current_protocol(project.id, project.task_type, now).await?;
    for b in store.batches(project.id).await? {
        crate::workflow::submit::remeasure(state, project.id, b.id, version, &protocol).await?;
    }
    println!("  project {name:?} (id {}): the same episodes labelled by two simulated annotators:", project.id);
    // In plain words, per batch (the halt logged above is this demo working as intended).
    for b in crate::workflow::export::readiness(state, &project, &protocol, None).await? {
        let why = b.readiness.reasons.join("; ");
        let band: Vec<String> =
            b.agreement.iter().filter(|a| a.status == "reconcile").map(|a| a.kind.replace('_', " ")).collect();
        let line = match b.readiness.state {
            "ready" if band.is_empty() => "ready to export: the two annotators agree".to_owned(),
            "ready" => format!(
                "ready to export, though its {} agreement is in the reconcile band (the reviewer's queue says why no \
                 episode needs adjudicating)",
                band.join(" and ")
            ),
            "reconcile" => format!("{why} in the reviewer's queue"),
            "halted" => format!(
                "halted on purpose ({}); log in as lead to revise the protocol and re-open it",
                why.trim_start_matches("halted: ")
            ),
            _ => format!("not ready ({why})"),
        };
        println!("    batch {}: {line}", b.name);
    }
    Ok(())
}

/// One simulated annotator's labels of a demo episode: the plan's truth, shifted by a
/// batch-dependent number of frames for the second annotator.
fn simulated_record(plan: &Plan, frames: i64, slot: usize, batch: usize, score: i64) -> serde_json::Value {
    let shift = if slot == 0 { 0 } else { [1, 2, 6][batch] };
    let at = |f: f64| ((f * frames as f64).round() as i64 + shift).clamp(1, frames - 1);
    let [g0, t0, p0] = plan.phases;
    let cuts = [at(g0), at(t0), at(p0)];
    // The truth, except in the halted batch, where the second annotator calls two episodes the
    // other way.
    let truth = plan.outcome == crate::demo::Outcome::Success;
    let success = if batch == 2 && slot == 1 && plan.seed % 2 == 1 { !truth } else { truth };
    let phases = ["reach", "grasp", "transport", "place"];
    let mut segments = Vec::new();
    let mut start = 0;
    for (k, end) in cuts.iter().copied().chain(std::iter::once(frames)).enumerate() {
        segments.push(
            serde_json::json!({"phase": phases[k], "start_frame": start, "end_frame": end.max(start + 1), "arm": null}),
        );
        start = end.max(start + 1);
    }
    let contact = at(g0 + (t0 - g0) * 0.55);
    let verb = if slot == 0 || batch == 0 { "pick up" } else { "grasp" };
    serde_json::json!({
        "success": success, "score": score,
        "failure_cause": if success { serde_json::Value::Null } else { serde_json::json!("grasp") },
        "borderline": false, "confidence": 0.8, "difficulty": 0.3,
        "instruction": format!("{verb} the {} cube and place it on the white tray", plan.colour.0),
        "segments": segments,
        "events": [{"type": "first_contact", "frame": contact, "arm": null}, {"type": "release", "frame": at(p0 + (1.0 - p0) * 0.3), "arm": null}],
        "metadata": {}
    })
}
