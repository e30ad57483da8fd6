//! The built-in detectors on the simulated scenes beyond pick-and-place (tests/fixtures/
//! make_sim_insert.py, make_sim.py): a peg-in-hole insertion under the insertion task type's
//! parameters (0.5 N onset, 20-sample stable window) against the physics' contact times, and
//! the bimanual ALOHA file's phases per arm lane against the physics' per-arm phases. The
//! truth files come from the simulation's contacts, never from the detectors. Every backend.

mod common;

use cairn::domain::TaskType;
use common::TestApp;
use serde_json::Value;

const INSERTIONS: [&str; 6] = ["insert_00", "insert_01", "insert_02", "insert_03", "insert_04", "insert_05"];

fn truth(name: &str) -> Value {
    let text = std::fs::read_to_string(common::fixtures().join(format!("sim/{name}.truth.json"))).expect("truth");
    serde_json::from_str(&text).expect("json")
}

/// A project of `task` with `files` ingested and the detectors run: the episode ids.
async fn detected(app: &TestApp, task: TaskType, files: &[&str]) -> (i64, Vec<i64>) {
    let lee = app.user("lee", cairn::domain::Role::Lead).await;
    let p = app.state.store.create_project("Sim", task, Some(lee.id), 0).await.expect("project").id;
    let mut ids = Vec::new();
    for f in files {
        ids.push(common::ingest_fixture(app, p, "b", &format!("sim/{f}.hdf5")).await);
    }
    let mut claimed = 0;
    loop {
        let n = cairn::workflow::detect::work_once(&app.state, Some(p)).await.expect("work");
        if n == 0 {
            break;
        }
        claimed += n;
    }
    assert_eq!(claimed, files.len(), "every episode claimed once");
    (p, ids)
}

/// The stored `source` row's `extra` JSON of an episode.
async fn row(app: &TestApp, episode: i64, source: &str) -> Option<Value> {
    let rows = app.state.store.episode_prelabels(episode).await.expect("prelabels");
    rows.into_iter().find(|r| r.source == source).map(|r| serde_json::from_str(&r.extra).expect("extra"))
}

#[tokio::test]
async fn insertion_contacts_match_the_physics_with_the_insertion_parameters() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ids) = detected(&app, TaskType::Insertion, &INSERTIONS).await;
        // The parameters are the insertion task type's, not the pick-place defaults.
        let project = app.state.store.project(p).await.expect("project");
        let setup = cairn::workflow::detect::setup(&app.state, &project).await.expect("setup");
        assert_eq!((setup.params.force_onset_n, setup.params.force_stable_samples), (0.5, 20), "{backend}");
        let (mut events, mut within) = (0, 0);
        let mut report = Vec::new();
        for (name, id) in INSERTIONS.iter().zip(&ids) {
            let t = truth(name);
            let found: Vec<Value> =
                row(&app, *id, "cairn.contact").await.and_then(|c| c["events"].as_array().cloned()).unwrap_or_default();
            let mut extra = found.len();
            for e in t["events"].as_array().expect("events") {
                events += 1;
                let want = e["frame"].as_i64().expect("frame");
                let got = found.iter().find(|f| f["type"] == e["type"]).and_then(|f| f["frame"].as_i64());
                extra -= usize::from(got.is_some());
                within += usize::from(got.is_some_and(|g| (g - want).abs() <= 5));
                report.push(format!("{name} {}: physics {want}, detector {got:?}", e["type"]));
            }
            // A detector event the physics does not have counts as a miss.
            events += extra;
            if extra > 0 {
                report.push(format!("{name}: events the physics does not have: {found:?}"));
            }
        }
        let share = within as f64 / events as f64;
        println!("{backend}: insertion events {within}/{events} = {share:.3}\n{}", report.join("\n"));
        assert_eq!(events, 18, "{backend}: three events per episode\n{}", report.join("\n"));
        assert!(share >= 0.95, "{backend}: insertion events within ±5 frames: {share:.3}\n{}", report.join("\n"));

        // The same episodes under the pick-place defaults (2.0 N, 10 samples): the pressed
        // peg holds 0.75–1.5 N, so only the landing's spike crosses 2 N and the stable contact
        // and release go unfound. The insertion parameters are what make the figure above.
        let mut pick = setup.clone();
        pick.params = cairn::domain::detect::DetectorParams::default();
        let mut default_within = 0;
        for (name, id) in INSERTIONS.iter().zip(&ids) {
            let detail = app.state.episode(*id).await.expect("episode");
            let media = app.state.episodes.media(&detail).await.expect("media");
            let d = cairn::workflow::detect::run(&media, &pick).expect("run");
            for e in truth(name)["events"].as_array().expect("events") {
                let want = e["frame"].as_i64().expect("frame");
                let got = d.events.iter().find(|(x, _)| x.kind == e["type"].as_str().expect("type")).map(|x| x.0.frame);
                default_within += usize::from(got.is_some_and(|g| (g - want).abs() <= 5));
            }
        }
        println!("{backend}: under the pick-place defaults {default_within}/18");
        assert!(default_within <= 6, "{backend}: the defaults find at most the first contacts: {default_within}");
    }
}

