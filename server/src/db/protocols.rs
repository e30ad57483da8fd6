//! Versioned protocols and their edge-case notes.

use super::{BeginWrite, Store, StoreError, with_pool};
use crate::domain::TaskType;
use crate::domain::protocol_spec::Protocol;
use serde::Serialize;
use utoipa::ToSchema;

/// A protocol version's metadata.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema, sqlx::FromRow)]
pub struct ProtocolVersion {
    /// Version number, from 1.
    pub version: i64,
    /// Who saved it (none for the defaults).
    pub created_by: Option<i64>,
    /// When, unix ms.
    pub created_ms: i64,
}

/// An edge-case note on a protocol version.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema, sqlx::FromRow)]
pub struct ProtocolNote {
    pub id: i64,
    /// The version it amends.
    pub version: i64,
    /// The note.
    pub text: String,
    /// Who wrote it.
    pub created_by: Option<i64>,
    /// When, unix ms.
    pub created_ms: i64,
}

/// A project's current protocol with its version number.
#[derive(Clone, Debug, PartialEq)]
pub struct CurrentProtocol {
    /// Version number, from 1.
    pub version: i64,
    /// The protocol.
    pub protocol: Protocol,
}

fn parse(body: &str) -> Result<Protocol, StoreError> {
    serde_json::from_str(body).map_err(|e| StoreError::Corrupt(format!("protocol: {e}")))
}

impl Store {
    /// The project's current protocol and its version; version 1 (the task type's defaults)
    /// is created on first use.
    pub async fn current_protocol(
        &self,
        project_id: i64,
        task: TaskType,
        now_ms: i64,
    ) -> Result<CurrentProtocol, StoreError> {
        let select = "select version, body from protocols where project_id = $1 order by version desc limit 1";
        let found: Option<(i64, String)> =
            with_pool!(self, |pool| sqlx::query_as(select).bind(project_id).fetch_optional(pool).await?);
        if let Some((v, body)) = found {
            return Ok(CurrentProtocol { version: v, protocol: parse(&body)? });
        }
        let body = serde_json::to_string(&Protocol::for_task(task)).map_err(|e| StoreError::Other(e.into()))?;
        with_pool!(self, |pool| {
            sqlx::query(
                "insert into protocols (project_id, version, body, created_ms) values ($1, 1, $2, $3) \
                 on conflict (project_id, version) do nothing",
            )
            .bind(project_id)
            .bind(&body)
            .bind(now_ms)
            .execute(pool)
            .await?;
        });
        let (v, body): (i64, String) =
            with_pool!(self, |pool| sqlx::query_as(select).bind(project_id).fetch_one(pool).await?);
        Ok(CurrentProtocol { version: v, protocol: parse(&body)? })
    }

    /// Saves a new version (the previous one plus one); returns its number.
    pub async fn save_protocol(
        &self,
        project_id: i64,
        task: TaskType,
        p: &Protocol,
        by: i64,
        now_ms: i64,
    ) -> Result<i64, StoreError> {
        self.current_protocol(project_id, task, now_ms).await?;
        let body = serde_json::to_string(p).map_err(|e| StoreError::Other(e.into()))?;
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let v: i64 =
                sqlx::query_scalar("select coalesce(max(version), 0) + 1 from protocols where project_id = $1")
                    .bind(project_id)
                    .fetch_one(&mut *tx)
                    .await?;
            sqlx::query(
                "insert into protocols (project_id, version, body, created_by, created_ms) values ($1, $2, $3, $4, $5)",
            )
            .bind(project_id)
            .bind(v)
            .bind(&body)
            .bind(by)
            .bind(now_ms)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
            Ok(v)
        })
    }

    /// Every version of a project's protocol, newest first.
    pub async fn protocol_versions(&self, project_id: i64) -> Result<Vec<ProtocolVersion>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select version, created_by, created_ms from protocols where project_id = $1 order by version desc",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// Attaches an edge-case note to a version.
    pub async fn add_protocol_note(
        &self,
        project_id: i64,
        version: i64,
        text: &str,
        by: i64,
        now_ms: i64,
    ) -> Result<ProtocolNote, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "insert into protocol_notes (project_id, version, text, created_by, created_ms) values ($1, $2, $3, $4, $5) \
                 returning id, version, text, created_by, created_ms",
            )
            .bind(project_id)
            .bind(version)
            .bind(text)
            .bind(by)
            .bind(now_ms)
            .fetch_one(pool)
            .await?
        }))
    }

    /// A project's protocol notes, newest first.
    pub async fn protocol_notes(&self, project_id: i64) -> Result<Vec<ProtocolNote>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as("select id, version, text, created_by, created_ms from protocol_notes where project_id = $1 order by id desc")
                .bind(project_id)
                .fetch_all(pool)
                .await?
        }))
    }
}
