//! `cairn demo`: demo users (one per role, plus a second annotator for double annotation), a
//! demo project, and generated demo episodes in three batches, all created idempotently;
//! then serve.

use crate::auth::{password, secret};
use crate::clock::system_ms;
use crate::config::Config;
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
    let (version, mut protocol) = store.current_protocol(project.id, project.task_type, now).await?;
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
    store.close().await;
    if serve {
        println!("Open http://{} and log in with one of the users above.", config.listen);
        crate::serve::run(config).await?;
    }
    Ok(())
}