const ALOHA: [&str; 3] = ["aloha_bimanual_10", "aloha_bimanual_11", "aloha_bimanual_12"];

/// Per-arm phases on the ALOHA files (each arm one simulated pick, some slipping; no wrench,
/// the gripper normalized, the servos' efforts with noise): under a bimanual protocol whose phases are the pick's (reach,
/// grasp, transport, place), every arm lane's boundaries against the physics' (first contact,
/// lift-off, touch-down on the tray), ±3 rows of the 50 Hz timeline.
#[tokio::test]
async fn bimanual_phases_per_arm_lane_match_the_physics() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let lee = app.user("lee", cairn::domain::Role::Lead).await;
        let p = app.state.store.create_project("Arms", TaskType::Bimanual, Some(lee.id), 0).await.expect("p").id;
        let lead = app.login("lee").await;
        let url = format!("/api/v1/projects/{p}/protocol");
        let mut body = app.get(&url, &lead).await.json()["protocol"].clone();
        body["phases"] = serde_json::json!(["reach", "grasp", "transport", "place"]);
        let r = app.call(axum::http::Method::PUT, &url, &lead, Some(body)).await;
        assert_eq!(r.status, 201, "{backend}: {}", r.text());
        let mut ids = Vec::new();
        for f in ALOHA {
            ids.push(common::ingest_fixture(&app, p, "b", &format!("sim/{f}.hdf5")).await);
        }
        while cairn::workflow::detect::work_once(&app.state, Some(p)).await.expect("work") > 0 {}
        let (mut bounds, mut within) = (0, 0);
        let mut lanes_seen = std::collections::BTreeSet::new();
        // Per phase: (boundaries, within ±3 rows, within ±5 rows = 100 ms).
        let mut per_phase: std::collections::BTreeMap<String, (usize, usize, usize)> = Default::default();
        let mut report = Vec::new();
        for (name, id) in ALOHA.iter().zip(&ids) {
            let t = truth(name);
            let found: Vec<Value> = row(&app, *id, "cairn.phases")
                .await
                .and_then(|c| c["segments"].as_array().cloned())
                .unwrap_or_default();
            for arm in ["left", "right"] {
                let mine: Vec<&Value> =
                    t["segments"].as_array().expect("segments").iter().filter(|s| s["arm"] == arm).collect();
                assert!(mine.len() >= 3, "{name} {arm}: the physics' phases");
                for s in mine.iter().skip(1) {
                    bounds += 1;
                    let want = s["start_frame"].as_i64().expect("start");
                    let got = found
                        .iter()
                        .find(|f| f["phase"] == s["phase"] && f["arm"] == arm)
                        .and_then(|f| f["start_frame"].as_i64());
                    lanes_seen.insert(arm);
                    within += usize::from(got.is_some_and(|g| (g - want).abs() <= 3));
                    let phase = s["phase"].as_str().expect("phase").to_owned();
                    let tally = per_phase.entry(phase).or_insert((0, 0, 0));
                    tally.0 += 1;
                    tally.1 += usize::from(got.is_some_and(|g| (g - want).abs() <= 3));
                    tally.2 += usize::from(got.is_some_and(|g| (g - want).abs() <= 5));
                    report.push(format!("{name} {arm} {} starts: physics {want}, detector {got:?}", s["phase"]));
                }
            }
        }
        let share = within as f64 / bounds as f64;
        println!("{backend}: bimanual boundaries per lane {within}/{bounds} = {share:.3}\n{}", report.join("\n"));
        assert_eq!(lanes_seen.len(), 2, "{backend}: both lanes");
        assert_eq!(bounds, 16, "{backend}: 3 per arm that placed, 2 per arm that slipped");

        // Fitted from labels, out of sample: for each file, the model fitted on the other
        // files' lanes (both arms, the physics' segments as the labels), decoding its lanes.
        use cairn::domain::detect::hmm::{PhaseModel, runs};
        let phases: Vec<String> = ["reach", "grasp", "transport", "place"].iter().map(|s| (*s).to_owned()).collect();
        let mut lanes = Vec::new();
        for (name, id) in ALOHA.iter().zip(&ids) {
            let d = cairn::workflow::detect::detect_episode(&app.state, *id).await.expect("detect");
            let t = truth(name);
            for (arm, frames) in &d.features {
                let arm = arm.clone().expect("a lane per arm");
                let mut states = vec![0usize; frames.len()];
                let mut starts = Vec::new();
                for s in t["segments"].as_array().expect("segments").iter().filter(|s| s["arm"] == arm.as_str()) {
                    let k = phases.iter().position(|p| s["phase"] == p.as_str()).expect("phase");
                    let a = s["start_frame"].as_u64().expect("start") as usize;
                    for x in states.iter_mut().skip(a) {
                        *x = k;
                    }
                    starts.push((k, a as i64));
                }
                lanes.push((*name, arm, frames.clone(), states, starts));
            }
        }
        let (mut fb, mut fok) = (0, 0);
        for held in ALOHA {
            let train: Vec<_> = lanes.iter().filter(|l| l.0 != held).map(|l| (l.2.clone(), l.3.clone())).collect();
            let model = PhaseModel::estimate(&PhaseModel::defaults(&phases), &train, "labels");
            for l in lanes.iter().filter(|l| l.0 == held) {
                let decoded = runs(&model.viterbi(&l.2));
                for &(k, want) in l.4.iter().skip(1) {
                    fb += 1;
                    let got = decoded.iter().find(|r| r.0 == k).map(|r| r.1);
                    fok += usize::from(got.is_some_and(|g| (g - want).abs() <= 3));
                    report.push(format!("fitted, {} {} {}: physics {want}, detector {got:?}", l.0, l.1, phases[k]));
                }
            }
        }
        println!("{backend}: per phase {per_phase:?}; fitted out of sample {fok}/{fb}\n{}", report.join("\n"));
        // The ≥ 90% target (docs/detectors.md). ALOHA has no wrist sensor: the lift-off and the
        // touch-down on the tray while held come from the joints' efforts (the load the arm
        // carries beyond its own dynamics); without them (the files before they had
        // `effort`) the figure was 10/16, place 0/4 (+26 to +28 rows, where the gripper opens).
        let all = |s: &str| per_phase.get(s).copied().unwrap_or_default();
        assert_eq!(all("grasp"), (6, 6, 6), "{backend}: every grasp start within ±3 rows");
        assert_eq!(all("transport"), (6, 6, 6), "{backend}: every lift-off within ±3 rows");
        assert_eq!(all("place"), (4, 4, 4), "{backend}: every touch-down within ±3 rows");
        assert!(share >= 0.9, "{backend}: boundaries within ±3 rows: {share:.3}\n{}", report.join("\n"));
        assert!(fok * 10 >= fb * 9, "{backend}: fitted out of sample {fok}/{fb}");
    }
}

