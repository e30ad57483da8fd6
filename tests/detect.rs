//! The built-in detectors on simulated episodes whose answers are known (tests/fixtures/
//! make_sim.py: MuJoCo physics, contacts read from the simulation): contact events within ±5
//! frames of the physics, phase boundaries within ±3, success; the pre-labels they write and
//! the API that lists them; the background worker's claims. Every backend.

mod common;

use common::TestApp;
use serde_json::Value;

const SIM: [&str; 9] =
    ["pick_00", "pick_01", "pick_02", "pick_03", "pick_04", "pick_05", "slip_06", "slip_07", "miss_08"];

fn truth(name: &str) -> Value {
    let text = std::fs::read_to_string(common::fixtures().join(format!("sim/{name}.truth.json"))).expect("truth");
    serde_json::from_str(&text).expect("json")
}

/// Per episode: (truth, the detectors' pre-labels by source).
async fn detected(app: &TestApp) -> (i64, Vec<(Value, Vec<(String, Value)>)>) {
    let files: Vec<String> = SIM.iter().map(|n| format!("sim/{n}.hdf5")).collect();
    let refs: Vec<&str> = files.iter().map(String::as_str).collect();
    let (p, ids) = common::flows::project_with(app, &refs).await;
    let n = cairn::workflow::detect::work_once(&app.state, Some(p)).await.expect("work");
    let m = cairn::workflow::detect::work_once(&app.state, Some(p)).await.expect("more");
    assert_eq!(n + m, SIM.len(), "every episode claimed once");
    assert_eq!(cairn::workflow::detect::work_once(&app.state, Some(p)).await.expect("again"), 0);
    let mut out = Vec::new();
    for (name, id) in SIM.iter().zip(ids) {
        let rows = app.state.store.episode_prelabels(id).await.expect("prelabels");
        let rows = rows
            .into_iter()
            .map(|r| {
                let mut v: Value = serde_json::from_str(&r.extra).expect("extra");
                v["confidence"] = r.confidence.into();
                v["success"] = r.success.into();
                (r.source, v)
            })
            .collect();
        out.push((truth(name), rows));
    }
    (p, out)
}

fn source<'a>(rows: &'a [(String, Value)], s: &str) -> Option<&'a Value> {
    rows.iter().find(|r| r.0 == s).map(|r| &r.1)
}

