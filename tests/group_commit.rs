//! Group commit on SQLite (`db/group_commit.rs`): concurrent write transactions share commits,
//! each caller gets its own result, and a failing transaction fails only itself. PostgreSQL
//! keeps its own commit path; the same calls are checked there for the same answers.

mod common;

use cairn::domain::{Role, TaskType};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_writes_share_commits_and_keep_their_own_results() {
    for db in common::backends().await {
        let backend = db.backend;
        let store = db.store().await;
        let p = store.create_project("G", TaskType::PickPlace, None, 0).await.expect("project");
        common::insert_episodes(&store, p.id, "b", 40, 30).await;
        let mut users = Vec::new();
        for i in 0..32 {
            users.push(common::user(&store, &format!("g{i}"), Role::Annotator).await.id);
        }
        let before = store.group_commit_counts();
        // 32 annotators take work at once, and 8 calls for users that do not exist fail
        // (their lock of the user row finds nothing) in the same groups.
        let mut calls = tokio::task::JoinSet::new();
        for (i, user) in users.iter().copied().chain((0..8).map(|i| 1_000_000 + i)).enumerate() {
            let store = store.clone();
            calls.spawn(async move { (i, user, store.next_assignment_with(p.id, user, 2, 10).await) });
        }
        let mut taken = Vec::new();
        while let Some(r) = calls.join_next().await {
            let (i, user, r) = r.expect("task");
            if i < 32 {
                let a = r.unwrap_or_else(|e| panic!("{backend}: user {user}: {e}")).expect("an assignment");
                assert_eq!(a.user_id, user, "{backend}: each caller gets its own assignment");
                taken.push(a);
            } else {
                assert!(r.is_err(), "{backend}: user {user} does not exist: {r:?}");
            }
        }
        let mut slots: Vec<(i64, i64)> = taken.iter().map(|a| (a.episode_id, a.slot)).collect();
        slots.sort_unstable();
        slots.dedup();
        assert_eq!(slots.len(), 32, "{backend}: no slot handed out twice");
        // Every caller submits at once; one of them twice with a different record (the second
        // is answered with the stored one, not an error, and does not disturb the others).
        let mut calls = tokio::task::JoinSet::new();
        for (i, a) in taken.iter().cloned().enumerate() {
            let store = store.clone();
            calls.spawn(async move {
                let record = format!("{{\"n\": {i}}}");
                let first = store.submit(&a, &record, true, "[]", 1, 20).await;
                let again = if i == 0 { Some(store.submit(&a, "{\"n\": -1}", true, "[]", 1, 21).await) } else { None };
                (a.id, record, first, again)
            });
        }
        while let Some(r) = calls.join_next().await {
            let (id, record, first, again) = r.expect("task");
            assert_eq!(first.expect("submit"), cairn::db::Submitted::Created, "{backend}: assignment {id}");
            if let Some(again) = again {
                assert_eq!(again.expect("repeat"), cairn::db::Submitted::Existing(record.clone()), "{backend}");
            }
            assert_eq!(store.annotation(id).await.expect("read").as_deref(), Some(record.as_str()), "{backend}");
        }
        match (before, store.group_commit_counts()) {
            (Some((g0, j0)), Some((g1, j1))) => {
                let (groups, jobs) = (g1 - g0, j1 - j0);
                assert_eq!(jobs, 32 + 8 + 32 + 1, "{backend}: every write went through the group commit");
                assert!(groups < jobs, "{backend}: {jobs} transactions in {groups} commits: none shared");
                eprintln!("{backend}: {jobs} transactions in {groups} commits");
            }
            (None, None) => assert_eq!(backend, "postgres"),
            other => panic!("{backend}: {other:?}"),
        }
    }
}
