//! `cairn demo`: demo users (one per role, plus a second annotator for double annotation) and
//! a demo project, created idempotently; then serve.

use crate::auth::{password, secret};
use crate::clock::system_ms;
use crate::config::Config;
use crate::db::StoreError;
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

/// Sets up the demo, prints the new passwords once, then serves when `serve` is set.
pub async fn run(config: Config, serve: bool) -> anyhow::Result<()> {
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
    for id in ids {
        store.add_member(project.id, id, now).await?;
    }
    println!("  project {:?} (id {}) with every demo user as a member", project.name, project.id);
    store.close().await;
    if serve {
        println!("Open http://{} and log in with one of the users above.", config.listen);
        crate::serve::run(config).await?;
    }
    Ok(())
}
