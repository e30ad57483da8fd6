//! Send-back: a reviewer returns an annotation to its annotator with a comment, in one
//! transaction: the annotation is withdrawn, the assignment is in progress again with the record
//! as its draft, and the open reconciliation item closes (a new one opens after the
//! resubmission if the two still disagree).

use super::{BeginWrite, Store, StoreError, with_pool};
use serde::Serialize;
use utoipa::ToSchema;

/// A send-back an annotator has still to answer.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, ToSchema, sqlx::FromRow)]
pub struct SendBack {
    /// The assignment returned.
    pub assignment_id: i64,
    /// What the reviewer asks.
    pub comment: String,
    /// The reviewer's login name.
    pub reviewer: Option<String>,
    /// When, unix ms.
    pub created_ms: i64,
}

impl Store {
    /// Returns `annotator`'s annotation of `episode_id` to them and closes the open item
    /// `item_id`. `Conflict` when the item is no longer open or the annotation is not there.
    pub async fn send_back(
        &self,
        item_id: i64,
        episode_id: i64,
        annotator: i64,
        reviewer: i64,
        comment: &str,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let found: Option<(i64, String)> =
                sqlx::query_as("select assignment_id, record from annotations where episode_id = $1 and user_id = $2")
                    .bind(episode_id)
                    .bind(annotator)
                    .fetch_optional(&mut *tx)
                    .await?;
            let Some((assignment_id, record)) = found else {
                return Err(StoreError::Conflict("that annotation is no longer submitted".into()));
            };
            let closed = sqlx::query("delete from reconciliations where id = $1 and status = 'open'")
                .bind(item_id)
                .execute(&mut *tx)
                .await?
                .rows_affected();
            if closed != 1 {
                return Err(StoreError::Conflict("the item is no longer open".into()));
            }
            // The record comes back as the page's draft: its marks and its form.
            let record: serde_json::Value =
                serde_json::from_str(&record).map_err(|e| StoreError::Corrupt(e.to_string()))?;
            let draft = serde_json::json!({"segments": record["segments"], "events": record["events"], "form": record});
            sqlx::query("delete from annotations where assignment_id = $1")
                .bind(assignment_id)
                .execute(&mut *tx)
                .await?;
            sqlx::query(
                "update assignments set status = 'in_progress', submitted_ms = null, draft = $2, draft_ms = $3, \
                 updated_ms = $3 where id = $1",
            )
            .bind(assignment_id)
            .bind(draft.to_string())
            .bind(now_ms)
            .execute(&mut *tx)
            .await?;
            sqlx::query(
                "insert into send_backs (assignment_id, project_id, episode_id, reviewer_id, comment, created_ms) \
                 select id, project_id, episode_id, $2, $3, $4 from assignments where id = $1",
            )
            .bind(assignment_id)
            .bind(reviewer)
            .bind(comment)
            .bind(now_ms)
            .execute(&mut *tx)
            .await?;
            tx.commit().await?;
        });
        Ok(())
    }

    /// The send-back assignment `assignment_id` has still to answer, if any (it is in progress
    /// again and was sent back): the newest.
    pub async fn open_send_back(&self, assignment_id: i64) -> Result<Option<SendBack>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select s.assignment_id, s.comment, u.username as reviewer, s.created_ms from send_backs s \
                 join assignments a on a.id = s.assignment_id left join users u on u.id = s.reviewer_id \
                 where s.assignment_id = $1 and a.status = 'in_progress' order by s.id desc limit 1",
            )
            .bind(assignment_id)
            .fetch_optional(pool)
            .await?
        }))
    }

    /// The send-backs a user has still to answer in a project (their returned assignments in
    /// progress), newest first.
    pub async fn open_send_backs(&self, user_id: i64, project_id: i64) -> Result<Vec<SendBack>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select s.assignment_id, s.comment, u.username as reviewer, s.created_ms from send_backs s \
                 join assignments a on a.id = s.assignment_id left join users u on u.id = s.reviewer_id \
                 where a.user_id = $1 and a.project_id = $2 and a.status = 'in_progress' order by s.id desc",
            )
            .bind(user_id)
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }
}