#[tokio::test]
async fn detectors_find_the_physics_contacts_phases_and_success() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, eps) = detected(&app).await;
        let (mut events, mut events_ok, mut bounds, mut bounds_ok, mut success_ok) = (0, 0, 0, 0, 0);
        let mut report = Vec::new();
        for (t, rows) in &eps {
            let found: Vec<Value> =
                source(rows, "cairn.contact").and_then(|c| c["events"].as_array().cloned()).unwrap_or_default();
            let mut extra = found.len();
            for e in t["events"].as_array().expect("events") {
                events += 1;
                let want = e["frame"].as_i64().expect("frame");
                let got = found.iter().find(|f| f["type"] == e["type"]).and_then(|f| f["frame"].as_i64());
                extra -= usize::from(got.is_some());
                let ok = got.is_some_and(|g| (g - want).abs() <= 5);
                events_ok += usize::from(ok);
                report.push(format!("{} {}: truth {want}, found {got:?}", t["name"], e["type"]));
            }
            // A detector event the physics does not have counts as a miss.
            events += extra;
            if extra > 0 {
                report.push(format!("{}: events the physics does not have: {found:?}", t["name"]));
            }
            let segs: Vec<Value> =
                source(rows, "cairn.phases").and_then(|c| c["segments"].as_array().cloned()).unwrap_or_default();
            for s in t["segments"].as_array().expect("segments").iter().skip(1) {
                bounds += 1;
                let want = s["start_frame"].as_i64().expect("start");
                let got = segs.iter().find(|f| f["phase"] == s["phase"]).and_then(|f| f["start_frame"].as_i64());
                bounds_ok += usize::from(got.is_some_and(|g| (g - want).abs() <= 3));
                report.push(format!("{} {} starts: truth {want}, found {got:?}", t["name"], s["phase"]));
            }
            let s = source(rows, "cairn.success").expect("a success call for every episode");
            success_ok += usize::from(s["success"] == t["success"]);
            report.push(format!(
                "{} success: truth {}, found {} ({})",
                t["name"], t["success"], s["success"], s["reason"]
            ));
        }
        let ev = events_ok as f64 / events as f64;
        let bd = bounds_ok as f64 / bounds as f64;
        println!(
            "{backend}: events {events_ok}/{events} = {ev:.3}, boundaries {bounds_ok}/{bounds} = {bd:.3}, success {success_ok}/{}\n{}",
            eps.len(),
            report.join("\n")
        );
        assert!(ev >= 0.95, "{backend}: contact events within ±5 frames: {ev:.3}\n{}", report.join("\n"));
        assert!(bd >= 0.90, "{backend}: phase boundaries within ±3 frames: {bd:.3}\n{}", report.join("\n"));
        assert_eq!(success_ok, eps.len(), "{backend}: success of every episode\n{}", report.join("\n"));

        // The place rule: six successes are too few to judge (a reference needs eight), and
        // against each other none of the six places is anywhere near far.
        use cairn::domain::detect::place::{FAR_RATIO, PlacePose, ratios};
        let rows = app.state.store.project_place_poses(p).await.expect("poses");
        let poses: Vec<PlacePose> = rows.iter().map(|r| serde_json::from_str(&r.2).expect("pose")).collect();
        let r = ratios(&poses.iter().collect::<Vec<_>>());
        println!("{backend}: place poses of the successes, in typical distances: {r:.2?}");
        assert_eq!(poses.len(), 6, "{backend}: a place pose per success");
        assert!(r.iter().all(|x| *x < FAR_RATIO / 2.0), "{backend}: {r:?}");
    }
}

/// A truth file's events and segments as an annotation record (the "human" label).
fn record_of(t: &Value) -> Value {
    let segments: Vec<Value> = t["segments"]
        .as_array()
        .expect("segments")
        .iter()
        .map(|s| serde_json::json!({"phase": s["phase"], "start_frame": s["start_frame"], "end_frame": s["end_frame"]}))
        .collect();
    let events: Vec<Value> = t["events"]
        .as_array()
        .expect("events")
        .iter()
        .map(|e| serde_json::json!({"type": e["type"], "frame": e["frame"]}))
        .collect();
    let ok = t["success"].as_bool().expect("success");
    common::flows::record(ok, if ok { 90 } else { 10 }, serde_json::json!({"segments": segments, "events": events}))
}

