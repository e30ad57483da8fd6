//! `next`'s index-backed pick (issue 14, target 2) against the rule it replaced, on random
//! states: every write goes straight to the tables (so the triggers that keep the pick columns
//! are exercised by any writer, not only the store's), and after each step the test reads the
//! rows back and picks the episode by brute force over them: the old rule, written out here
//! in Rust, independently of the SQL.

mod common;

use cairn::db::{NewEpisode, Store};
use cairn::domain::{Role, TaskType};
use cairn::ingest::manifest::Manifest;
use std::collections::{BTreeMap, BTreeSet};

/// splitmix64: a small deterministic generator, so a failing seed can be replayed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn pick<T: Copy>(&mut self, v: &[T]) -> Option<T> {
        if v.is_empty() { None } else { Some(v[self.below(v.len() as u64) as usize]) }
    }
}

/// A second connection to the test database, for the raw writes and reads.
enum Raw {
    Sqlite(sqlx::SqlitePool),
    Pg(sqlx::PgPool),
}

macro_rules! on {
    ($raw:expr, |$p:ident| $body:expr) => {
        match $raw {
            Raw::Sqlite($p) => $body,
            Raw::Pg($p) => $body,
        }
    };
}

impl Raw {
    async fn exec(&self, sql: &str, args: &[i64]) {
        on!(self, |p| {
            let mut q = sqlx::query(sql);
            for a in args {
                q = q.bind(*a);
            }
            q.execute(p).await.unwrap_or_else(|e| panic!("{sql}: {e}"));
        })
    }
    async fn ids(&self, sql: &str, args: &[i64]) -> Vec<i64> {
        on!(self, |p| {
            let mut q = sqlx::query_scalar::<_, i64>(sql);
            for a in args {
                q = q.bind(*a);
            }
            q.fetch_all(p).await.unwrap_or_else(|e| panic!("{sql}: {e}"))
        })
    }
}

/// The rows the old rule reads, for one project.
struct Rows {
    /// id → (batch, prelabel confidence, stored live_assignments, stored pick_blocked).
    episodes: BTreeMap<i64, (i64, Option<f64>, i64, i64)>,
    /// (id, episode, user, status).
    assignments: Vec<(i64, i64, i64, String)>,
    excluded: BTreeSet<i64>,
    exclude_flags: BTreeSet<i64>,
    overrides: BTreeSet<i64>,
    held_batches: BTreeSet<i64>,
    open_skips: BTreeSet<i64>,
    routes: BTreeMap<i64, String>,
}

async fn read(raw: &Raw, project: i64) -> Rows {
    let episodes = on!(raw, |p| sqlx::query_as::<_, (i64, i64, Option<f64>, i64, i64)>(
        "select id, batch_id, prelabel_confidence, cast(live_assignments as bigint), cast(pick_blocked as bigint) \
         from episodes where project_id = $1"
    )
    .bind(project)
    .fetch_all(p)
    .await
    .expect("episodes"));
    let assignments = on!(raw, |p| sqlx::query_as::<_, (i64, i64, i64, String)>(
        "select id, episode_id, user_id, status from assignments where project_id = $1 order by id"
    )
    .bind(project)
    .fetch_all(p)
    .await
    .expect("assignments"));
    let set = |v: Vec<i64>| v.into_iter().collect::<BTreeSet<i64>>();
    let in_project = "(select id from episodes where project_id = $1)";
    Rows {
        episodes: episodes.into_iter().map(|(id, b, c, l, k)| (id, (b, c, l, k))).collect(),
        assignments,
        excluded: set(raw
            .ids(&format!("select episode_id from episode_exclusions where episode_id in {in_project}"), &[project])
            .await),
        exclude_flags: set(raw
            .ids(
                &format!(
                    "select episode_id from episode_flags where severity = 'exclude' and episode_id in {in_project}"
                ),
                &[project],
            )
            .await),
        overrides: set(raw
            .ids(&format!("select episode_id from check_overrides where episode_id in {in_project}"), &[project])
            .await),
        held_batches: set(raw.ids("select batch_id from batch_holds where reopened_ms is null", &[]).await),
        open_skips: set(raw
            .ids(
                &format!(
                    "select episode_id from episode_skips where returned_ms is null and episode_id in {in_project}"
                ),
                &[project],
            )
            .await),
        routes: on!(raw, |p| sqlx::query_as::<_, (i64, String)>(
            "select episode_id, route from episode_routes where project_id = $1"
        )
        .bind(project)
        .fetch_all(p)
        .await
        .expect("routes"))
        .into_iter()
        .collect(),
    }
}

