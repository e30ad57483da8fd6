//! Bulk seeding for `cairn bench export`: a batch of media-less episodes, each with accepted
//! annotations by the given users, in one transaction (a project of 100 000 annotations in
//! seconds instead of the hours one request per row would take). Benchmarks only.

use super::{BeginWrite, Store, StoreError, with_pool};

impl Store {
    /// Inserts batch `batch` of `n` episodes of `frames` frames (no cameras or streams), each
    /// annotated by every user in `users` with `record(i)` (JSON) under protocol version 1, now.
    pub async fn seed_annotated_batch(
        &self,
        project_id: i64,
        batch: &str,
        n: usize,
        frames: i64,
        users: &[i64],
        record: impl Fn(usize) -> String,
    ) -> Result<(), StoreError> {
        let now_ms = crate::clock::system_ms();
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let batch_id: i64 = sqlx::query_scalar(
                "insert into batches (project_id, name, created_ms) values ($1, $2, $3) returning id",
            )
            .bind(project_id)
            .bind(batch)
            .bind(now_ms)
            .fetch_one(&mut *tx)
            .await?;
            for i in 0..n {
                let key = format!("{batch}-{i}");
                let episode: i64 = sqlx::query_scalar(
                    "insert into episodes (project_id, batch_id, content_hash, media_key, source_name, source_bytes, \
                     format, start_ns, duration_ns, reference_camera, frame_count, details, created_ms) \
                     values ($1, $2, $3, $3, $3, 1, 'synthetic', 0, $4, 'none', $5, '{}', $6) returning id",
                )
                .bind(project_id)
                .bind(batch_id)
                .bind(&key)
                .bind(frames * 33_333_333)
                .bind(frames)
                .bind(now_ms)
                .fetch_one(&mut *tx)
                .await?;
                // Media-less episodes have nothing to check or detect: recorded as done, so that
                // the running server's workers leave them alone and the figures measure the
                // export alone.
                sqlx::query(
                    "insert into episode_checks (episode_id, version, state, claimed_ms, finished_ms) \
                     values ($1, $2, 'done', $3, $3)",
                )
                .bind(episode)
                .bind(crate::domain::checks::CHECK_VERSION)
                .bind(now_ms)
                .execute(&mut *tx)
                .await?;
                sqlx::query(
                    "insert into episode_detections (episode_id, version, state, claimed_ms, finished_ms) \
                     values ($1, $2, 'done', $3, $3)",
                )
                .bind(episode)
                .bind(crate::domain::detect::DETECT_VERSION)
                .bind(now_ms)
                .execute(&mut *tx)
                .await?;
                let r = record(i);
                for (slot, user) in users.iter().enumerate() {
                    let assignment: i64 = sqlx::query_scalar(
                        "insert into assignments (project_id, episode_id, user_id, status, slot, created_ms, updated_ms, submitted_ms) \
                         values ($1, $2, $3, 'submitted', $4, $5, $5, $5) returning id",
                    )
                    .bind(project_id)
                    .bind(episode)
                    .bind(user)
                    .bind(i64::try_from(slot).unwrap_or(0))
                    .bind(now_ms)
                    .fetch_one(&mut *tx)
                    .await?;
                    sqlx::query(
                        "insert into annotations (assignment_id, episode_id, user_id, record, created_ms, protocol_version, batch_id) \
                         values ($1, $2, $3, $4, $5, 1, (select batch_id from episodes where id = $2))",
                    )
                    .bind(assignment)
                    .bind(episode)
                    .bind(user)
                    .bind(&r)
                    .bind(now_ms)
                    .execute(&mut *tx)
                    .await?;
                }
            }
            tx.commit().await?;
        });
        Ok(())
    }

    /// Records every episode of the project that has no check or detection run as done, so
    /// that the running server's workers leave media-less episodes stored another way alone
    /// (`cairn bench large`'s open batch). Benchmarks only.
    pub async fn seed_automation_done(&self, project_id: i64) -> Result<(), StoreError> {
        let now_ms = crate::clock::system_ms();
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            for (table, version) in [
                ("episode_checks", crate::domain::checks::CHECK_VERSION),
                ("episode_detections", crate::domain::detect::DETECT_VERSION),
            ] {
                sqlx::query(&format!(
                    "insert into {table} (episode_id, version, state, claimed_ms, finished_ms) \
                     select id, $2, 'done', $3, $3 from episodes where project_id = $1 \
                     and id not in (select episode_id from {table})"
                ))
                .bind(project_id)
                .bind(version)
                .bind(now_ms)
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
        });
        Ok(())
    }
}