#[tokio::test]
async fn prelabels_api_fit_from_human_labels_and_evaluate() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, eps) = detected(&app).await;
        let ids: Vec<i64> =
            app.state.store.list_episodes(p, None, 100, 0).await.expect("list").episodes.iter().map(|e| e.id).collect();
        let first = *ids.iter().min().expect("an episode");

        // The API: every pre-label with its source, confidence and the record's fields.
        let lead = app.login("lee").await;
        let r = app.get(&format!("/api/v1/episodes/{first}/prelabels"), &lead).await;
        assert_eq!(r.status.as_u16(), 200, "{backend}");
        let body = r.json();
        let rows = body["prelabels"].as_array().expect("prelabels").clone();
        let sources: Vec<&str> = rows.iter().filter_map(|r| r["source"].as_str()).collect();
        for s in ["cairn.contact", "cairn.phases", "cairn.success"] {
            assert!(sources.contains(&s), "{backend}: {s} in {sources:?}");
        }
        let contact = rows.iter().find(|r| r["source"] == "cairn.contact").expect("contact");
        assert_eq!(contact["judges_success"], false, "{backend}");
        let n = contact["events"].as_array().map(Vec::len);
        assert_eq!(contact["event_confidences"].as_array().map(Vec::len), n, "{backend}: a confidence per event");
        let phases = rows.iter().find(|r| r["source"] == "cairn.phases").expect("phases");
        let segs = phases["segments"].as_array().expect("segments");
        assert_eq!(segs.first().and_then(|s| s["start_frame"].as_i64()), Some(0), "{backend}");
        let frames = eps[0].0["frames"].as_i64().expect("frames");
        assert_eq!(
            segs.last().and_then(|s| s["end_frame"].as_i64()),
            Some(frames),
            "{backend}: the reference timeline"
        );
        // Only the success detector's row is the episode's success pre-label (gate, tier 1, pages).
        let best = app.state.store.prelabel(first).await.expect("best").expect("one");
        assert_eq!(best.source, "cairn.success", "{backend}");
        let ann = app.user("ann", cairn::domain::Role::Annotator).await;
        app.state.store.add_member(p, ann.id, 0).await.expect("member");
        let ann = app.login("ann").await;
        assert_eq!(
            app.get(&format!("/api/v1/episodes/{first}/prelabels"), &ann).await.status.as_u16(),
            403,
            "{backend}: annotators stay blind"
        );

        // Without human labels, `--fit` fits on the episodes; evaluation has nothing to compare.
        let project = app.state.store.project(p).await.expect("project");
        let fitted = cairn::workflow::detect_fit::fit(&app.state, &project, || {}).await.expect("fit");
        assert_eq!((fitted[0].from.as_str(), fitted[0].episodes), ("episodes", SIM.len()), "{backend}");
        assert_eq!(cairn::workflow::detect_fit::evaluate(&app.state, &project).await.expect("eval").episodes, 0);

        // Two annotators label every episode with the physics' answer: consensus final labels.
        let (u1, u2) = (
            app.user("a1", cairn::domain::Role::Annotator).await,
            app.user("a2", cairn::domain::Role::Annotator).await,
        );
        for u in [&u1, &u2] {
            app.state.store.add_member(p, u.id, 0).await.expect("member");
            for _ in 0..ids.len() {
                let a = app.state.store.next_assignment_with(p, u.id, 2, 0).await.expect("next").expect("assignment");
                let i = ids.iter().position(|id| *id == a.episode_id).expect("ours");
                let rec = record_of(&eps[i].0);
                let ok = rec["success"].as_bool().expect("success");
                app.state.store.submit(&a, &rec.to_string(), ok, "[]", 1, 0).await.expect("submit");
            }
        }
        let fitted = cairn::workflow::detect_fit::fit(&app.state, &project, || {}).await.expect("fit");
        assert_eq!((fitted[0].from.as_str(), fitted[0].episodes), ("labels", SIM.len()), "{backend}");
        for &id in &ids {
            cairn::workflow::detect::detect_episode(&app.state, id).await.expect("detect");
        }
        let s = cairn::workflow::detect_fit::evaluate(&app.state, &project).await.expect("eval");
        println!("{backend}: against the labels: {s:?}");
        assert_eq!(s.episodes, SIM.len(), "{backend}");
        assert_eq!(s.events, 24, "{backend}: the physics' events");
        assert!(s.events_within as f64 / s.events as f64 >= 0.95, "{backend}: {s:?}");
        assert!(s.boundaries_within as f64 / s.boundaries as f64 >= 0.90, "{backend}: {s:?}");
        assert_eq!(s.success_right, SIM.len(), "{backend}: {s:?}");
        let stored = app.state.store.phase_model(p, "").await.expect("model").expect("stored");
        assert!(stored.contains("\"fitted_from\":\"labels\""), "{backend}");
    }
}

fn cli(db: &common::TestDb, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_cairn"))
        .arg("--data-dir")
        .arg(db.dir.path())
        .arg("--database-url")
        .arg(&db.url)
        .args(args)
        .env("RUST_LOG", "warn")
        .stdin(std::process::Stdio::null())
        .output()
        .expect("run cairn")
}

