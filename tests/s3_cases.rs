//! The cases of `tests/s3.rs` (its helpers are `super::*`).

use super::*;
use common::TestApp;

/// The reference: the same file ingested into the local folder store, in process. Its frames
/// are the source's JPEG bytes (tests/ingest.rs checks that against the fixture).
async fn reference(file: &str) -> (TestApp, common::Auth, i64) {
    let (app, auth, p) = common::flows::lead_app(common::sqlite(), |_| {}).await;
    let id = common::ingest_fixture(&app, p, "b", file).await;
    (app, auth, id)
}

/// Ingest through instance A; instance B, sharing only the database and the bucket, serves
/// the frames, thumbnails and stream windows, equal to what the local store serves for the
/// same file; the bucket's objects are the local folder's files byte for byte; and neither log
/// holds the credentials.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_instance_serves_what_the_first_ingested() {
    let Some(s3) = S3::start() else { return };
    let Some(db) = common::postgres().await else {
        eprintln!("TEST_POSTGRES_URL not set: the two-instance test needs PostgreSQL; skipping");
        return;
    };
    let (token, project) = admin_token(&db.store().await).await;
    let (dir_a, dir_b) = (tempfile::tempdir().expect("tmp"), tempfile::tempdir().expect("tmp"));
    // B without a cache: every read it serves is a ranged GET.
    let a = Instance::start(dir_a.path(), &db.url, &s3.config(dir_a.path(), ""));
    let b = Instance::start(dir_b.path(), &db.url, &s3.config(dir_b.path(), "media_cache_bytes = 0"));
    let client = http();
    let r = upload(&client, &a, &token, project, "aloha_jpeg.hdf5").await;
    assert_eq!(r.status().as_u16(), 201);
    let id = episode_id(r).await;
    assert!(std::fs::read_dir(dir_a.path().join("media")).expect("ls").flatten().all(|e| e.file_name() == ".staging"));

    let (app, auth, ref_id) = reference("aloha_jpeg.hdf5").await;
    let detail = app.state.episode(ref_id).await.expect("detail");
    let key = &detail.media_key;
    let local = app.state.media.local().dir(key);
    let mut files: Vec<String> = std::fs::read_dir(&local)
        .expect("ls")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut want: Vec<String> = files.iter().map(|f| format!("{key}/{f}")).collect();
    want.push(format!("{key}/.complete"));
    want.sort();
    assert_eq!(s3.objects(), want, "one object per file of the media folder, and the marker");
    for f in &files {
        let object = std::fs::read(s3.root.path().join(BUCKET).join("media").join(key).join(f)).expect("object");
        assert!(object == std::fs::read(local.join(f)).expect("file"), "{f} differs");
    }

    assert!(!detail.cameras.is_empty() && !detail.streams.is_empty(), "the fixture has both");
    // B reads every byte with ranged GETs; A (which uploaded) through its read cache.
    for at in [&b, &a] {
        for cam in &detail.cameras {
            for k in 0..cam.frame_count {
                let path = format!("/episodes/{{}}/cameras/{}/frames/{k}", cam.name);
                let (status, body) =
                    get(&client, at, &token, &format!("/api/v1{}", path.replace("{}", &id.to_string()))).await;
                let want = app.get(&format!("/api/v1{}", path.replace("{}", &ref_id.to_string())), &auth).await;
                assert_eq!(
                    (status, body.as_ref()),
                    (200, want.body.as_ref()),
                    "{} frame {k} from {}",
                    cam.name,
                    at.addr
                );
            }
            let run = format!("/episodes/{{}}/cameras/{}/thumbnails?start=0&count=10&step=2", cam.name);
            let (status, body) =
                get(&client, at, &token, &format!("/api/v1{}", run.replace("{}", &id.to_string()))).await;
            let want = app.get(&format!("/api/v1{}", run.replace("{}", &ref_id.to_string())), &auth).await;
            assert_eq!((status, body.as_ref()), (200, want.body.as_ref()), "{} thumbnails", cam.name);
        }
        for s in &detail.streams {
            // Exact, and min/max buckets over part of the episode.
            for q in ["", "?max_points=4&start_ns=40000000&end_ns=400000000"] {
                let path = format!("/episodes/{{}}/streams/{}{q}", s.name);
                let (status, body) =
                    get(&client, at, &token, &format!("/api/v1{}", path.replace("{}", &id.to_string()))).await;
                let want = app.get(&format!("/api/v1{}", path.replace("{}", &ref_id.to_string())), &auth).await;
                assert_eq!(status, 200, "{}", String::from_utf8_lossy(&body));
                let got: serde_json::Value = serde_json::from_slice(&body).expect("json");
                assert_eq!(got, want.json(), "stream {} window {q:?} from {}", s.name, at.addr);
            }
        }
    }
    for (name, log) in [("A", a.log()), ("B", b.log())] {
        assert!(!log.contains(SECRET) && !log.contains(KEY_ID), "credentials in {name}'s log:\n{log}");
    }
}