impl Rows {
    fn live(&self, episode: i64) -> i64 {
        self.assignments.iter().filter(|a| a.1 == episode && a.3 != "skipped").count() as i64
    }
    fn excluded(&self, e: i64) -> bool {
        self.excluded.contains(&e) || (self.exclude_flags.contains(&e) && !self.overrides.contains(&e))
    }
    fn cap(&self, e: i64, overlap: i64) -> i64 {
        if self.excluded(e) {
            return 0;
        }
        match self.routes.get(&e).map(String::as_str) {
            Some("auto_accepted") => 0,
            Some("spot_check") => 1,
            _ => overlap,
        }
    }

    /// The old rule: the user's assignment in progress, else the open episode they have not had,
    /// fewest live assignments first (least confident first with `by_uncertainty`), then id.
    fn expected(&self, user: i64, overlap: i64, by_uncertainty: bool) -> Option<i64> {
        if let Some(a) = self.assignments.iter().find(|a| a.2 == user && a.3 == "in_progress") {
            return Some(a.1);
        }
        let mut open: Vec<(bool, f64, i64, i64)> = self
            .episodes
            .iter()
            .filter(|(id, (batch, ..))| {
                !self.assignments.iter().any(|a| a.1 == **id && a.2 == user)
                    && self.live(**id) < self.cap(**id, overlap)
                    && !self.held_batches.contains(batch)
                    && !self.open_skips.contains(id)
            })
            .map(|(id, (_, conf, ..))| {
                if by_uncertainty {
                    (conf.is_none(), conf.unwrap_or(0.0), self.live(*id), *id)
                } else {
                    (false, 0.0, self.live(*id), *id)
                }
            })
            .collect();
        open.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)).then(a.3.cmp(&b.3)));
        open.first().map(|k| k.3)
    }

    /// The stored pick columns agree with the rows they summarise.
    fn check_columns(&self, context: &str) {
        for (id, (batch, _, live, blocked)) in &self.episodes {
            assert_eq!(*live, self.live(*id), "{context}: live_assignments of episode {id}");
            let route = self.routes.get(id).map(String::as_str);
            let expect = self.excluded(*id)
                || self.held_batches.contains(batch)
                || self.open_skips.contains(id)
                || route == Some("auto_accepted")
                || (route == Some("spot_check") && self.live(*id) >= 1);
            assert_eq!(*blocked, i64::from(expect), "{context}: pick_blocked of episode {id}");
        }
    }
}