#[tokio::test]
async fn cairn_detect_runs_fits_and_evaluates() {
    for db in common::backends().await {
        let ok = |args: &[&str]| {
            let out = cli(&db, args);
            assert!(out.status.success(), "cairn {args:?}: {}", String::from_utf8_lossy(&out.stderr));
            String::from_utf8_lossy(&out.stdout).into_owned()
        };
        ok(&["project", "create", "Sim", "--task-type", "pick-place"]);
        let files: Vec<String> = ["pick_00", "slip_06", "miss_08"]
            .iter()
            .map(|n| common::fixtures().join(format!("sim/{n}.hdf5")).display().to_string())
            .collect();
        let mut args = vec!["ingest", "--project", "Sim", "--batch", "b1"];
        args.extend(files.iter().map(String::as_str));
        ok(&args);
        let out = cli(&db, &["detect", "--project", "Nope"]);
        assert!(!out.status.success(), "an unknown project fails");
        let out = cli(&db, &["detect", "--project", "Sim", "--batch", "b9"]);
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("no episodes in batch \"b9\""),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = ok(&["detect", "--project", "Sim", "--fit", "--evaluate"]);
        assert!(text.contains("phase model: fitted from episodes of 3 episodes"), "{text}");
        assert!(text.contains("detected on 3 episodes of \"Sim\""), "{text}");
        assert!(text.contains("6 contact events on 2, 1 called successful, 0 failed"), "{text}");
        assert!(text.contains("against the human final labels of 0 episodes"), "{text}");
        let store = db.store().await;
        let project = store.project_by_name("Sim").await.expect("project");
        let rows = store.project_detections(project.id).await.expect("rows");
        assert_eq!(rows.iter().filter(|r| r.1 == "cairn.success").count(), 3);
        assert_eq!(
            rows.iter().filter(|r| r.1 == "cairn.success" && r.3).count(),
            1,
            "pick_00 succeeded, the others not"
        );
    }
}

/// The benchmark of `docs/benchmarks.md` (not run by default: it prints numbers):
/// `cargo test --test detect bench -- --ignored --nocapture`. Run time of the episode checks
/// and of the detectors per minute of episode, on one core (the blocking functions the
/// workers run, media already opened), with the accuracy on the simulated set.
#[tokio::test]
#[ignore = "a benchmark: prints figures"]
async fn bench_checks_and_detectors_per_minute_of_episode() {
    let app = TestApp::new(common::sqlite()).await;
    let (p, eps) = detected(&app).await;
    let project = app.state.store.project(p).await.expect("project");
    let setup = cairn::workflow::detect::setup(&app.state, &project).await.expect("setup");
    let thresholds = cairn::domain::protocol_spec::Protocol::for_task(project.task_type).checks;
    let ids: Vec<i64> =
        app.state.store.list_episodes(p, None, 100, 0).await.expect("list").episodes.iter().map(|e| e.id).collect();
    let mut medias = Vec::new();
    let mut seconds = 0.0;
    for id in ids {
        let d = app.state.episode(id).await.expect("episode");
        seconds += d.episode.duration_ns as f64 / 1e9;
        medias.push(app.state.episodes.media(&d).await.expect("media"));
    }
    let rounds = 20;
    let (mut checks, mut detect) = (std::time::Duration::ZERO, std::time::Duration::ZERO);
    for _ in 0..rounds {
        for m in &medias {
            let t = std::time::Instant::now();
            cairn::workflow::checks::run(m, &thresholds).expect("checks");
            checks += t.elapsed();
            let t = std::time::Instant::now();
            cairn::workflow::detect::run(m, &setup).expect("detect");
            detect += t.elapsed();
        }
    }
    let minutes = seconds * rounds as f64 / 60.0;
    let per = |d: std::time::Duration| d.as_secs_f64() * 1000.0 / minutes;
    println!(
        "{} episodes, {seconds:.1} s of episode (30 fps camera 48×36, wrench 500 Hz, joints and gripper 100 Hz), {rounds} rounds:\n  checks: {:.1} ms per minute of episode\n  detectors: {:.1} ms per minute of episode\n  together: {:.1} ms per minute of episode (target < 1000)",
        eps.len(),
        per(checks),
        per(detect),
        per(checks + detect)
    );
}

