//! The store contract: one story, run on SQLite and on PostgreSQL, must give the same answers.

mod common;

use cairn::db::{Store, StoreError};
use cairn::domain::status::SubmitStatus;
use cairn::domain::{Role, TaskType};

async fn story(store: &Store, backend: &str) {
    let t0: i64 = 1_797_076_130_874; // an exact unix-ms value must come back unchanged
    let ann = store.create_user("ann", "hash-a", Role::Annotator, t0).await.expect("ann");
    let lee = store.create_user("lee", "hash-l", Role::Lead, t0 + 1).await.expect("lee");
    assert_eq!(ann.created_ms, t0, "{backend}: times are exact integers");
    assert_eq!((ann.role, ann.disabled), (Role::Annotator, false));
    assert!(matches!(store.create_user("ann", "x", Role::Admin, t0).await, Err(StoreError::Conflict(_))), "{backend}");

    let cairn::db::Credentials { user: u, password_hash: hash } =
        store.user_with_hash("ann").await.expect("lookup").expect("some");
    assert_eq!((u.id, hash.as_str()), (ann.id, "hash-a"));
    assert!(store.user_with_hash("nobody").await.expect("lookup").is_none());
    assert!(matches!(store.user_by_name("nobody").await, Err(StoreError::NotFound)));
    let names: Vec<_> = store.list_users().await.expect("list").into_iter().map(|u| u.username).collect();
    assert_eq!(names, ["ann", "lee"]);
    assert_eq!(store.set_role("ann", Role::Reviewer).await.expect("role").role, Role::Reviewer);
    store.set_role("ann", Role::Annotator).await.expect("role back");

    // Projects and membership; the creator is a member from the start.
    let p = store.create_project("Kitchen", TaskType::PickPlace, Some(lee.id), t0).await.expect("project");
    assert_eq!((p.task_type, p.created_ms), (TaskType::PickPlace, t0));
    let q = store.create_project("Bench", TaskType::Insertion, None, t0).await.expect("project");
    assert!(matches!(store.create_project("Kitchen", TaskType::Cloth, None, t0).await, Err(StoreError::Conflict(_))));
    assert!(store.is_member(p.id, lee.id).await.expect("member"));
    assert!(!store.is_member(p.id, ann.id).await.expect("member"));
    assert!(store.add_member(p.id, ann.id, t0 + 5).await.expect("add"));
    assert!(!store.add_member(p.id, ann.id, t0 + 6).await.expect("add again"), "{backend}: adding twice is a no-op");
    let members = store.members(p.id).await.expect("members");
    assert_eq!(
        members.iter().map(|m| (m.username.as_str(), m.added_ms)).collect::<Vec<_>>(),
        [("ann", t0 + 5), ("lee", t0)]
    );
    let visible: Vec<_> = store.projects_visible_to(&ann).await.expect("visible").into_iter().map(|p| p.name).collect();
    assert_eq!(visible, ["Kitchen"]);
    let admin = store.create_user("root", "h", Role::Admin, t0).await.expect("admin");
    let all: Vec<_> = store.projects_visible_to(&admin).await.expect("all").into_iter().map(|p| p.name).collect();
    assert_eq!(all, ["Bench", "Kitchen"]);
    assert_eq!(store.project(q.id).await.expect("by id").name, "Bench");
    assert!(matches!(store.project(9_999).await, Err(StoreError::NotFound)));
    store.remove_member(p.id, ann.id).await.expect("remove");
    assert!(matches!(store.remove_member(p.id, ann.id).await, Err(StoreError::NotFound)));

    // Sessions.
    store.create_session("h1", ann.id, t0).await.expect("session");
    store.create_session("h2", ann.id, t0).await.expect("session");
    let s = store.session("h1").await.expect("get").expect("some");
    assert_eq!((s.user.id, s.created_ms, s.last_seen_ms), (ann.id, t0, t0));
    store.touch_session("h1", t0 + 90_000).await.expect("touch");
    assert_eq!(store.session("h1").await.expect("get").expect("some").last_seen_ms, t0 + 90_000);
    // A password change keeps only the session that made it.
    store.set_password_hash(ann.id, "hash-b", Some("h1")).await.expect("password");
    assert!(store.session("h2").await.expect("get").is_none());
    assert!(store.session("h1").await.expect("get").is_some());
    assert_eq!(store.password_hash(ann.id).await.expect("hash"), "hash-b");
    // Purge by idle and by absolute age.
    store.create_session("h3", lee.id, t0 + 100_000).await.expect("session");
    assert_eq!(store.purge_sessions(t0 + 80_000, t0 - 1).await.expect("purge"), 0);
    assert_eq!(store.purge_sessions(t0 + 80_000, t0 + 1).await.expect("purge"), 1, "{backend}: h1 is too old");
    assert!(store.session("h3").await.expect("get").is_some());
    assert_eq!(store.purge_sessions(t0 + 100_001, t0).await.expect("purge"), 1, "{backend}: h3 is idle too long");
    store.create_session("h3", lee.id, t0 + 100_000).await.expect("session");
    store.delete_session("h3").await.expect("delete");
    assert!(store.session("h3").await.expect("get").is_none());

    // Disabling ends sessions at once.
    store.create_session("h4", lee.id, t0).await.expect("session");
    assert!(store.disable_user("lee").await.expect("disable").disabled);
    assert!(store.session("h4").await.expect("get").is_none());

    // Tokens.
    let tok = store.create_token(ann.id, "th", "pipeline", t0).await.expect("token");
    assert_eq!(tok.last_used_ms, None);
    let cairn::db::TokenOwner { user: u, token: t } = store.token_user("th").await.expect("lookup").expect("some");
    assert_eq!((u.username.as_str(), t.id, t.label.as_str()), ("ann", tok.id, "pipeline"));
    store.touch_token(tok.id, t0 + 7).await.expect("touch");
    assert_eq!(store.list_tokens(ann.id).await.expect("list")[0].last_used_ms, Some(t0 + 7));
    assert!(matches!(store.delete_token(lee.id, tok.id).await, Err(StoreError::NotFound)), "only the owner revokes");
    store.delete_token(ann.id, tok.id).await.expect("revoke");
    assert!(store.token_user("th").await.expect("lookup").is_none());

    // Login failures: counted per account and per address within the window.
    for (i, (name, addr)) in [("ann", "10.0.0.1"), ("ann", "10.0.0.2"), ("bob", "10.0.0.1")].iter().enumerate() {
        store.record_login_failure(name, addr, t0 + i64::try_from(i).expect("i")).await.expect("record");
    }
    assert_eq!(store.login_failures("ann", "10.0.0.1", t0).await.expect("count"), failures(2, 2));
    assert_eq!(store.login_failures("ann", "10.0.0.1", t0 + 1).await.expect("count"), failures(1, 1));
    store.clear_login_failures("ann", t0).await.expect("clear");
    assert_eq!(store.login_failures("ann", "10.0.0.1", 0).await.expect("count"), failures(0, 1));

    store.ping().await.expect("ping");
    assert!(store.pool_stats().max >= 1);
}

