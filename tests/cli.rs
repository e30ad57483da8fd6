//! The `cairn` binary: administration subcommands, `demo`, and a real `serve` process that
//! answers over TCP and shuts down gracefully on SIGTERM. Runs on every backend.

mod common;

use std::io::{Read, Write};
use std::process::{Command, Output, Stdio};

fn cairn(db: &common::TestDb, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cairn"))
        .arg("--data-dir")
        .arg(db.dir.path())
        .arg("--database-url")
        .arg(&db.url)
        .args(args)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .output()
        .expect("run cairn")
}

fn ok(db: &common::TestDb, args: &[&str]) -> String {
    let out = cairn(db, args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "cairn {args:?} failed: {stderr}");
    // Only `serve` reports the database at info: a command says what it did, not that it opened it.
    assert!(!stderr.contains("database ready"), "cairn {args:?}: {stderr}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn fails(db: &common::TestDb, args: &[&str]) -> String {
    let out = cairn(db, args);
    assert!(!out.status.success(), "cairn {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[tokio::test]
async fn admin_commands_on_every_backend() {
    for db in common::backends().await {
        assert!(ok(&db, &["migrate"]).contains("migrations applied"));
        let out = ok(&db, &["user", "add", "ann", "--role", "annotator"]);
        let pw = out.lines().find_map(|l| l.strip_prefix("password: ")).expect("generated password printed").to_owned();
        assert_eq!(pw.len(), 20);
        // --password-stdin reads one line.
        let mut child = Command::new(env!("CARGO_BIN_EXE_cairn"))
            .args(["--data-dir", &db.dir.path().display().to_string(), "--database-url", &db.url])
            .args(["user", "add", "lee", "--role", "lead", "--password-stdin"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("spawn");
        child.stdin.take().expect("stdin").write_all(b"a long enough password\n").expect("write");
        let out = child.wait_with_output().expect("wait");
        assert!(out.status.success());
        assert!(!String::from_utf8_lossy(&out.stdout).contains("password:"), "a given password is not echoed");
        let store = db.store().await;
        let hash = store.user_with_hash("lee").await.expect("q").expect("lee").password_hash;
        assert!(cairn::auth::password::verify_blocking("a long enough password", &hash));
        let hash = store.user_with_hash("ann").await.expect("q").expect("ann").password_hash;
        assert!(cairn::auth::password::verify_blocking(&pw, &hash));

        assert!(fails(&db, &["user", "add", "ann", "--role", "lead"]).contains("already exists"));
        assert!(fails(&db, &["user", "add", "x", "--role", "boss"]).contains("unknown role"));
        assert!(fails(&db, &["user", "add", "bad name", "--role", "lead"]).contains("username"));
        assert!(ok(&db, &["user", "set-role", "ann", "reviewer"]).contains("ann is now reviewer"));
        assert!(fails(&db, &["user", "set-role", "ghost", "lead"]).contains("no user named \"ghost\""));
        let list = ok(&db, &["user", "list"]);
        assert!(list.contains("ann") && list.contains("reviewer") && list.contains("lee"), "{list}");

        let token = ok(&db, &["token", "create", "lee", "--label", "pipeline"]).trim().to_owned();
        assert!(token.starts_with("cairn_"));
        let cairn::db::TokenOwner { user, token: meta } = store
            .token_user(&cairn::auth::secret::storage_hash(&token))
            .await
            .expect("q")
            .expect("token stored hashed");
        assert_eq!((user.username.as_str(), meta.label.as_str()), ("lee", "pipeline"));

        assert!(
            ok(&db, &["project", "create", "Drawers", "--task-type", "drawer"]).contains("created project Drawers")
        );
        assert!(fails(&db, &["project", "create", "Drawers", "--task-type", "drawer"]).contains("already exists"));
        assert!(fails(&db, &["project", "create", "X", "--task-type", "knitting"]).contains("unknown task type"));
        assert!(ok(&db, &["project", "add-member", "Drawers", "ann"]).contains("added ann to Drawers"));
        assert!(ok(&db, &["project", "add-member", "Drawers", "ann"]).contains("already a member"));
        assert!(fails(&db, &["project", "add-member", "Nope", "ann"]).contains("no project named"));
        assert!(ok(&db, &["project", "list"]).contains("drawer       Drawers"));

        assert!(ok(&db, &["user", "disable", "ann"]).contains("disabled"));
        assert!(ok(&db, &["user", "list"]).contains("disabled"));
    }
}

#[tokio::test]
async fn demo_is_idempotent_and_prints_passwords_once() {
    for db in common::backends().await {
        let first = ok(&db, &["demo", "--no-serve", "--episodes", "2", "--seconds", "1.5"]);
        for name in ["annotator", "annotator2", "reviewer", "lead", "admin"] {
            assert!(first.lines().any(|l| l.contains(&format!("user {name} ")) && l.contains("password ")), "{first}");
        }
        assert!(
            first.contains("2 demo episodes in batches demo-a, demo-b, demo-c (2 new, 0 already present)"),
            "{first}"
        );
        // What the simulated project shows, in plain words, per batch by name.
        assert!(first.contains("the same episodes labelled by two simulated annotators:"), "{first}");
        assert!(first.lines().any(|l| l.starts_with("    batch demo-a: ")), "{first}");
        let second = ok(&db, &["demo", "--no-serve", "--episodes", "2", "--seconds", "1.5"]);
        assert!(second.contains("(0 new, 2 already present)"), "demo episodes are not ingested twice: {second}");
        assert!(
            !second.lines().any(|l| l.contains(" password ") && !l.contains("exists")),
            "passwords are printed only when created: {second}"
        );
        assert!(second.contains("exists"));
        let store = db.store().await;
        let project = store.project_by_name("Demo pick-place").await.expect("demo project");
        assert_eq!(store.members(project.id).await.expect("members").len(), 5);
        let names: Vec<String> = store.list_projects().await.expect("list").into_iter().map(|p| p.name).collect();
        assert_eq!(names, ["Demo agreement (simulated)", "Demo pick-place"]);
        let jsonl = db.dir.path().join("pre.jsonl");
        std::fs::write(&jsonl, "{\"episode\": \"demo-a/episode_0.hdf5\", \"success\": true, \"confidence\": 0.93}\n\n")
            .expect("write");
        let out = ok(
            &db,
            &["prelabel", "import", &jsonl.display().to_string(), "--project", "Demo pick-place", "--source", "vlm"],
        );
        assert!(out.contains("1 pre-labels from \"vlm\" stored"), "{out}");
        std::fs::write(&jsonl, "{\"episode\": \"missing.hdf5\", \"success\": true, \"confidence\": 0.9}\n")
            .expect("write");
        assert!(
            fails(
                &db,
                &[
                    "prelabel",
                    "import",
                    &jsonl.display().to_string(),
                    "--project",
                    "Demo pick-place",
                    "--source",
                    "vlm"
                ]
            )
            .contains("labels[0].episode")
        );
        let sim = store.project_by_name("Demo agreement (simulated)").await.expect("sim");
        assert_eq!(
            store.project_annotations(sim.id).await.expect("annotations").len(),
            4,
            "2 episodes × 2 simulated annotators"
        );
        let cairn::db::EpisodeList { episodes, total } =
            store.list_episodes(project.id, None, 10, 0).await.expect("episodes");
        assert_eq!(total, 2);
        let e = store.episode(episodes[0].id).await.expect("episode");
        let cams: Vec<_> = e.cameras.iter().map(|c| (c.name.as_str(), c.frame_count, c.width)).collect();
        assert_eq!(cams, [("front", 45, 480), ("wrist", 45, 240)], "30 fps for 1.5 s");
        let names: Vec<_> = e.streams.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["gripper", "joint_positions", "joint_velocities", "wrench"]);
        for (s, nominal) in e.streams.iter().zip([100.0, 250.0, 250.0, 500.0]) {
            assert!(
                (s.rate_hz - nominal).abs() / nominal < 0.02,
                "{}: {} Hz (jittered {nominal} Hz)",
                s.name,
                s.rate_hz
            );
        }
    }
}

#[test]
fn serve_answers_over_tcp_and_stops_on_sigterm() {
    let db = common::sqlite();
    let mut server = common::serve(&db);
    let addr = server.addr.clone();
    let mut conn = std::net::TcpStream::connect(&addr).expect("connect");
    conn.write_all(b"GET /readyz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").expect("write");
    let mut resp = String::new();
    conn.read_to_string(&mut resp).expect("read");
    assert!(resp.starts_with("HTTP/1.1 200"), "{resp}");
    assert!(resp.contains("{\"status\":\"ok\"}"));
    let pid = server.child.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().expect("kill").success());
    let status = server.child.wait().expect("wait");
    let rest = server.rest();
    assert!(status.success(), "graceful exit expected, got {status}: {rest}");
    assert!(rest.contains("shut down cleanly"), "{rest}");
}

#[tokio::test]
async fn ingest_applies_the_apis_checks_to_batch_and_dt() {
    for db in common::backends().await {
        ok(&db, &["project", "create", "Arms", "--task-type", "bimanual"]);
        let fixture = common::fixtures().join("aloha_raw.hdf5").display().to_string();
        let ingest = |batch: &str, dt: &str| {
            let args = ["ingest", "--project", "Arms", "--batch", batch, "--dt", dt, fixture.as_str()];
            cairn(&db, &args)
        };
        for (batch, dt, flag, says) in [
            ("", "0.02", "--batch", "must be 1 to 100 characters"),
            ("   ", "0.02", "--batch", "must be 1 to 100 characters"),
            ("a\tb", "0.02", "--batch", "without control characters"),
            ("b", "1e300", "--dt", "from 0.000001 up to (not including) 10, got 1e300"),
            ("b", "nan", "--dt", "got NaN"),
            ("b", "0", "--dt", "got 0"),
            ("b", "-0.02", "--dt", "got -0.02"),
            ("b", "fast", "--dt", "\"fast\" is not a number"),
        ] {
            let out = ingest(batch, dt);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(!out.status.success(), "--batch {batch:?} --dt {dt} accepted: {stderr}");
            assert!(stderr.contains(flag) && stderr.contains(says), "--batch {batch:?} --dt {dt}: {stderr}");
        }
        let store = db.store().await;
        let project = store.project_by_name("Arms").await.expect("project");
        assert_eq!(store.list_episodes(project.id, None, 10, 0).await.expect("episodes").total, 0, "nothing stored");
        // Accepted values are stored as the API stores them: the batch trimmed.
        let out = ingest("  day 3 ", "0.05");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let episodes = store.list_episodes(project.id, None, 10, 0).await.expect("episodes").episodes;
        assert_eq!(episodes.iter().map(|e| e.batch.as_str()).collect::<Vec<_>>(), ["day 3"]);
        assert_eq!(episodes[0].duration_ns % 50_000_000, 0, "rows 0.05 s apart");
    }
}

/// `cairn ingest` takes a rosbag2 folder as one input and `--topics` splits it by time range;
/// the summary names each part and what the bag left out. A bad mapping file is refused
/// before anything is read.
#[tokio::test]
async fn ingest_reads_a_bag_folder_with_a_topic_mapping() {
    for db in common::backends().await {
        ok(&db, &["project", "create", "Bags", "--task-type", "pick-place"]);
        let bag = common::fixtures().join("ros2_bag").display().to_string();
        let map = common::fixtures().join("ros2_bag.topics.toml").display().to_string();
        let out = cairn(&db, &["ingest", "--project", "Bags", "--topics", &map, &bag]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
        assert!(stdout.starts_with("2 ingested, 0 already present, 0 failed"), "{stdout}");
        assert!(stdout.contains("ros2_bag.mcap#first") && stdout.contains("ros2_bag.mcap#second"), "{stdout}");
        assert!(stdout.contains("skipped topics: /status (std_msgs/String): skipped by the topic mapping"), "{stdout}");
        assert!(stdout.contains("log-time topics: /cmd/target "), "{stdout}");
        let bad = db.dir.path().join("bad.toml");
        std::fs::write(&bad, "[topics.\"/a\"]\nkind = \"video\"\n").expect("write");
        let out = cairn(&db, &["ingest", "--project", "Bags", "--topics", &bad.display().to_string(), &bag]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains("--topics") && stderr.contains("\"video\""), "{stderr}");
    }
}