#[tokio::test]
async fn a_bimanual_aloha_file_gets_events_per_arm() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let lee = app.user("lee", cairn::domain::Role::Lead).await;
        let p = app
            .state
            .store
            .create_project("Arms", cairn::domain::TaskType::Bimanual, Some(lee.id), 0)
            .await
            .expect("p");
        let id = common::ingest_fixture(&app, p.id, "b", "sim/aloha_bimanual_10.hdf5").await;
        let d = cairn::workflow::detect::detect_episode(&app.state, id).await.expect("detect");
        let t = truth("aloha_bimanual_10");
        let want = t["events"].as_array().expect("events");
        assert_eq!(d.events.len(), want.len(), "{backend}: {:?}", d.events);
        for e in want {
            let arm = e["arm"].as_str().map(str::to_owned);
            let got = d.events.iter().find(|(x, _)| x.kind == e["type"].as_str().unwrap_or("") && x.arm == arm);
            let frame = e["frame"].as_i64().expect("frame");
            assert!(got.is_some_and(|(x, _)| (x.frame - frame).abs() <= 5), "{backend}: {e} vs {got:?}");
        }
        assert_eq!(d.success.success, t["success"].as_bool().expect("success"), "{backend}: {}", d.success.reason);
        assert!(d.success.reason.starts_with("right arm"), "{backend}: {}", d.success.reason);
        let lanes: Vec<Option<&str>> = d.segments.iter().map(|s| s.0.arm.as_deref()).collect();
        assert!(lanes.contains(&Some("left")) && lanes.contains(&Some("right")), "{backend}: a lane per arm");
    }
}

#[tokio::test]
async fn detector_parameters_live_in_the_protocol_and_bad_ones_name_their_field() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let lee = app.user("lee", cairn::domain::Role::Lead).await;
        let ins = app
            .state
            .store
            .create_project("Ins", cairn::domain::TaskType::Insertion, Some(lee.id), 0)
            .await
            .expect("p");
        let pick = app
            .state
            .store
            .create_project("Pick", cairn::domain::TaskType::PickPlace, Some(lee.id), 0)
            .await
            .expect("p");
        let lead = app.login("lee").await;
        let v1 = app.get(&format!("/api/v1/projects/{}/protocol", ins.id), &lead).await.json();
        let d = &v1["protocol"]["detectors"];
        assert_eq!(
            (d["force_onset_n"].as_f64(), d["force_stable_samples"].as_i64()),
            (Some(0.5), Some(20)),
            "{backend}: insertion"
        );
        assert_eq!(d["suggestions_for_annotators"], false, "{backend}: blind by default");
        let url = format!("/api/v1/projects/{}/protocol", pick.id);
        let v1 = app.get(&url, &lead).await.json();
        assert_eq!(v1["protocol"]["detectors"]["force_onset_n"].as_f64(), Some(2.0), "{backend}");
        for (field, value) in [
            ("savgol_window", serde_json::json!(8)),
            ("force_release_n", serde_json::json!(-1.0)),
            ("force_stable_samples", serde_json::json!(0)),
        ] {
            let mut bad = v1["protocol"].clone();
            bad["detectors"][field] = value;
            let r = app.call(axum::http::Method::PUT, &url, &lead, Some(bad)).await;
            assert_eq!(
                (r.status.as_u16(), r.json()["error"]["field"].as_str()),
                (422, Some(format!("detectors.{field}").as_str())),
                "{backend}"
            );
        }
        let mut unknown = v1["protocol"].clone();
        unknown["detectors"]["threshold"] = serde_json::json!(1);
        assert_eq!(
            app.call(axum::http::Method::PUT, &url, &lead, Some(unknown)).await.status.as_u16() / 100,
            4,
            "{backend}"
        );
        // A protocol saved without the field (as before detectors existed) reads as the task type's defaults.
        let mut old = v1["protocol"].clone();
        old.as_object_mut().expect("object").remove("detectors");
        let r = app.call(axum::http::Method::PUT, &url, &lead, Some(old)).await;
        assert_eq!(r.status.as_u16(), 201, "{backend}: {}", r.text());
        let project = app.state.store.project(pick.id).await.expect("project");
        let setup = cairn::workflow::detect::setup(&app.state, &project).await.expect("setup");
        assert_eq!(setup.params, cairn::domain::detect::DetectorParams::default(), "{backend}");
        assert_eq!(setup.models[0].fitted_from, "defaults", "{backend}");
    }
}