/// Credentials never reach a log: an instance at `debug` through start-up, an ingest and reads.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_credentials_are_not_logged() {
    let Some(s3) = S3::start() else { return };
    let db = common::sqlite();
    let (token, project) = admin_token(&db.store().await).await;
    let a = Instance::start(db.dir.path(), &db.url, &s3.config(db.dir.path(), ""));
    let client = http();
    let r = upload(&client, &a, &token, project, "aloha_jpeg.hdf5").await;
    assert_eq!(r.status().as_u16(), 201);
    let id = episode_id(r).await;
    let (status, _) = get(&client, &a, &token, &format!("/api/v1/episodes/{id}/cameras/cam_high/frames/0")).await;
    assert_eq!(status, 200);
    let log = a.log();
    assert!(log.contains("DEBUG"), "the log is at debug: {log}");
    assert!(!log.contains(SECRET) && !log.contains(KEY_ID), "credentials in the log:\n{log}");
}

/// A refused file leaves no object; the start-up sweep removes an unreferenced key (a crash
/// between upload and row) and keeps referenced ones, and keeps young leftovers within the grace.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn failed_ingests_and_the_sweep_leave_no_objects_behind() {
    for db in common::backends().await {
        let Some(s3) = S3::start() else { return };
        let (token, project) = admin_token(&db.store().await).await;
        let config = s3.config(db.dir.path(), "");
        let a = Instance::start(db.dir.path(), &db.url, &config);
        let client = http();
        let r = upload(&client, &a, &token, project, "bad/qpos_1d.hdf5").await;
        assert_eq!(r.status().as_u16(), 422, "{}: refused", db.backend);
        assert_eq!(s3.objects(), Vec::<String>::new(), "{}: a refused file stores nothing", db.backend);
        let r = upload(&client, &a, &token, project, "native.hdf5").await;
        assert_eq!(r.status().as_u16(), 201);
        let kept = s3.objects();
        assert!(!kept.is_empty());
        drop(a);

        // A crash's leftover: a complete key no episode refers to, put through the S3 protocol.
        let leftover = ["deadbeef/cam0.jpg", "deadbeef/cam0.idx", "deadbeef/.complete"];
        put_objects(&s3, &leftover).await;
        // Within the grace period it stays (another instance may be about to insert its row).
        let young = s3.config(db.dir.path(), "s3_sweep_grace_secs = 3600");
        drop(Instance::start(db.dir.path(), &db.url, &young));
        assert_eq!(s3.objects().len(), kept.len() + leftover.len(), "{}: young leftovers stay", db.backend);
        let again = Instance::start(db.dir.path(), &db.url, &config);
        assert!(again.log().contains("removed unfinished ingest leftovers"), "{}", again.log());
        assert_eq!(s3.objects(), kept, "{}: the leftover is gone, the episode's media stay", db.backend);
    }
}

/// Objects written through the S3 protocol with the test credentials, empty except for names.
async fn put_objects(s3: &S3, names: &[&str]) {
    use object_store::ObjectStoreExt;
    cairn::media::bucket::install_tls_provider();
    let store = object_store::aws::AmazonS3Builder::new()
        .with_endpoint(&s3.endpoint)
        .with_bucket_name(BUCKET)
        .with_region("us-east-1")
        .with_access_key_id(KEY_ID)
        .with_secret_access_key(SECRET)
        .with_allow_http(true)
        .build()
        .expect("client");
    for n in names {
        let path = object_store::path::Path::from(format!("media/{n}"));
        store.put(&path, bytes::Bytes::from_static(b"x").into()).await.expect("put");
    }
}

/// The episode id of an upload's answer.
async fn episode_id(r: reqwest::Response) -> i64 {
    let body: serde_json::Value = serde_json::from_slice(&r.bytes().await.expect("body")).expect("json");
    body["episode_id"].as_i64().unwrap_or_else(|| panic!("no episode id: {body}"))
}

