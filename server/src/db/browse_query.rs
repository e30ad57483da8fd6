//! The episode browser's list as SQL: every filter of [`Filter`], every sort of
//! [`crate::domain::browse::SORT_KEYS`] and the paging run in the database, which returns one
//! page of episode ids and the count of matches; the page's facts are then read for those ids
//! alone (`workflow/browse.rs`). Each derived fact is the SQL form of its rule in
//! `domain/browse.rs` (the state, the outcome, the causes); `tests/browse_sql.rs` checks the
//! two against each other on random projects, on both databases.

use super::{Backend, Store, StoreError, with_pool};
use crate::domain::browse::{EpisodeState, Filter};

/// What the filter form offers: batches with episodes (id, name), failure causes, annotators
/// and check codes met in the project, and how many episodes it has.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BrowseOptions {
    pub batches: Vec<(i64, String)>,
    pub causes: Vec<String>,
    pub annotators: Vec<String>,
    pub checks: Vec<String>,
    pub episodes: i64,
}

/// The SQL of one backend's JSON reads, over a column holding a record's JSON text.
struct Dialect {
    postgres: bool,
}

impl Dialect {
    /// 1 / 0 for the record's `success` when it is a JSON boolean, else NULL.
    fn success(&self, col: &str) -> String {
        if self.postgres {
            format!(
                "(case json_typeof(({col})::json -> 'success') when 'boolean' then (case (({col})::json ->> 'success') when 'true' then 1 else 0 end) end)"
            )
        } else {
            format!("(case json_type({col}, '$.success') when 'true' then 1 when 'false' then 0 end)")
        }
    }

    /// The record's `failure_cause` when it is a JSON string, else NULL.
    fn cause(&self, col: &str) -> String {
        if self.postgres {
            format!(
                "(case json_typeof(({col})::json -> 'failure_cause') when 'string' then (({col})::json ->> 'failure_cause') end)"
            )
        } else {
            format!(
                "(case json_type({col}, '$.failure_cause') when 'text' then json_extract({col}, '$.failure_cause') end)"
            )
        }
    }

    /// Whether `needle` (lower case already) occurs in `hay` lowered.
    fn contains(&self, hay: &str, needle: &str) -> String {
        if self.postgres {
            format!("strpos(lower({hay}), {needle}) > 0")
        } else {
            format!("instr(lower({hay}), {needle}) > 0")
        }
    }

    /// A text column in byte order (Rust's `String` order), whatever the database's collation.
    fn bytes(&self, col: &str) -> String {
        if self.postgres { format!("{col} collate \"C\"") } else { col.to_owned() }
    }
}

const EXPORTED: &str = "exists (select 1 from export_episodes x where x.episode_id = e.id)";
const ITEM: &str = "(select r.status from reconciliations r where r.episode_id = e.id)";
const IN_PROGRESS: &str = "exists (select 1 from assignments a where a.episode_id = e.id and a.status = 'in_progress')";
const ANNOTATIONS: &str = "(select count(*) from annotations n where n.episode_id = e.id)";
const AUTO_ACCEPTED: &str =
    "exists (select 1 from episode_routes t where t.episode_id = e.id and t.route = 'auto_accepted')";
const CONFIDENCE: &str =
    "coalesce((select max(q.confidence) from prelabels q where q.episode_id = e.id and q.judges_success), -1.0)";

/// The state as [`crate::domain::browse::EpisodeFacts::state`] decides it, as its index in
/// [`EpisodeState::ALL`].
fn state_sql() -> String {
    format!(
        "(case when {EXPORTED} then 4 when {ITEM} = 'resolved' then 3 when {IN_PROGRESS} then 1 \
         when {ANNOTATIONS} > 0 or {AUTO_ACCEPTED} then 2 else 0 end)"
    )
}

fn state_index(s: EpisodeState) -> usize {
    EpisodeState::ALL.iter().position(|x| *x == s).unwrap_or(0)
}

/// Adds a text parameter; its placeholder (`$1` is the project).
fn param(binds: &mut Vec<String>, v: String) -> String {
    binds.push(v);
    format!("${}", binds.len() + 1)
}

