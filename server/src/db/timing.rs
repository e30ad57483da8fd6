//! An episode's applied clock offsets (issue 11: a lead's choice that shifts a camera's or a
//! stream's stamps in the alignment) and the revision counter that tells every process's
//! episode cache that the timing changed; and the joint limits a project configures per robot
//! (`domain::robot_limits`), which the `joint_limit` check reads beside the file's own.

use super::{BeginWrite, Store, StoreError, with_pool};
use crate::domain::robot_limits::RobotLimits;

/// Which series of an episode an offset applies to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Series {
    Camera,
    Stream,
}

impl Series {
    /// The table holding the series' rows (a fixed name, never user text).
    fn table(self) -> &'static str {
        match self {
            Series::Camera => "episode_cameras",
            Series::Stream => "episode_streams",
        }
    }
}

impl Store {
    /// Sets the clock offset (ns) of `episode`'s camera or stream `name` and counts the
    /// change in the episode's `timing_rev`, in one transaction. Returns the offset it had
    /// before; `NotFound` when the episode has no such series.
    pub async fn set_clock_offset(
        &self,
        episode: i64,
        series: Series,
        name: &str,
        offset_ns: i64,
    ) -> Result<i64, StoreError> {
        let select = format!("select clock_offset_ns from {} where episode_id = $1 and name = $2", series.table());
        let update = format!("update {} set clock_offset_ns = $3 where episode_id = $1 and name = $2", series.table());
        Ok(with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let old: Option<i64> =
                sqlx::query_scalar(&select).bind(episode).bind(name).fetch_optional(&mut *tx).await?;
            let Some(old) = old else { return Err(StoreError::NotFound) };
            sqlx::query(&update).bind(episode).bind(name).bind(offset_ns).execute(&mut *tx).await?;
            sqlx::query("update episodes set timing_rev = timing_rev + 1 where id = $1")
                .bind(episode)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            old
        }))
    }

    /// How many times `episode`'s timing changed (0 as ingested); `NotFound` for no episode.
    pub async fn timing_rev(&self, episode: i64) -> Result<i64, StoreError> {
        let rev: Option<i64> =
            with_pool!(self, |pool| sqlx::query_scalar("select timing_rev from episodes where id = $1")
                .bind(episode)
                .fetch_optional(pool)
                .await?);
        rev.ok_or(StoreError::NotFound)
    }
}

impl Store {
    /// A project's configured joint limits per robot, by robot name.
    pub async fn robot_limits(&self, project: i64) -> Result<Vec<RobotLimits>, StoreError> {
        let rows: Vec<(String, String)> = with_pool!(self, |pool| sqlx::query_as(
            "select robot, joints from robot_limits where project_id = $1 order by robot"
        )
        .bind(project)
        .fetch_all(pool)
        .await?);
        rows.into_iter()
            .map(|(robot, joints)| {
                let joints = serde_json::from_str(&joints)
                    .map_err(|e| StoreError::Corrupt(format!("robot_limits.joints of {robot:?}: {e}")))?;
                Ok(RobotLimits { robot, joints })
            })
            .collect()
    }

    /// Replaces a project's whole set of robot limits (validated by the caller) in one
    /// transaction; returns the set it had before.
    pub async fn replace_robot_limits(
        &self,
        project: i64,
        robots: &[RobotLimits],
        by: Option<i64>,
        now_ms: i64,
    ) -> Result<Vec<RobotLimits>, StoreError> {
        let before = self.robot_limits(project).await?;
        let rows: Vec<(&str, String)> = robots
            .iter()
            .map(|r| Ok((r.robot.as_str(), serde_json::to_string(&r.joints)?)))
            .collect::<Result<_, serde_json::Error>>()
            .map_err(|e| StoreError::Other(e.into()))?;
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            sqlx::query("delete from robot_limits where project_id = $1").bind(project).execute(&mut *tx).await?;
            for (robot, joints) in &rows {
                sqlx::query(
                    "insert into robot_limits (project_id, robot, joints, updated_by, updated_ms) \
                     values ($1, $2, $3, $4, $5)",
                )
                .bind(project)
                .bind(robot)
                .bind(joints)
                .bind(by)
                .bind(now_ms)
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
        });
        Ok(before)
    }
}