#[tokio::test]
async fn every_format_fixture_gets_a_result_without_failing() {
    let app = TestApp::new(common::sqlite()).await;
    let files = [
        "native.hdf5",
        "aloha_raw.hdf5",
        "aloha_jpeg.hdf5",
        "flat.hdf5",
        "flat_ns.hdf5",
        "robomimic.hdf5",
        "faults.hdf5",
    ];
    let (p, ids) = common::flows::project_with(&app, &files).await;
    for (f, id) in files.iter().zip(&ids) {
        let d = cairn::workflow::detect::detect_episode(&app.state, *id).await.unwrap_or_else(|e| panic!("{f}: {e}"));
        let frames = app.state.episode(*id).await.expect("episode").episode.frame_count;
        // The phases tile the reference timeline, in the protocol's order.
        let segs: Vec<_> = d.segments.iter().map(|s| &s.0).collect();
        assert_eq!(segs.first().map(|s| s.start_frame), Some(0), "{f}");
        assert_eq!(segs.last().map(|s| s.end_frame), Some(frames), "{f}");
        assert!(segs.windows(2).all(|w| w[0].end_frame == w[1].start_frame), "{f}: {segs:?}");
        assert!(d.events.iter().all(|e| (0..frames).contains(&e.0.frame)), "{f}");
        assert!((0.0..=1.0).contains(&d.success.confidence), "{f}");
    }
    assert_eq!(
        app.state.store.detect_progress(p, cairn::domain::detect::DETECT_VERSION).await.expect("progress").done,
        files.len() as i64
    );
}

/// The phase model fitted from labels, evaluated out of sample: for each simulated episode,
/// fit on the other eight episodes' physics segments, decode the ninth.
#[tokio::test]
async fn phases_fitted_from_labels_hold_out_of_sample() {
    use cairn::domain::detect::hmm::{PhaseModel, runs};
    let app = TestApp::new(common::sqlite()).await;
    let (p, eps) = detected(&app).await;
    let ids: Vec<i64> =
        app.state.store.list_episodes(p, None, 100, 0).await.expect("list").episodes.iter().map(|e| e.id).collect();
    let phases: Vec<String> = ["reach", "grasp", "transport", "place"].iter().map(|s| (*s).to_owned()).collect();
    let mut data = Vec::new();
    for (id, (t, _)) in ids.iter().zip(&eps) {
        let d = cairn::workflow::detect::detect_episode(&app.state, *id).await.expect("detect");
        let frames = d.features[0].1.clone();
        let mut states = vec![0usize; frames.len()];
        for s in t["segments"].as_array().expect("segments") {
            let k = phases.iter().position(|p| s["phase"] == p.as_str()).expect("phase");
            let a = s["start_frame"].as_u64().expect("start") as usize;
            for x in states.iter_mut().skip(a) {
                *x = k;
            }
        }
        data.push((frames, states, t.clone()));
    }
    let (mut bounds, mut ok) = (0, 0);
    for held in 0..data.len() {
        let train: Vec<_> =
            data.iter().enumerate().filter(|(i, _)| *i != held).map(|(_, d)| (d.0.clone(), d.1.clone())).collect();
        let model = PhaseModel::estimate(&PhaseModel::defaults(&phases), &train, "labels");
        let lane = runs(&model.viterbi(&data[held].0));
        for s in data[held].2["segments"].as_array().expect("segments").iter().skip(1) {
            bounds += 1;
            let want = s["start_frame"].as_i64().expect("start");
            let got = lane.iter().find(|r| s["phase"] == phases[r.0].as_str()).map(|r| r.1);
            ok += usize::from(got.is_some_and(|g| (g - want).abs() <= 3));
        }
    }
    println!("leave-one-out: {ok}/{bounds} boundaries within ±3 frames");
    assert!(ok as f64 / bounds as f64 >= 0.90, "{ok}/{bounds}");
}

