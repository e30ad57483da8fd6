//! `cairn user …`, `cairn token …`, `cairn project …`: administration from the shell, acting
//! directly on the store (whoever can run the binary against the database is an operator).

use crate::auth::{password, secret};
use crate::clock::system_ms;
use crate::config::Config;
use crate::db::{Store, StoreError};
use crate::domain::status::AuditAction;
use crate::domain::{Project, Role, TaskType, validate_password, validate_project_name, validate_username};
use anyhow::{Context, anyhow};
use clap::Subcommand;
use std::io::BufRead;

/// `cairn user …`
#[derive(Subcommand, Debug)]
pub enum UserCommand {
    /// Create a user. Without --password-stdin a random password is generated and printed once.
    Add {
        /// Login name.
        name: String,
        /// annotator, reviewer, lead or admin.
        #[arg(long)]
        role: Role,
        /// Read the password from the first line of standard input.
        #[arg(long)]
        password_stdin: bool,
    },
    /// List users.
    List,
    /// Change a user's role.
    SetRole {
        /// Login name.
        name: String,
        /// annotator, reviewer, lead or admin.
        role: Role,
    },
    /// Set a new password (random and printed, or from standard input); ends the user's sessions.
    SetPassword {
        /// Login name.
        name: String,
        /// Read the password from the first line of standard input.
        #[arg(long)]
        password_stdin: bool,
    },
    /// Disable a user: no login, sessions ended, tokens refused.
    Disable {
        /// Login name.
        name: String,
    },
}

/// `cairn token …`
#[derive(Subcommand, Debug)]
pub enum TokenCommand {
    /// Create an API token for a user and print it once.
    Create {
        /// The user the token acts as.
        name: String,
        /// What the token is for.
        #[arg(long, default_value = "")]
        label: String,
    },
}

/// `cairn project …`
#[derive(Subcommand, Debug)]
pub enum ProjectCommand {
    /// Create a project.
    Create {
        /// Unique name.
        name: String,
        /// pick-place, assembly, insertion, drawer, cloth or bimanual.
        #[arg(long)]
        task_type: TaskType,
    },
    /// Add a user to a project.
    AddMember {
        /// Project name or id.
        project: String,
        /// Login name.
        user: String,
    },
    /// List projects.
    List,
}

async fn store(config: &Config) -> anyhow::Result<Store> {
    crate::serve::open_store(config).await
}

fn read_password(from_stdin: bool) -> anyhow::Result<(String, bool)> {
    if !from_stdin {
        return Ok((secret::new_password(), true));
    }
    let mut line = String::new();
    std::io::stdin().lock().read_line(&mut line).context("reading the password from standard input")?;
    let pw = line.trim_end_matches(['\r', '\n']).to_owned();
    validate_password(&pw)?;
    Ok((pw, false))
}

fn no_user(name: &str) -> impl FnOnce(StoreError) -> anyhow::Error + '_ {
    move |e| match e {
        StoreError::NotFound => anyhow!("no user named {name:?}"),
        other => other.into(),
    }
}

/// Appends an audit entry for the operator at the command line.
async fn audit(
    store: &Store,
    action: AuditAction,
    project: Option<i64>,
    subject: &str,
    detail: serde_json::Value,
) -> anyhow::Result<()> {
    store.record_audit(&crate::db::Actor::Operator, action, project, subject, &detail, system_ms()).await?;
    Ok(())
}