/// A `where` clause over `episodes e join batches b` and its text parameters (from `$2`).
fn conditions(d: &Dialect, f: &Filter) -> (String, Vec<String>) {
    let mut sql = vec!["e.project_id = $1".to_owned()];
    let mut binds: Vec<String> = Vec::new();
    if let Some(b) = &f.batch {
        sql.push(format!("b.name = {}", param(&mut binds, b.clone())));
    }
    if let Some(s) = f.state {
        sql.push(format!("{} = {}", state_sql(), state_index(s)));
    }
    if let Some(o) = f.outcome {
        // The reconciled record's call, else the one every annotation makes.
        let any = d.success("n.record");
        let annotators = format!(
            "(select case when min({any}) = max({any}) then min({any}) end from annotations n where n.episode_id = e.id)"
        );
        let decided =
            format!("(select {} from reconciliations r where r.episode_id = e.id)", d.success("r.final_record"));
        sql.push(format!("coalesce({decided}, {annotators}) = {}", i32::from(o)));
    }
    if let Some(c) = &f.cause {
        let p = param(&mut binds, c.clone());
        sql.push(format!(
            "(exists (select 1 from annotations n where n.episode_id = e.id and {} = {p}) \
             or exists (select 1 from reconciliations r where r.episode_id = e.id and {} = {p}))",
            d.cause("n.record"),
            d.cause("r.final_record")
        ));
    }
    let skipped = "exists (select 1 from episode_skips s where s.episode_id = e.id and s.returned_ms is null)";
    let excluded = "exists (select 1 from episode_exclusions x where x.episode_id = e.id)";
    match f.flag.as_deref() {
        None => {}
        Some("skipped") => sql.push(skipped.to_owned()),
        Some("excluded") => sql.push(excluded.to_owned()),
        Some(_) => sql.push(format!("({skipped} or {excluded})")),
    }
    if let Some(a) = &f.annotator {
        sql.push(format!(
            "exists (select 1 from assignments a join users u on u.id = a.user_id where a.episode_id = e.id and u.username = {})",
            param(&mut binds, a.clone())
        ));
    }
    match f.disagreement.as_deref() {
        None => {}
        Some("open") => sql.push(format!("{ITEM} = 'open'")),
        Some("resolved") => sql.push(format!("{ITEM} = 'resolved'")),
        Some(_) => sql.push("exists (select 1 from reconciliations r where r.episode_id = e.id)".to_owned()),
    }
    if let Some(t) = &f.text {
        let p = param(&mut binds, t.to_lowercase());
        sql.push(format!("({} or {})", d.contains("e.source_name", &p), d.contains("coalesce(e.task, '')", &p)));
    }
    match f.check.as_deref() {
        None => {}
        Some("any") => sql.push("exists (select 1 from episode_flags g where g.episode_id = e.id)".to_owned()),
        Some(code) => sql.push(format!(
            "exists (select 1 from episode_flags g where g.episode_id = e.id and g.code = {})",
            param(&mut binds, code.to_owned())
        )),
    }
    (sql.join(" and "), binds)
}

/// The `order by` of sort `key` (ties by id), descending when `desc`.
fn order(d: &Dialect, key: &str, desc: bool) -> String {
    let by = match key {
        "source" => d.bytes("e.source_name"),
        "batch" => d.bytes("b.name"),
        "frames" => "e.frame_count".to_owned(),
        "state" => state_sql(),
        "annotations" => ANNOTATIONS.to_owned(),
        "confidence" => CONFIDENCE.to_owned(),
        _ => return format!("e.id{}", if desc { " desc" } else { "" }),
    };
    let dir = if desc { " desc" } else { "" };
    format!("{by}{dir}, e.id{dir}")
}

impl Store {
    fn dialect(&self) -> Dialect {
        Dialect { postgres: matches!(self.backend, Backend::Postgres(_)) }
    }

    /// How many of the project's episodes pass `filter`.
    pub async fn browse_count(&self, project_id: i64, filter: &Filter) -> Result<i64, StoreError> {
        let (wh, binds) = conditions(&self.dialect(), filter);
        let sql = format!("select count(*) from episodes e join batches b on b.id = e.batch_id where {wh}");
        Ok(with_pool!(self, |pool| {
            let mut q = sqlx::query_scalar(&sql).bind(project_id);
            for b in &binds {
                q = q.bind(b);
            }
            q.fetch_one(pool).await?
        }))
    }

    /// The ids of the episodes passing `filter`, sorted by `key` (ties by id; `desc` reverses
    /// both), `limit` of them from `offset`.
    pub async fn browse_page(
        &self,
        project_id: i64,
        filter: &Filter,
        key: &str,
        desc: bool,
        limit: i64,
        offset: i64,
    ) -> Result<Vec<i64>, StoreError> {
        let d = self.dialect();
        let (wh, binds) = conditions(&d, filter);
        let n = binds.len();
        let sql = format!(
            "select e.id from episodes e join batches b on b.id = e.batch_id where {wh} order by {} limit ${} offset ${}",
            order(&d, key, desc),
            n + 2,
            n + 3
        );
        Ok(with_pool!(self, |pool| {
            let mut q = sqlx::query_scalar(&sql).bind(project_id);
            for b in &binds {
                q = q.bind(b);
            }
            q.bind(limit).bind(offset).fetch_all(pool).await?
        }))
    }

    /// What the filter form offers (see [`BrowseOptions`]), from DISTINCT queries.
    pub async fn browse_options(&self, project_id: i64) -> Result<BrowseOptions, StoreError> {
        let d = self.dialect();
        let causes = format!(
            "select {c} from annotations n where n.batch_id in (select id from batches where project_id = $1) and {c} is not null \
             union select {f} from reconciliations r where r.project_id = $1 and {f} is not null",
            c = d.cause("n.record"),
            f = d.cause("r.final_record")
        );
        let (batches, mut causes, annotators, mut checks, episodes) = with_pool!(self, |pool| {
            let batches: Vec<(i64, String)> = sqlx::query_as(
                "select b.id, b.name from batches b where b.project_id = $1 \
                 and exists (select 1 from episodes e where e.batch_id = b.id) order by b.id",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?;
            let causes: Vec<String> = sqlx::query_scalar(&causes).bind(project_id).fetch_all(pool).await?;
            let annotators: Vec<String> = sqlx::query_scalar(
                "select distinct u.username from assignments a join users u on u.id = a.user_id where a.project_id = $1",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?;
            let checks: Vec<String> = sqlx::query_scalar(
                "select distinct g.code from episode_flags g join episodes e on e.id = g.episode_id where e.project_id = $1",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?;
            let episodes: i64 = sqlx::query_scalar("select count(*) from episodes where project_id = $1")
                .bind(project_id)
                .fetch_one(pool)
                .await?;
            (batches, causes, annotators, checks, episodes)
        });
        // Byte order, as the page sorted them before.
        causes.sort();
        causes.dedup();
        let mut annotators = annotators;
        annotators.sort();
        checks.sort();
        Ok(BrowseOptions { batches, causes, annotators, checks, episodes })
    }
}