/// The demo's own answer for one plan: the instants (s) its scene starts and stops holding the
/// cube (`Plan::state`'s `held`, the generator's truth), scanned in 1 ms steps.
fn demo_held(plan: &cairn::demo::Plan) -> Option<(f64, f64)> {
    let steps = (plan.seconds * 1000.0) as usize;
    let held: Vec<bool> = (0..=steps).map(|i| plan.state(i as f64 / 1000.0).held).collect();
    let start = held.iter().position(|h| *h)?;
    let end = held.iter().skip(start).position(|h| !*h).map_or(steps, |n| start + n);
    Some((start as f64 / 1000.0, end as f64 / 1000.0))
}

/// Episodes as `cairn demo` writes them (a 500 Hz wrench, a 100 Hz gripper width, no gripper
/// command): the contact events land on the scene's own contact window, within the protocol's
/// ±5 frames, at the demo's default length and at the browser tests' 3 s; the missed grasp
/// (fingers closed on nothing, the table brushed at 0.6 N) gets none.
#[tokio::test]
async fn demo_episodes_get_their_contact_events() {
    use cairn::demo::{Outcome, Plan};
    let tmp = tempfile::tempdir().expect("tmp");
    let mut plans = Vec::new();
    for (i, seconds) in [3.0, 8.0].into_iter().enumerate() {
        for (j, (outcome, phases)) in [
            (Outcome::Success, [0.25, 0.42, 0.75]),
            (Outcome::Success, [0.23, 0.44, 0.73]),
            (Outcome::MissedGrasp, [0.27, 0.41, 0.77]),
        ]
        .into_iter()
        .enumerate()
        {
            let seed = (i * 3 + j + 1) as u64;
            let plan = Plan {
                seed,
                seconds,
                outcome,
                colour: ("red", [210, 40, 40]),
                start: (0.3, 0.45),
                target: (0.72, 0.55),
                phases,
            };
            let written = tmp.path().join(format!("w{seed}.hdf5"));
            cairn::demo::write_episode(&written, &plan, 96, 72, 1).expect("demo episode");
            // A copy is a new inode: this process's HDF5 lock on the written one does not
            // stop the parser child.
            let file = tmp.path().join(format!("demo_{seed}.hdf5"));
            std::fs::copy(&written, &file).expect("copy");
            plans.push((plan, file));
        }
    }
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let p = app.state.store.create_project("Demo", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
        for (plan, file) in &plans {
            let req = common::ingest_request(p.id, file.clone());
            let id = match app.state.ingestor.ingest(req, |_| {}).await.expect("ingest") {
                cairn::ingest::pipeline::Outcome::Ingested { episode_id, .. } => episode_id,
                other => panic!("{other:?}"),
            };
            let d = cairn::workflow::detect::detect_episode(&app.state, id).await.expect("detect");
            let what = format!("{backend}: {}-s {:?} (seed {}): {:?}", plan.seconds, plan.outcome, plan.seed, d.events);
            let frame = |kind: &str| d.events.iter().find(|e| e.0.kind == kind).map(|e| e.0.frame);
            match demo_held(plan) {
                None => assert!(d.events.is_empty(), "{what}: nothing held, nothing detected"),
                Some((from, until)) => {
                    let (contact, release) =
                        ((from * cairn::demo::FPS).round() as i64, (until * cairn::demo::FPS).round() as i64);
                    let first = frame("first_contact").unwrap_or_else(|| panic!("{what}: no first contact"));
                    assert!((first - contact).abs() <= 5, "{what}: first contact {first}, the scene's {contact}");
                    let rel = frame("release").unwrap_or_else(|| panic!("{what}: no release"));
                    assert!((rel - release).abs() <= 5, "{what}: release {rel}, the scene's {release}");
                    let stable = frame("stable_grasp").unwrap_or_else(|| panic!("{what}: no stable grasp"));
                    assert!(first <= stable && stable < rel, "{what}: the stable grasp inside the hold");
                    println!("{what}: scene contact {contact}, release {release}");
                }
            }
        }
    }
}