fn failures(by_account: i64, by_address: i64) -> cairn::db::LoginFailures {
    cairn::db::LoginFailures { by_account, by_address }
}

#[tokio::test]
async fn store_contract_on_every_backend() {
    for db in common::backends().await {
        let store = db.store().await;
        story(&store, db.backend).await;
        // Migrating an up-to-date database is a no-op.
        store.migrate().await.expect("migrate again");
    }
}

#[tokio::test]
async fn sqlite_is_configured_for_durability() {
    let db = common::sqlite();
    let store = db.store().await;
    let cairn::db::SqlitePragmas { journal_mode: journal, synchronous: sync, foreign_keys: fk } =
        store.sqlite_pragmas().await.expect("pragmas");
    assert_eq!(journal, "wal");
    assert_eq!(sync, 2, "synchronous=FULL");
    assert_eq!(fk, 1, "foreign keys on");
}

#[tokio::test]
async fn concurrent_writers_do_not_fail_on_sqlite() {
    // Write transactions begin IMMEDIATE, so many concurrent read-then-write transactions wait
    // for each other instead of failing with SQLITE_BUSY.
    for db in common::backends().await {
        let store = db.store().await;
        let lead = common::user(&store, "lead", Role::Lead).await;
        let mut tasks = Vec::new();
        for i in 0..40 {
            let store = store.clone();
            tasks.push(tokio::spawn(async move {
                store.create_project(&format!("p{i}"), TaskType::Drawer, Some(lead.id), i).await
            }));
        }
        for t in tasks {
            t.await.expect("join").expect("create project");
        }
        assert_eq!(store.projects_visible_to(&lead).await.expect("list").len(), 40, "{}", db.backend);
    }
}