/// Runs a `cairn user` command.
pub async fn user(config: &Config, cmd: UserCommand) -> anyhow::Result<()> {
    let store = store(config).await?;
    match cmd {
        UserCommand::Add { name, role, password_stdin } => {
            validate_username(&name)?;
            let (pw, generated) = read_password(password_stdin)?;
            let hash = password::hash(pw.clone()).await?;
            let user = store.create_user(&name, &hash, role, system_ms()).await?;
            audit(
                &store,
                AuditAction::UserCreated,
                None,
                &format!("user {}", user.username),
                serde_json::json!({"role": user.role}),
            )
            .await?;
            println!("created user {} ({}), id {}", user.username, user.role, user.id);
            if generated {
                println!("password: {pw}\n(shown once; change it on the account page)");
            }
        }
        UserCommand::List => {
            println!("{:<6} {:<24} {:<10} status", "id", "username", "role");
            for u in store.list_users().await? {
                let status = if u.disabled { "disabled" } else { "active" };
                println!("{:<6} {:<24} {:<10} {status}", u.id, u.username, u.role.as_str());
            }
        }
        UserCommand::SetRole { name, role } => {
            let before = store.user_by_name(&name).await.map_err(no_user(&name))?.role;
            let u = store.set_role(&name, role).await.map_err(no_user(&name))?;
            let detail = serde_json::json!({"from": before, "to": u.role});
            audit(&store, AuditAction::RoleChanged, None, &format!("user {}", u.username), detail).await?;
            println!("{} is now {}", u.username, u.role);
        }
        UserCommand::SetPassword { name, password_stdin } => {
            let u = store.user_by_name(&name).await.map_err(no_user(&name))?;
            let (pw, generated) = read_password(password_stdin)?;
            let hash = password::hash(pw.clone()).await?;
            store.set_password_hash(u.id, &hash, None).await?;
            audit(&store, AuditAction::PasswordSet, None, &format!("user {}", u.username), serde_json::json!({}))
                .await?;
            println!("password of {} changed; their sessions were ended", u.username);
            if generated {
                println!("password: {pw}");
            }
        }
        UserCommand::Disable { name } => {
            let u = store.disable_user(&name).await.map_err(no_user(&name))?;
            audit(&store, AuditAction::UserDisabled, None, &format!("user {}", u.username), serde_json::json!({}))
                .await?;
            println!("{} is disabled; their sessions were ended", u.username);
        }
    }
    Ok(())
}

/// Runs a `cairn token` command.
pub async fn token(config: &Config, cmd: TokenCommand) -> anyhow::Result<()> {
    let store = store(config).await?;
    let TokenCommand::Create { name, label } = cmd;
    let u = store.user_by_name(&name).await.map_err(no_user(&name))?;
    let token = secret::new_api_token();
    let meta = store
        .create_token(u.id, &secret::storage_hash(&token), crate::domain::text::TOKEN_LABEL.check(&label)?, system_ms())
        .await?;
    eprintln!("token {} for {} ({}); shown once, store it now:", meta.id, u.username, u.role);
    println!("{token}");
    Ok(())
}

/// A project by name, or by id when the argument is a number that names no project.
pub async fn find_project(store: &Store, key: &str) -> anyhow::Result<Project> {
    match store.project_by_name(key).await {
        Ok(p) => return Ok(p),
        Err(StoreError::NotFound) => {}
        Err(e) => return Err(e.into()),
    }
    if let Ok(id) = key.parse::<i64>()
        && let Ok(p) = store.project(id).await
    {
        return Ok(p);
    }
    Err(anyhow!("no project named {key:?}"))
}

/// Runs a `cairn project` command.
pub async fn project(config: &Config, cmd: ProjectCommand) -> anyhow::Result<()> {
    let store = store(config).await?;
    match cmd {
        ProjectCommand::Create { name, task_type } => {
            validate_project_name(&name)?;
            let p = store.create_project(name.trim(), task_type, None, system_ms()).await?;
            let detail = serde_json::json!({"task_type": p.task_type});
            audit(&store, AuditAction::ProjectCreated, Some(p.id), &format!("project {}", p.name), detail).await?;
            println!("created project {} ({}), id {}", p.name, p.task_type, p.id);
        }
        ProjectCommand::AddMember { project, user } => {
            let p = find_project(&store, &project).await?;
            let u = store.user_by_name(&user).await.map_err(no_user(&user))?;
            if store.add_member(p.id, u.id, system_ms()).await? {
                let detail = serde_json::json!({"user_id": u.id});
                audit(&store, AuditAction::MemberAdded, Some(p.id), &format!("user {}", u.username), detail).await?;
                println!("added {} to {}", u.username, p.name);
            } else {
                println!("{} was already a member of {}", u.username, p.name);
            }
        }
        ProjectCommand::List => {
            println!("{:<6} {:<12} name", "id", "task type");
            for p in store.list_projects().await? {
                println!("{:<6} {:<12} {}", p.id, p.task_type.as_str(), p.name);
            }
        }
    }
    Ok(())
}