/// The demo episodes' phases (`cairn demo`: a 500 Hz wrench that feels part of the grip and the
/// cube's weight while it is lifted, a 100 Hz width, no gripper command) against the scene's
/// own phase changes, with the default model: the figure of `docs/detectors.md` ("Phases on the
/// demo episodes"). 0/18 before the demo's wrench showed lift-off and set-down and the opening
/// level was left out without a command.
#[tokio::test]
async fn demo_phases_against_the_scenes_own() {
    use cairn::demo::{Outcome, Plan};
    let tmp = tempfile::tempdir().expect("tmp");
    let app = TestApp::new(common::sqlite()).await;
    let p = app.state.store.create_project("Demo", TaskType::PickPlace, None, 0).await.expect("p").id;
    let (mut bounds, mut within) = (0, 0);
    let mut report = Vec::new();
    for (i, seconds) in [3.0, 8.0].into_iter().enumerate() {
        for (j, phases) in [[0.25, 0.42, 0.75], [0.23, 0.44, 0.73], [0.3, 0.5, 0.7]].into_iter().enumerate() {
            let seed = (i * 3 + j + 1) as u64;
            let plan = Plan {
                seed,
                seconds,
                outcome: Outcome::Success,
                colour: ("red", [210, 40, 40]),
                start: (0.3, 0.45),
                target: (0.72, 0.55),
                phases,
            };
            let written = tmp.path().join(format!("w{seed}.hdf5"));
            cairn::demo::write_episode(&written, &plan, 96, 72, 1).expect("demo episode");
            let file = tmp.path().join(format!("demo_{seed}.hdf5"));
            std::fs::copy(&written, &file).expect("copy");
            let req = common::ingest_request(p, file);
            let id = match app.state.ingestor.ingest(req, |_| {}).await.expect("ingest") {
                cairn::ingest::pipeline::Outcome::Ingested { episode_id, .. } => episode_id,
                other => panic!("{other:?}"),
            };
            let d = cairn::workflow::detect::detect_episode(&app.state, id).await.expect("detect");
            // The scene's boundaries as the simulated set's truth defines them: first contact
            // (the demo's grasp phase starts with the descent, before it), lift-off (the plan's
            // transport start) and touch-down (its place start).
            let contact = (0..=(seconds * 1000.0) as usize)
                .find(|&ms| plan.state(ms as f64 / 1000.0).held)
                .map(|ms| ms as f64 / 1000.0)
                .expect("held");
            let starts = [contact / seconds, phases[1], phases[2]];
            for (phase, frac) in ["grasp", "transport", "place"].into_iter().zip(starts) {
                bounds += 1;
                let want = (frac * seconds * cairn::demo::FPS).round() as i64;
                let got = d.segments.iter().find(|s| s.0.phase == phase).map(|s| s.0.start_frame);
                within += usize::from(got.is_some_and(|g| (g - want).abs() <= 3));
                report.push(format!("{seconds}-s seed {seed} {phase}: scene {want}, detector {got:?}"));
            }
        }
    }
    println!("demo phases: {within}/{bounds} within ±3 frames\n{}", report.join("\n"));
    assert!(within * 10 >= bounds * 9, "demo phases: {within}/{bounds} within ±3 frames\n{}", report.join("\n"));
}

