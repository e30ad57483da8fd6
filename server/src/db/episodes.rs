//! Batches, episodes, cameras, streams.

use super::{BeginWrite, Store, StoreError, with_pool};
use crate::domain::{Batch, Camera, EpisodeDetail, EpisodeSummary, Stream};
use crate::ingest::manifest::Manifest;

/// What the ingest pipeline inserts for one episode.
pub struct NewEpisode<'a> {
    pub project_id: i64,
    /// Batch name (created when new).
    pub batch: &'a str,
    /// The content identity (`crate::ingest::identity::content_id`).
    pub content_hash: &'a str,
    /// Media folder (`crate::ingest::identity::media_key`).
    pub media_key: &'a str,
    /// Source file name.
    pub source_name: &'a str,
    /// Source size.
    pub source_bytes: i64,
    /// Who ingested it.
    pub created_by: Option<i64>,
    /// What the parser found.
    pub manifest: &'a Manifest,
    /// Now, unix ms.
    pub now_ms: i64,
}

/// An episode's row. Decoded from a row (`sqlx`) or, in the order of [`SUMMARY_COLUMNS`], from
/// an element of an aggregated read (`serde`: a struct reads from a JSON array).
#[derive(sqlx::FromRow, serde::Deserialize)]
struct SummaryRow {
    id: i64,
    project_id: i64,
    batch_id: i64,
    batch: String,
    source_name: String,
    source_bytes: i64,
    content_hash: String,
    format: String,
    task: Option<String>,
    robot: Option<String>,
    operator: Option<String>,
    start_ns: i64,
    duration_ns: i64,
    reference_camera: String,
    frame_count: i64,
    created_ms: i64,
    media_key: String,
    details: String,
}

impl From<SummaryRow> for EpisodeSummary {
    // By value: an export reads batches of thousands of rows, and each text is moved, not copied.
    fn from(r: SummaryRow) -> Self {
        EpisodeSummary {
            id: r.id,
            project_id: r.project_id,
            batch_id: r.batch_id,
            batch: r.batch,
            source_name: r.source_name,
            source_bytes: r.source_bytes,
            content_hash: r.content_hash,
            format: r.format,
            task: r.task,
            robot: r.robot,
            operator: r.operator,
            start_ns: r.start_ns,
            duration_ns: r.duration_ns,
            reference_camera: r.reference_camera,
            frame_count: r.frame_count,
            created_ms: r.created_ms,
        }
    }
}

const SUMMARY_COLUMNS: &str = "e.id, e.project_id, e.batch_id, b.name as batch, e.source_name, e.source_bytes, \
     e.content_hash, e.format, e.task, e.robot, e.operator, e.start_ns, e.duration_ns, e.reference_camera, \
     e.frame_count, e.created_ms, e.media_key, e.details";

fn json<T: serde::Serialize>(v: &T) -> Result<String, StoreError> {
    serde_json::to_string(v).map_err(|e| StoreError::Other(e.into()))
}

fn parse<T: serde::de::DeserializeOwned>(s: &str, what: &str) -> Result<T, StoreError> {
    serde_json::from_str(s).map_err(|e| StoreError::Corrupt(format!("{what}: {e}")))
}

/// Where an episode's media is, for `cairn fsck`.
#[derive(Clone, Debug, sqlx::FromRow)]
pub struct MediaRef {
    pub id: i64,
    pub source_name: String,
    pub media_key: String,
    /// The project's name.
    pub project: String,
}

/// One page of a project's episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeList {
    /// The episodes of the page, by id.
    pub episodes: Vec<EpisodeSummary>,
    /// How many match the filter in all.
    pub total: i64,
}