async fn scenario(db: &common::TestDb, store: &Store, raw: &Raw, seed: u64, steps: usize) {
    let mut rng = Rng(seed);
    let now = cairn::clock::system_ms();
    let project = store.create_project(&format!("pick {seed}"), TaskType::PickPlace, None, now).await.expect("project");
    let m = Manifest::synthetic(30);
    for i in 0..(6 + rng.below(10)) {
        let key = format!("s{seed}-e{i}");
        let batch = format!("b{}", rng.below(3));
        store
            .insert_episode(&NewEpisode {
                project_id: project.id,
                batch: &batch,
                content_hash: &key,
                media_key: &key,
                source_name: &key,
                source_bytes: 1,
                created_by: None,
                manifest: &m,
                now_ms: now,
            })
            .await
            .expect("episode");
    }
    let mut users = Vec::new();
    for i in 0..4 {
        users.push(common::user(store, &format!("s{seed}-u{i}"), Role::Annotator).await.id);
    }
    let pid = project.id;
    let episodes = raw.ids("select id from episodes where project_id = $1", &[pid]).await;
    let batches = raw.ids("select distinct batch_id from episodes where project_id = $1", &[pid]).await;
    for step in 0..steps {
        let e = rng.pick(&episodes).expect("episodes");
        let t = now + step as i64;
        match rng.below(14) {
            0 => raw.exec("insert into episode_exclusions (episode_id, project_id, reason, created_ms) values ($1, $2, 'x', $3) on conflict do nothing", &[e, pid, t]).await,
            1 => raw.exec("delete from episode_exclusions where episode_id = $1", &[e]).await,
            2 => {
                let severity = ["info", "warn", "exclude"][rng.below(3) as usize];
                raw.exec(&format!("insert into episode_flags (episode_id, code, severity, start_frame, end_frame, value, threshold, detail) values ($1, 'c', '{severity}', 0, 1, 1.0, 1.0, 'd')"), &[e]).await
            }
            3 => raw.exec("delete from episode_flags where id = (select min(id) from episode_flags where episode_id = $1)", &[e]).await,
            4 => raw.exec("insert into check_overrides (episode_id, project_id, created_ms) values ($1, $2, $3) on conflict do nothing", &[e, pid, t]).await,
            5 => raw.exec("delete from check_overrides where episode_id = $1", &[e]).await,
            6 => {
                let b = rng.pick(&batches).expect("batches");
                if rng.below(2) == 0 {
                    raw.exec("insert into batch_holds (batch_id, halted_ms, halted_version, reason) select $1, $2, 1, 'r' where not exists (select 1 from batch_holds where batch_id = $1 and reopened_ms is null)", &[b, t]).await
                } else {
                    raw.exec("update batch_holds set reopened_ms = $2 where batch_id = $1 and reopened_ms is null", &[b, t]).await
                }
            }
            7 => {
                let route = ["auto_accepted", "spot_check", "escalated"][rng.below(3) as usize];
                if rng.below(4) == 0 {
                    raw.exec("delete from episode_routes where episode_id = $1", &[e]).await
                } else {
                    raw.exec(&format!("insert into episode_routes (episode_id, project_id, route, source, success, confidence, protocol_version, decided_ms) values ($1, $2, '{route}', 's', true, 0.99, 1, $3) on conflict (episode_id) do update set route = excluded.route"), &[e, pid, t]).await
                }
            }
            8 => {
                // Confidences on a coarse grid, so that ties (and the tie-breaks) happen.
                let c = rng.below(5) as i64;
                if c == 4 {
                    raw.exec("update episodes set prelabel_confidence = null where id = $1", &[e]).await
                } else {
                    raw.exec(&format!("update episodes set prelabel_confidence = {}.0 / 4 where id = $1", c), &[e]).await
                }
            }
            9 => {
                let open = raw.ids("select id from assignments where project_id = $1 and status = 'in_progress'", &[pid]).await;
                if let Some(a) = rng.pick(&open) {
                    store.skip_assignment(a, "cannot label", t).await.expect("skip");
                }
            }
            10 => raw.exec("update episode_skips set returned_ms = $2 where episode_id = $1 and returned_ms is null", &[e, t]).await,
            11 => {
                let open = raw.ids("select id from assignments where project_id = $1 and status = 'in_progress'", &[pid]).await;
                if let Some(a) = rng.pick(&open) {
                    raw.exec("update assignments set status = 'submitted', submitted_ms = $2 where id = $1", &[a, t]).await
                }
            }
            _ => {
                let user = rng.pick(&users).expect("users");
                let overlap = 1 + rng.below(3) as i64;
                let by_uncertainty = rng.below(2) == 0;
                let rows = read(raw, pid).await;
                let expected = rows.expected(user, overlap, by_uncertainty);
                let got = store
                    .next_assignment_ordered(pid, user, overlap, by_uncertainty, t)
                    .await
                    .expect("next")
                    .map(|a| a.episode_id);
                assert_eq!(
                    got, expected,
                    "{}: seed {seed} step {step}: next(user {user}, overlap {overlap}, by_uncertainty {by_uncertainty})",
                    db.backend
                );
            }
        }
        read(raw, pid).await.check_columns(&format!("{}: seed {seed} step {step}", db.backend));
    }
}

#[tokio::test]
async fn next_picks_what_the_old_rule_picks_on_random_states() {
    for db in common::backends().await {
        let store = db.store().await;
        let raw = if db.backend == "sqlite" {
            Raw::Sqlite(sqlx::SqlitePool::connect(&db.url).await.expect("raw sqlite"))
        } else {
            Raw::Pg(sqlx::PgPool::connect(&db.url).await.expect("raw postgres"))
        };
        let (seeds, steps) = if db.backend == "sqlite" { (25, 120) } else { (8, 100) };
        for seed in 0..seeds {
            scenario(&db, &store, &raw, seed, steps).await;
        }
    }
}

/// The pick walks its index in queue order on SQLite: no sort of the candidates, whichever
/// the queue order (the query is the store's own, [`cairn::db::next_pick_sql`]).
#[tokio::test]
async fn the_pick_uses_its_index_on_sqlite() {
    let db = common::sqlite();
    let _store = db.store().await;
    let raw = sqlx::SqlitePool::connect(&db.url).await.expect("raw");
    for (by_uncertainty, index) in [(false, "episodes_pick "), (true, "episodes_pick_uncertain ")] {
        let sql = format!("explain query plan {}", cairn::db::next_pick_sql(by_uncertainty));
        let plan: Vec<String> = sqlx::query(&sql)
            .fetch_all(&raw)
            .await
            .expect("plan")
            .iter()
            .map(|r| sqlx::Row::get::<String, _>(r, "detail"))
            .collect();
        let text = plan.join(" | ");
        assert!(text.contains(&format!("SEARCH e USING INDEX {index}")), "plan: {text}");
        assert!(!text.contains("TEMP B-TREE"), "the pick must not sort: {text}");
    }
}