/// The demo project's episodes as `cairn demo` plans them (12 of 8 s in three batches of four;
/// batch `demo-b` holds the cube set down beside the tray, `Outcome::Misplaced`), ingested in
/// reverse, so that the misplaced episode is detected before the rest of its batch and is
/// judged when the batch has grown (the re-judge, not only the first verdict). The signals
/// alone call the misplaced one a success; its place pose (the joints at the release) against
/// the batch's makes it a failure. Every other episode keeps the signals' own call.
#[tokio::test]
async fn the_demos_misplaced_cube_is_a_failure_by_its_place_pose() {
    use cairn::demo::Outcome;
    let tmp = tempfile::tempdir().expect("tmp");
    let size = cairn::cli::demo::DemoSize { episodes: 12, seconds: 8.0, cameras: 1 };
    let mut files = Vec::new();
    for (i, (batch, plan)) in cairn::cli::demo::plans(size).into_iter().enumerate() {
        let written = tmp.path().join(format!("w{i}.hdf5"));
        cairn::demo::write_episode(&written, &plan, 96, 72, 1).expect("demo episode");
        let file = tmp.path().join(format!("episode_{i}.hdf5"));
        std::fs::copy(&written, &file).expect("copy");
        files.push((batch, plan.outcome, file));
    }
    assert_eq!(files.iter().filter(|f| f.1 == Outcome::Misplaced).count(), 1, "the demo has one misplaced cube");
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let p = app.state.store.create_project("Demo", TaskType::PickPlace, None, 0).await.expect("p").id;
        let mut ids = Vec::new();
        for (batch, outcome, file) in files.iter().rev() {
            let req =
                cairn::ingest::pipeline::Request { batch: batch.clone(), ..common::ingest_request(p, file.clone()) };
            let id = match app.state.ingestor.ingest(req, |_| {}).await.expect("ingest") {
                cairn::ingest::pipeline::Outcome::Ingested { episode_id, .. } => episode_id,
                other => panic!("{other:?}"),
            };
            ids.push((id, *outcome, batch.clone()));
        }
        while cairn::workflow::detect::work_once(&app.state, Some(p)).await.expect("work") > 0 {}
        for (id, outcome, batch) in &ids {
            let rows = app.state.store.episode_prelabels(*id).await.expect("prelabels");
            let r = rows.iter().find(|r| r.source == "cairn.success").expect("success row");
            let x: Value = serde_json::from_str(&r.extra).expect("extra");
            let what = format!("{backend}: {batch} episode {id} {outcome:?}: {} ({})", r.success, x["reason"]);
            // Every detector row carries the same call.
            assert!(rows.iter().filter(|r| r.source.starts_with("cairn.")).all(|x| x.success == r.success), "{what}");
            match outcome {
                Outcome::Misplaced => {
                    assert_eq!(x["signals"]["success"], true, "{what}: the signals alone call it a success");
                    assert!(!r.success, "{what}: set down beside the tray");
                    assert!(r.judges_success && r.confidence < 0.9, "{what}: judged, below tier 1");
                    assert!(x["reason"].as_str().is_some_and(|s| s.contains("set down far")), "{what}");
                }
                _ => {
                    assert_eq!(x["reason"], x["signals"]["reason"], "{what}: the signals' own call");
                    assert_eq!(Value::from(r.success), x["signals"]["success"], "{what}");
                    if *outcome == Outcome::Success {
                        assert!(r.success, "{what}");
                    }
                }
            }
            println!("{what}");
        }
        // Every place pose against the project's usual one: the misplaced episode alone is far.
        use cairn::domain::detect::place::{FAR_RATIO, PlacePose, ratios};
        let rows = app.state.store.project_place_poses(p).await.expect("poses");
        let poses: Vec<PlacePose> = rows.iter().map(|r| serde_json::from_str(&r.2).expect("pose")).collect();
        let r = ratios(&poses.iter().collect::<Vec<_>>());
        let misplaced = ids.iter().find(|i| i.1 == Outcome::Misplaced).expect("misplaced").0;
        println!("{backend}: place poses {:?}: {r:.2?}", rows.iter().map(|r| r.0).collect::<Vec<_>>());
        for (row, ratio) in rows.iter().zip(&r) {
            assert_eq!(*ratio > FAR_RATIO, row.0 == misplaced, "{backend}: episode {} at {ratio:.2}", row.0);
        }
    }
}