impl Store {
    /// Inserts an episode with its cameras and streams (and its batch, when new) in one
    /// transaction. `Conflict` when the project already has this content.
    pub async fn insert_episode(&self, e: &NewEpisode<'_>) -> Result<i64, StoreError> {
        let m = e.manifest;
        let reference = &m.cameras[m.reference_camera];
        let details = json(&serde_json::json!({ "attrs": m.attrs }))?;
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            sqlx::query("insert into batches (project_id, name, created_ms) values ($1, $2, $3) on conflict (project_id, name) do nothing")
                .bind(e.project_id)
                .bind(e.batch)
                .bind(e.now_ms)
                .execute(&mut *tx)
                .await?;
            let batch_id: i64 = sqlx::query_scalar("select id from batches where project_id = $1 and name = $2")
                .bind(e.project_id)
                .bind(e.batch)
                .fetch_one(&mut *tx)
                .await?;
            let id: i64 = sqlx::query_scalar(
                "insert into episodes (project_id, batch_id, content_hash, media_key, source_name, source_bytes, format, \
                 task, robot, operator, start_ns, duration_ns, reference_camera, frame_count, details, created_by, created_ms) \
                 values ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17) returning id",
            )
            .bind(e.project_id)
            .bind(batch_id)
            .bind(e.content_hash)
            .bind(e.media_key)
            .bind(e.source_name)
            .bind(e.source_bytes)
            .bind(&m.format)
            .bind(&m.task)
            .bind(&m.robot)
            .bind(&m.operator)
            .bind(m.start_ns)
            .bind(m.duration_ns)
            .bind(&reference.name)
            .bind(i64::try_from(reference.frame_count).unwrap_or(i64::MAX))
            .bind(&details)
            .bind(e.created_by)
            .bind(e.now_ms)
            .fetch_one(&mut *tx)
            .await?;
            for (i, c) in m.cameras.iter().enumerate() {
                sqlx::query(
                    "insert into episode_cameras (episode_id, idx, name, frame_count, width, height, fps, source, color_order, timing) \
                     values ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10)",
                )
                .bind(id)
                .bind(i64::try_from(i).unwrap_or(0))
                .bind(&c.name)
                .bind(i64::try_from(c.frame_count).unwrap_or(0))
                .bind(i64::from(c.width))
                .bind(i64::from(c.height))
                .bind(c.timing.rate_hz)
                .bind(&c.source)
                .bind(&c.color_order)
                .bind(json(&c.timing)?)
                .execute(&mut *tx)
                .await?;
            }
            for (i, s) in m.streams.iter().enumerate() {
                sqlx::query(
                    "insert into episode_streams (episode_id, idx, name, kind, channel_names, sample_count, rate_hz, value_type, \
                     lower_limits, upper_limits, timing) values ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11)",
                )
                .bind(id)
                .bind(i64::try_from(i).unwrap_or(0))
                .bind(&s.name)
                .bind(&s.kind)
                .bind(json(&s.channel_names)?)
                .bind(i64::try_from(s.sample_count).unwrap_or(0))
                .bind(s.timing.rate_hz)
                .bind(&s.value_type)
                .bind(s.lower.as_ref().map(json).transpose()?)
                .bind(s.upper.as_ref().map(json).transpose()?)
                .bind(json(&s.timing)?)
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
            Ok(id)
        })
    }

    /// The episode of `project_id` with this content identity, if any.
    pub async fn episode_by_hash(&self, project_id: i64, hash: &str) -> Result<Option<i64>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar("select id from episodes where project_id = $1 and content_hash = $2")
                .bind(project_id)
                .bind(hash)
                .fetch_optional(pool)
                .await?
        }))
    }

    /// A project's episodes, newest batch order then id, optionally of one batch.
    pub async fn list_episodes(
        &self,
        project_id: i64,
        batch: Option<&str>,
        limit: i64,
        offset: i64,
    ) -> Result<EpisodeList, StoreError> {
        let filter = if batch.is_some() { "and b.name = $2" } else { "and $2 = $2" };
        let sql = format!(
            "select {SUMMARY_COLUMNS} from episodes e join batches b on b.id = e.batch_id \
             where e.project_id = $1 {filter} order by e.id limit $3 offset $4"
        );
        let count_sql = format!(
            "select count(*) from episodes e join batches b on b.id = e.batch_id where e.project_id = $1 {filter}"
        );
        let b = batch.unwrap_or("");
        let (rows, total): (Vec<SummaryRow>, i64) = with_pool!(self, |pool| {
            let rows = sqlx::query_as(&sql).bind(project_id).bind(b).bind(limit).bind(offset).fetch_all(pool).await?;
            let total = sqlx::query_scalar(&count_sql).bind(project_id).bind(b).fetch_one(pool).await?;
            (rows, total)
        });
        Ok(EpisodeList { episodes: rows.into_iter().map(Into::into).collect(), total })
    }

    /// The operator of each of a project's episodes that names one (the failure-cause figures
    /// per operator).
    pub async fn episode_operators(&self, project_id: i64) -> Result<Vec<(i64, String)>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as("select id, operator from episodes where project_id = $1 and operator is not null")
                .bind(project_id)
                .fetch_all(pool)
                .await?
        }))
    }

    /// The operator of each of a batch's episodes that names one (a batch's failure causes
    /// per operator, `workflow/summaries.rs`).
    pub async fn batch_operators(&self, batch_id: i64) -> Result<Vec<(i64, String)>, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as("select id, operator from episodes where batch_id = $1 and operator is not null")
                .bind(batch_id)
                .fetch_all(pool)
                .await?
        }))
    }

    /// A project's batches with their episode counts.
    pub async fn batches(&self, project_id: i64) -> Result<Vec<Batch>, StoreError> {
        let rows: Vec<(i64, i64, String, i64, i64)> = with_pool!(self, |pool| {
            sqlx::query_as(
                "select b.id, b.project_id, b.name, b.created_ms, count(e.id) from batches b \
                 left join episodes e on e.batch_id = b.id where b.project_id = $1 \
                 group by b.id, b.project_id, b.name, b.created_ms order by b.name",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        });
        Ok(rows
            .into_iter()
            .map(|(id, project_id, name, created_ms, episode_count)| Batch {
                id,
                project_id,
                name,
                created_ms,
                episode_count,
            })
            .collect())
    }

    /// One episode with its cameras and streams.
    pub async fn episode(&self, id: i64) -> Result<EpisodeDetail, StoreError> {
        self.details("e.id = $1", id, true).await?.pop().ok_or(StoreError::NotFound)
    }

    /// Every episode of a batch with its cameras and streams, in id order: three queries for
    /// the whole batch (exports read batches this way).
    pub async fn batch_episodes(&self, batch_id: i64) -> Result<Vec<EpisodeDetail>, StoreError> {
        self.details("e.batch_id = $1", batch_id, true).await
    }

    /// A batch's episodes, in id order, without their cameras, streams and attributes (left empty): for
    /// an export that reads no media (JSONL), one read instead of three.
    pub async fn batch_episodes_without_media(&self, batch_id: i64) -> Result<Vec<EpisodeDetail>, StoreError> {
        self.details("e.batch_id = $1", batch_id, false).await
    }

    /// The episode rows matching `filter` (on `e`, one bind parameter) in id order, read as one
    /// aggregated row (`db/aggregated.rs`): an export reads batches of thousands of episodes.
    /// Without `details` the `details` document is left empty (read, escaped into the aggregate
    /// and decoded only to be dropped by a label-only export).
    async fn summary_rows(&self, filter: &str, key: i64, details: bool) -> Result<Vec<SummaryRow>, StoreError> {
        let element = self.json_row(
            &[
                "e.id",
                "e.project_id",
                "e.batch_id",
                "b.name",
                "e.source_name",
                "e.source_bytes",
                "e.content_hash",
                "e.format",
                "e.task",
                "e.robot",
                "e.operator",
                "e.start_ns",
                "e.duration_ns",
                "e.reference_camera",
                "e.frame_count",
                "e.created_ms",
                "e.media_key",
                if details { "e.details" } else { "''" },
            ],
            None,
        );
        let from = format!("from episodes e join batches b on b.id = e.batch_id where {filter}");
        let mut rows: Vec<SummaryRow> = self.aggregated(&element, &from, key, "episodes").await?;
        rows.sort_unstable_by_key(|r| r.id);
        Ok(rows)
    }

    /// Episodes matching `filter` (on `e`, one bind parameter), with their cameras and streams
    /// when `media`.
    async fn details(&self, filter: &str, key: i64, media: bool) -> Result<Vec<EpisodeDetail>, StoreError> {
        let rows = self.summary_rows(filter, key, media).await?;
        type CamRow = (i64, i64, String, i64, i64, i64, f64, String, String, String, i64);
        type StreamRow =
            (i64, i64, String, String, String, i64, f64, String, Option<String>, Option<String>, String, i64);
        let cam_sql = format!(
            "select c.episode_id, c.idx, c.name, c.frame_count, c.width, c.height, c.fps, c.source, c.color_order, c.timing, \
             c.clock_offset_ns \
             from episode_cameras c join episodes e on e.id = c.episode_id where {filter} order by c.episode_id, c.idx"
        );
        let stream_sql = format!(
            "select s.episode_id, s.idx, s.name, s.kind, s.channel_names, s.sample_count, s.rate_hz, s.value_type, \
             s.lower_limits, s.upper_limits, s.timing, s.clock_offset_ns from episode_streams s join episodes e on e.id = s.episode_id \
             where {filter} order by s.episode_id, s.idx"
        );
        let (cams, streams): (Vec<CamRow>, Vec<StreamRow>) = with_pool!(self, |pool| {
            if !media {
                (Vec::new(), Vec::new())
            } else {
                let cams = sqlx::query_as(&cam_sql).bind(key).fetch_all(pool).await?;
                let streams = sqlx::query_as(&stream_sql).bind(key).fetch_all(pool).await?;
                (cams, streams)
            }
        });
        let mut cameras: std::collections::HashMap<i64, Vec<Camera>> = Default::default();
        for (episode, index, name, frame_count, width, height, fps, source, color_order, timing, clock_offset_ns) in
            cams
        {
            cameras.entry(episode).or_default().push(Camera {
                index,
                name,
                frame_count,
                width,
                height,
                fps,
                source,
                color_order,
                timing: parse(&timing, "camera timing")?,
                clock_offset_ns,
            });
        }
        let mut by_episode: std::collections::HashMap<i64, Vec<Stream>> = Default::default();
        for (
            episode,
            index,
            name,
            kind,
            channels,
            sample_count,
            rate_hz,
            value_type,
            lower,
            upper,
            timing,
            clock_offset_ns,
        ) in streams
        {
            by_episode.entry(episode).or_default().push(Stream {
                index,
                name,
                kind,
                channel_names: parse(&channels, "channel names")?,
                rate_hz,
                sample_count,
                value_type,
                lower: lower.map(|l| parse(&l, "lower limits")).transpose()?,
                upper: upper.map(|u| parse(&u, "upper limits")).transpose()?,
                timing: parse(&timing, "stream timing")?,
                clock_offset_ns,
            });
        }
        rows.into_iter()
            .map(|mut row| {
                // The attributes are read by the media formats only (a label-only export of
                // 50 000 episodes would parse 50 000 documents for nothing).
                let attrs = if media {
                    let details: serde_json::Value = parse(&row.details, "episode details")?;
                    details.get("attrs").cloned().unwrap_or_default()
                } else {
                    serde_json::Value::Null
                };
                let media_key = std::mem::take(&mut row.media_key);
                let episode: EpisodeSummary = row.into();
                Ok(EpisodeDetail {
                    cameras: cameras.remove(&episode.id).unwrap_or_default(),
                    streams: by_episode.remove(&episode.id).unwrap_or_default(),
                    episode,
                    attrs,
                    media_key,
                })
            })
            .collect()
    }

    /// The project an episode belongs to.
    pub async fn episode_project(&self, id: i64) -> Result<i64, StoreError> {
        Ok(with_pool!(self, |pool| sqlx::query_scalar("select project_id from episodes where id = $1")
            .bind(id)
            .fetch_one(pool)
            .await?))
    }

    /// Every media key in use (for sweeping orphaned media folders).
    /// Every episode's id, source file name and media folder, by id (for `cairn fsck`).
    pub async fn media_refs(&self) -> Result<Vec<MediaRef>, StoreError> {
        Ok(with_pool!(self, |pool| sqlx::query_as(
            "select e.id, e.source_name, e.media_key, p.name as project from episodes e \
             join projects p on p.id = e.project_id order by e.id"
        )
        .fetch_all(pool)
        .await?))
    }

    pub async fn media_keys(&self) -> Result<Vec<String>, StoreError> {
        Ok(with_pool!(self, |pool| sqlx::query_scalar("select distinct media_key from episodes")
            .fetch_all(pool)
            .await?))
    }
}