/// `cairn serve` with a bad setting stops at start-up, and says which key.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_settings_stop_the_start_naming_the_key() {
    let Some(s3) = S3::start() else { return };
    let db = common::sqlite();
    let dir = db.dir.path();
    let refused = |extra: &str, env: &[(&str, &str)]| {
        let path = dir.join("bad.toml");
        std::fs::write(&path, extra).expect("config");
        let mut c = cairn(dir, &db.url, &path);
        for (k, v) in env {
            c.env(k, v);
        }
        let out = c.args(["serve", "--listen", "127.0.0.1:0"]).output().expect("run");
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!out.status.success(), "{extra}: started anyway\n{err}");
        assert!(!err.contains(SECRET), "{err}");
        err
    };
    let base = |bucket: &str, endpoint: &str| {
        format!("media_store = \"s3\"\ns3_bucket = \"{bucket}\"\ns3_endpoint = \"{endpoint}\"\ns3_allow_http = true\n")
    };
    let err = refused(&base("no-such-bucket", &s3.endpoint), &[]);
    assert!(err.contains("s3_bucket \"no-such-bucket\" does not exist"), "{err}");
    // Port 9 (discard) on loopback: nothing listens there.
    let err = refused(&base(BUCKET, "http://127.0.0.1:9"), &[]);
    assert!(err.contains("s3_endpoint http://127.0.0.1:9"), "{err}");
    let err = refused(&base(BUCKET, &s3.endpoint), &[("AWS_SECRET_ACCESS_KEY", "not-the-secret-91af")]);
    assert!(err.contains("refused the credentials of AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY"), "{err}");
    assert!(!err.contains("not-the-secret-91af"), "{err}");
    let err = refused(&base(BUCKET, &s3.endpoint), &[("AWS_SECRET_ACCESS_KEY", "")]);
    assert!(err.contains("AWS_SECRET_ACCESS_KEY"), "{err}");
    let err = refused(&base(BUCKET, &s3.endpoint).replace("s3_allow_http = true\n", ""), &[]);
    assert!(err.contains("s3_allow_http"), "{err}");
    let err = refused("media_store = \"s3\"\n", &[]);
    assert!(err.contains("needs s3_bucket"), "{err}");
}

/// `cairn fsck` against the bucket, run as the operator runs it with the server's config:
/// clean (every frame read with ranged GETs), then a damaged JPEG only `--deep` finds, a
/// missing index, an upload without its marker, and a leftover key `--repair` removes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fsck_checks_the_media_in_the_bucket() {
    for db in common::backends().await {
        let Some(s3) = S3::start() else { return };
        let backend = db.backend;
        let (token, project) = admin_token(&db.store().await).await;
        let config = s3.config(db.dir.path(), "media_cache_bytes = 0");
        let a = Instance::start(db.dir.path(), &db.url, &config);
        let r = upload(&http(), &a, &token, project, "aloha_jpeg.hdf5").await;
        assert_eq!(r.status().as_u16(), 201, "{backend}");
        let id = episode_id(r).await;
        drop(a);
        let fsck = |args: &[&str]| {
            let mut c = cairn(db.dir.path(), &db.url, &config);
            let out = c.env("RUST_LOG", "warn").stdout(Stdio::piped()).arg("fsck").args(args).output();
            let out = out.expect("run cairn fsck");
            let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
            (out.status.success(), text)
        };
        let (ok, text) = fsck(&["--deep"]);
        assert!(
            ok && text.contains("1 episodes checked (structure and every frame), no problems"),
            "{backend}: {text}"
        );

        let key = s3.objects().first().and_then(|o| o.split('/').next().map(str::to_owned)).expect("a key");
        let object = |name: &str| s3.root.path().join(BUCKET).join("media").join(&key).join(name);
        // A damaged JPEG (its first byte, same length): the structure is intact, --deep finds it.
        let bytes = std::fs::read(object("cam0.jpg")).expect("pack");
        let mut damaged = bytes.clone();
        damaged[0] = 0;
        std::fs::write(object("cam0.jpg"), &damaged).expect("damage");
        let (ok, text) = fsck(&[]);
        assert!(ok, "{backend}: the structure is intact: {text}");
        let (ok, text) = fsck(&["--deep"]);
        assert!(!ok, "{backend}: {text}");
        assert!(
            text.contains(&format!("episode {id} (aloha_jpeg.hdf5"))
                && text.contains("frame 0 in s3://cairn-media/media/"),
            "{backend}: {text}"
        );
        std::fs::write(object("cam0.jpg"), &bytes).expect("put back");

        // A missing index: named with its bucket path.
        let idx = std::fs::read(object("cam1.thumb.idx")).expect("index");
        std::fs::remove_file(object("cam1.thumb.idx")).expect("remove");
        let (ok, text) = fsck(&[]);
        assert!(!ok && text.contains(&format!("{key}/cam1.thumb.idx")), "{backend}: {text}");
        std::fs::write(object("cam1.thumb.idx"), &idx).expect("put back");

        // An upload without its marker is not read at all.
        std::fs::remove_file(object(".complete")).expect("remove the marker");
        let (ok, text) = fsck(&[]);
        assert!(!ok && text.contains("the upload is incomplete or missing (no .complete object)"), "{backend}: {text}");
        put_objects(&s3, &[&format!("{key}/.complete")]).await;
        assert!(fsck(&["--deep"]).0, "{backend}: whole again");

        // A leftover key (a crash between upload and row): reported, then removed by --repair.
        put_objects(&s3, &["0123456789abcdef/cam0.jpg", "0123456789abcdef/.complete"]).await;
        let (ok, text) = fsck(&[]);
        assert!(
            !ok && text.contains("0123456789abcdef/: no episode refers to this key (complete upload)"),
            "{backend}: {text}"
        );
        let (ok, text) = fsck(&["--repair"]);
        assert!(ok && text.contains("no problems"), "{backend}: {text}");
        assert!(s3.objects().iter().all(|o| o.starts_with(&key)), "{backend}: only the episode's key is left");
    }
}
