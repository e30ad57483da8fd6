//! The audit log: appended by `workflow/` and the CLI after each audited action, read newest
//! first by admins.

use super::{Json, Store, StoreError, with_pool};
use crate::domain::status::AuditAction;
use serde::Serialize;
use utoipa::ToSchema;

/// Who acted: a user, or the operator at the command line.
#[derive(Clone, Debug)]
pub enum Actor<'a> {
    /// A signed-in user or API token (id, name).
    User(i64, &'a str),
    /// `cairn` run on the server (no account).
    Operator,
}

/// One audit-log entry as stored.
#[derive(Clone, Debug, Serialize, ToSchema, sqlx::FromRow)]
pub struct AuditEntry {
    pub id: i64,
    /// When, unix ms.
    pub at_ms: i64,
    /// The acting user's id; null for the operator at the command line.
    pub actor_id: Option<i64>,
    /// The acting user's name, or `operator (cli)`.
    pub actor: String,
    pub action: AuditAction,
    pub project_id: Option<i64>,
    /// What was acted on, in words.
    pub subject: String,
    /// The particulars (new role, protocol version, export id, counts).
    #[schema(value_type = Object)]
    pub detail: Json<serde_json::Value>,
}

impl Store {
    /// Appends an entry.
    pub async fn record_audit(
        &self,
        actor: &Actor<'_>,
        action: AuditAction,
        project_id: Option<i64>,
        subject: &str,
        detail: &serde_json::Value,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        let (actor_id, name) = match actor {
            Actor::User(id, name) => (Some(*id), (*name).to_owned()),
            Actor::Operator => (None, "operator (cli)".to_owned()),
        };
        with_pool!(self, |pool| {
            sqlx::query(
                "insert into audit_log (at_ms, actor_id, actor, action, project_id, subject, detail) \
                 values ($1, $2, $3, $4, $5, $6, $7)",
            )
            .bind(now_ms)
            .bind(actor_id)
            .bind(&name)
            .bind(action.as_str())
            .bind(project_id)
            .bind(subject)
            .bind(detail.to_string())
            .execute(pool)
            .await?;
        });
        Ok(())
    }

    /// Up to `limit` entries older than entry `before` (all when `None`), newest first.
    pub async fn audit_entries(&self, limit: i64, before: Option<i64>) -> Result<Vec<AuditEntry>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select id, at_ms, actor_id, actor, action, project_id, subject, detail from audit_log \
                 where id < $1 order by id desc limit $2",
            )
            .bind(before.unwrap_or(i64::MAX))
            .bind(limit)
            .fetch_all(pool)
            .await?
        }))
    }
}