/// The annotate page's suggestions: for the assignee, only with the protocol's flag on, the
/// stored detector rows as they are (the reviewer's `/prelabels` is the reference), events of
/// the protocol's types only; blind (403) with the flag off; nothing for another annotator.
#[tokio::test]
async fn suggestions_are_the_stored_detections_only_when_the_protocol_shows_them() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, _) = detected(&app).await;
        let ann = app.user("ann", cairn::domain::Role::Annotator).await;
        let other = app.user("other", cairn::domain::Role::Annotator).await;
        for u in [&ann, &other] {
            app.state.store.add_member(p, u.id, 0).await.expect("member");
        }
        let a = app.state.store.next_assignment_with(p, ann.id, 2, 0).await.expect("next").expect("assignment");
        let (lead, ann, other) = (app.login("lee").await, app.login("ann").await, app.login("other").await);
        let path = format!("/api/v1/assignments/{}/suggestions", a.id);
        let r = app.get(&path, &ann).await;
        assert_eq!(r.status.as_u16(), 403, "{backend}: blind by default: {}", r.text());
        assert!(r.text().contains("suggestions_for_annotators"), "{backend}: the refusal names the flag");

        // The lead turns them on, and leaves stable grasps out of the protocol's events.
        let url = format!("/api/v1/projects/{p}/protocol");
        let mut protocol = app.get(&url, &lead).await.json()["protocol"].clone();
        protocol["detectors"]["suggestions_for_annotators"] = serde_json::json!(true);
        protocol["events"] = serde_json::json!(["first_contact", "release"]);
        let r = app.call(axum::http::Method::PUT, &url, &lead, Some(protocol.clone())).await;
        assert_eq!(r.status.as_u16(), 201, "{backend}: {}", r.text());
        let got = app.get(&path, &ann).await;
        assert_eq!(got.status.as_u16(), 200, "{backend}: {}", got.text());
        let got = got.json();
        let rows = app.get(&format!("/api/v1/episodes/{}/prelabels", a.episode_id), &lead).await.json();
        let row = |s: &str| rows["prelabels"].as_array().and_then(|r| r.iter().find(|x| x["source"] == s)).cloned();
        let contact = row("cairn.contact").expect("contact row");
        let want: Vec<(Value, Value, Value)> = contact["events"]
            .as_array()
            .expect("events")
            .iter()
            .zip(contact["event_confidences"].as_array().expect("confidences"))
            .filter(|(e, _)| e["type"] != "stable_grasp")
            .map(|(e, c)| (e["type"].clone(), e["frame"].clone(), c.clone()))
            .collect();
        let have: Vec<(Value, Value, Value)> = got["events"]
            .as_array()
            .expect("events")
            .iter()
            .map(|e| (e["type"].clone(), e["frame"].clone(), e["confidence"].clone()))
            .collect();
        assert!(!want.is_empty(), "{backend}: the detectors found events");
        assert_eq!(have, want, "{backend}");
        let phases = row("cairn.phases").expect("phases row");
        let starts = |v: &Value, key: &str| -> Vec<(Value, Value)> {
            v[key]
                .as_array()
                .expect("segments")
                .iter()
                .map(|s| (s["phase"].clone(), s["start_frame"].clone()))
                .collect()
        };
        assert_eq!(starts(&got, "segments"), starts(&phases, "segments"), "{backend}");
        let success = row("cairn.success").expect("success row");
        if success["judges_success"] == true {
            assert_eq!(got["success"]["success"], success["success"], "{backend}");
            assert_eq!(got["success"]["source"], "cairn.success", "{backend}");
        } else {
            assert!(got["success"].is_null(), "{backend}: an unjudged call is no hint");
        }
        assert_eq!(app.get(&path, &other).await.status.as_u16(), 404, "{backend}: not their assignment");
        assert_eq!(app.get(&path, &lead).await.status.as_u16(), 404, "{backend}: nor the lead's");

        protocol["detectors"]["suggestions_for_annotators"] = serde_json::json!(false);
        let r = app.call(axum::http::Method::PUT, &url, &lead, Some(protocol)).await;
        assert_eq!(r.status.as_u16(), 201, "{backend}");
        assert_eq!(app.get(&path, &ann).await.status.as_u16(), 403, "{backend}: blind again");
    }
}
