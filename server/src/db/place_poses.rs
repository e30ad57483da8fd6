//! The place poses of a project's successes (`place_poses`, issue 11: where the object was set
//! down, against the batch), and the restating of a success call the place rule changed:
//! every detector row's `success`, the `cairn.success` row's confidence, judgement and reason.

use super::{BeginWrite, Store, StoreError, with_pool};

/// One stored place pose: (episode, batch, pose JSON, the signals' call JSON, whether the
/// stored pre-labels carry the place rule's failure).
pub type PlacePoseRow = (i64, i64, String, String, bool);

impl Store {
    /// Sets (or, with `pose` none, removes) an episode's place pose, with the signals' own
    /// call; the stored pre-labels carry that call (`far` false).
    pub async fn set_place_pose(
        &self,
        project_id: i64,
        batch_id: i64,
        episode_id: i64,
        pose: Option<(&str, &str)>,
    ) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            sqlx::query("delete from place_poses where episode_id = $1").bind(episode_id).execute(&mut *tx).await?;
            if let Some((pose, signals)) = pose {
                sqlx::query(
                    "insert into place_poses (episode_id, project_id, batch_id, pose, signals, far) \
                     values ($1, $2, $3, $4, $5, false)",
                )
                .bind(episode_id)
                .bind(project_id)
                .bind(batch_id)
                .bind(pose)
                .bind(signals)
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
        });
        Ok(())
    }

    /// Every place pose of a project, by episode.
    pub async fn project_place_poses(&self, project_id: i64) -> Result<Vec<PlacePoseRow>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(
                "select episode_id, batch_id, pose, signals, far from place_poses where project_id = $1 \
                 order by episode_id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        }))
    }

    /// Restates an episode's success call (the place rule changed it): every detector row's
    /// `success`, and the `cairn.success` row's confidence, judgement and `reason` (in its
    /// `extra`), here and in `prelabel_versions` under `version`; the episode's lowest
    /// confidence and the place pose's `far` follow, in one transaction.
    pub async fn restate_success(
        &self,
        episode_id: i64,
        version: i64,
        call: (bool, f64, bool, &str),
        far: bool,
    ) -> Result<(), StoreError> {
        let (success, confidence, judges, reason) = call;
        let sources = "source in ('cairn.contact', 'cairn.phases', 'cairn.success')";
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            sqlx::query(&format!("update prelabels set success = $2 where episode_id = $1 and {sources}"))
                .bind(episode_id)
                .bind(success)
                .execute(&mut *tx)
                .await?;
            sqlx::query(&format!(
                "update prelabel_versions set success = $2 where episode_id = $1 and version = $3 and {sources}"
            ))
            .bind(episode_id)
            .bind(success)
            .bind(version)
            .execute(&mut *tx)
            .await?;
            let extra: Option<String> =
                sqlx::query_scalar("select extra from prelabels where episode_id = $1 and source = 'cairn.success'")
                    .bind(episode_id)
                    .fetch_optional(&mut *tx)
                    .await?;
            let mut x: serde_json::Value = extra.and_then(|e| serde_json::from_str(&e).ok()).unwrap_or_default();
            x["reason"] = serde_json::Value::from(reason);
            let extra = x.to_string();
            sqlx::query(
                "update prelabels set confidence = $2, judges_success = $3, extra = $4 \
                 where episode_id = $1 and source = 'cairn.success'",
            )
            .bind(episode_id)
            .bind(confidence)
            .bind(judges)
            .bind(&extra)
            .execute(&mut *tx)
            .await?;
            sqlx::query(
                "update prelabel_versions set confidence = $2, judges_success = $3, extra = $4 \
                 where episode_id = $1 and version = $5 and source = 'cairn.success'",
            )
            .bind(episode_id)
            .bind(confidence)
            .bind(judges)
            .bind(&extra)
            .bind(version)
            .execute(&mut *tx)
            .await?;
            sqlx::query(super::prelabels::CONFIDENCE_SQL).bind(episode_id).execute(&mut *tx).await?;
            sqlx::query("update place_poses set far = $2 where episode_id = $1")
                .bind(episode_id)
                .bind(far)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
        });
        Ok(())
    }
}