/// `rejected_submissions_keep_days`: old rejections of finished assignments go; recent ones,
/// accepted submits and the rejections of work still in progress stay. Both databases.
#[tokio::test]
async fn rejected_submits_past_their_retention_are_purged() {
    for db in common::backends().await {
        let backend = db.backend;
        let store = db.store().await;
        let ann = store.create_user("ann", "h", Role::Annotator, 0).await.expect("ann");
        let p = store.create_project("P", TaskType::PickPlace, Some(ann.id), 0).await.expect("project");
        common::insert_episodes(&store, p.id, "b", 2, 10).await;
        let (day, now) = (86_400_000_i64, 400 * 86_400_000_i64);
        // Episode 1: rejected long ago and recently, then accepted (finished).
        let done = store.next_assignment_with(p.id, ann.id, 1, day).await.expect("next").expect("a");
        store.reject(&done, "{}", "[]", 1, day).await.expect("old rejection");
        store.reject(&done, "{}", "[]", 1, now - day).await.expect("recent rejection");
        let record = common::flows::record(true, 90, serde_json::json!({})).to_string();
        store.submit(&done, &record, true, "[]", 1, now - day).await.expect("accept");
        // Episode 2: rejected long ago and still being worked on.
        let open = store.next_assignment_with(p.id, ann.id, 1, day).await.expect("next").expect("a");
        assert_ne!(open.id, done.id);
        store.reject(&open, "{}", "[]", 1, day).await.expect("old rejection, in progress");

        let count = |status: SubmitStatus| {
            let store = store.clone();
            async move {
                store
                    .project_submissions(p.id)
                    .await
                    .expect("submissions")
                    .iter()
                    .filter(|s| s.status == status)
                    .count()
            }
        };
        assert_eq!((count(SubmitStatus::Rejected).await, count(SubmitStatus::Accepted).await), (3, 1), "{backend}");
        let gone = store.purge_rejected_submissions(now - 365 * day).await.expect("purge");
        assert_eq!(gone, 1, "{backend}: only the old rejection of the finished assignment");
        assert_eq!((count(SubmitStatus::Rejected).await, count(SubmitStatus::Accepted).await), (2, 1), "{backend}");
        let latest = store.latest_submission(open.id).await.expect("latest").expect("kept");
        assert_eq!(latest.status, SubmitStatus::Rejected, "{backend}: in progress, its reasons stay");
        assert_eq!(store.purge_rejected_submissions(now - 365 * day).await.expect("again"), 0, "{backend}: idempotent");
    }
}

/// A batch's annotations are read as one aggregated row (`db/aggregated.rs`): records with
/// quotes, backslashes, escapes and non-ASCII text come back exactly, in episode and slot
/// order, on both databases; an empty batch reads as nothing.
#[tokio::test]
async fn batch_reads_return_every_record_exactly() {
    for db in common::backends().await {
        let backend = db.backend;
        let store = db.store().await;
        let ann = store.create_user("ann", "h", Role::Annotator, 0).await.expect("ann");
        let bob = store.create_user("bob \"the\" builder", "h", Role::Annotator, 0).await.expect("bob");
        let p = store.create_project("P", TaskType::PickPlace, Some(ann.id), 0).await.expect("project");
        store.add_member(p.id, bob.id, 0).await.expect("member");
        let ids = common::insert_episodes(&store, p.id, "b", 3, 10).await;
        let batch = store.episode(ids[0]).await.expect("episode").episode.batch_id;
        assert!(store.batch_annotations(batch).await.expect("empty").is_empty(), "{backend}");
        let texts = ["say \"hi\" \\ then\nstop", "grüne Tasse → Tablett ☕", "tab\there, nul-free, 'quoted'"];
        let mut want = std::collections::BTreeMap::new();
        for (k, user) in [ann.id, bob.id].into_iter().enumerate() {
            for _ in 0..ids.len() {
                let a = store.next_assignment_with(p.id, user, 2, 0).await.expect("next").expect("a");
                let i = ids.iter().position(|id| *id == a.episode_id).expect("ours");
                let text = format!("{} by {k}", texts[i]);
                let record = common::flows::record(true, 50 + i as i64, serde_json::json!({"instruction": text}));
                store.submit(&a, &record.to_string(), true, "[]", 1, 0).await.expect("submit");
                want.insert((a.episode_id, a.slot), (user, text));
            }
        }
        let got = store.batch_annotations(batch).await.expect("read");
        let keys: Vec<(i64, i64)> = got.iter().map(|a| (a.episode_id, a.slot)).collect();
        assert_eq!(keys, want.keys().copied().collect::<Vec<_>>(), "{backend}: episode and slot order");
        for a in &got {
            let (user, text) = &want[&(a.episode_id, a.slot)];
            assert_eq!((a.user_id, &a.record.instruction), (*user, text), "{backend}");
            assert_eq!(a.frame_count, 10);
            assert_eq!(a.protocol_version, Some(1));
        }
        let labels = store.batch_labels(batch).await.expect("labels");
        assert_eq!(labels.len(), 6);
        assert!(labels.iter().any(|l| l.username == "bob \"the\" builder"), "{backend}: names are read as text");
        assert!(labels.iter().all(|l| l.record.instruction == want[&(l.episode_id, l.slot)].1), "{backend}");
    }
}
