//! A lead's corrections to what the checks read (issue 11): a clock offset applied to a camera
//! or a stream moves its stamps in the alignment every reader sees, is audited and reverted;
//! joint limits a project configures per robot are what the `joint_limit` check holds a
//! limit-less joint stream against. Expected values come from the fixtures' known stamps and
//! values, not from the code under test. Every backend.

mod common;

use axum::http::Method;
use cairn::domain::Role;
use common::{TestApp, flows};
use serde_json::{Value, json};

/// The joint stream of `tests/fixtures/checks_faults.hdf5` samples every 4 ms from the
/// episode's start (`make_checks.py`: `jt = T0 + arange(…) * 4_000_000`, and nothing starts
/// earlier).
const JOINT_PERIOD_NS: i64 = 4_000_000;
const FORM: &str = "application/x-www-form-urlencoded";

/// The joint sample nearest to episode time `t` (ties to the earlier, as an alignment is defined).
fn joint_sample_at(t: i64, samples: i64) -> i64 {
    let i = t.div_euclid(JOINT_PERIOD_NS);
    let r = t.rem_euclid(JOINT_PERIOD_NS);
    let i = if 2 * r > JOINT_PERIOD_NS { i + 1 } else { i };
    i.clamp(0, samples - 1)
}

fn values(app_json: &Value) -> (i64, i64) {
    let s = &app_json["streams"]["joints"];
    (s["sample_index"].as_i64().expect("index"), s["t_ns"].as_i64().expect("t"))
}

#[tokio::test]
async fn an_applied_clock_offset_moves_the_aligned_samples_is_audited_and_reverts() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ids) = flows::project_with(&app, &["checks_faults.hdf5"]).await;
        let id = ids[0];
        let lead = app.login("lee").await;
        let detail = app.get(&format!("/api/v1/episodes/{id}"), &lead).await.json();
        let joints = detail["streams"].as_array().expect("streams").iter().find(|s| s["name"] == "joints").cloned();
        let samples = joints.expect("joints")["sample_count"].as_i64().expect("count");
        let frame_t: Vec<i64> = app.get(&format!("/api/v1/episodes/{id}/alignment"), &lead).await.json()["frame_t_ns"]
            .as_array()
            .expect("times")
            .iter()
            .map(|t| t.as_i64().expect("t"))
            .collect();
        let frames = [0usize, 1, 37, 75, 149];
        // As recorded: frame k's joint sample is the one nearest to its stamp, at i · 4 ms.
        for &k in &frames {
            let v = app.get(&format!("/api/v1/episodes/{id}/frames/{k}/values"), &lead).await.json();
            let i = joint_sample_at(frame_t[k], samples);
            assert_eq!(values(&v), (i, i * JOINT_PERIOD_NS), "{backend}: frame {k} as recorded");
        }

        // The lead applies the front (reference) camera's +66.7 ms: its frame stamped t shows
        // the robot at t − 66.7 ms.
        let url = format!("/api/v1/episodes/{id}/clock-offsets");
        let r = app.post(&url, &lead, json!({"camera": "front", "offset_ms": 66.7})).await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        assert_eq!(
            r.json(),
            json!({"episode_id": id, "camera": "front", "stream": null, "offset_ms": 66.7, "previous_offset_ms": 0.0}),
            "{backend}"
        );
        let offset = 66_700_000;
        let alignment = app.get(&format!("/api/v1/episodes/{id}/alignment"), &lead).await;
        assert_eq!(alignment.header("cache-control"), Some("private, no-cache"), "{backend}");
        let alignment = alignment.json();
        assert_eq!(alignment["frame_t_ns"], json!(frame_t), "{backend}: the reference timeline stays as recorded");
        for &k in &frames {
            let v = app.get(&format!("/api/v1/episodes/{id}/frames/{k}/values"), &lead).await.json();
            let i = joint_sample_at(frame_t[k] - offset, samples);
            // The sample shows at its stamp + 66.7 ms on the reference camera's timeline.
            assert_eq!(values(&v), (i, i * JOINT_PERIOD_NS + offset), "{backend}: frame {k} shifted");
            assert_eq!(alignment["streams"]["joints"][k], json!(i), "{backend}: the alignment agrees at {k}");
        }
        // The stream window is on the same timeline: samples 0.. show from 66.7 ms on.
        let w =
            app.get(&format!("/api/v1/episodes/{id}/streams/joints?start_ns=60000000&end_ns=80000000"), &lead).await;
        let w = w.json();
        let first = w["first_index"].as_i64().expect("exact");
        let t: Vec<i64> = w["t_ns"].as_array().expect("t").iter().map(|t| t.as_i64().expect("t")).collect();
        let want: Vec<i64> = (0..samples)
            .map(|i| i * JOINT_PERIOD_NS + offset)
            .filter(|t| (60_000_000..=80_000_000).contains(t))
            .collect();
        assert_eq!((first, t), (0, want), "{backend}: {w}");
        let d = app.get(&format!("/api/v1/episodes/{id}"), &lead).await.json();
        assert_eq!(d["cameras"][0]["name"], "front", "{backend}");
        assert_eq!(d["cameras"][0]["clock_offset_ns"], json!(offset), "{backend}: the description carries it");

        // Audited, with the old and the new value.
        app.user("adm", Role::Admin).await;
        let adm = app.login("adm").await;
        let audit = app.get("/api/v1/audit", &adm).await.json();
        let entry = &audit[0];
        assert_eq!(
            (&entry["actor"], &entry["action"], &entry["project_id"], &entry["subject"]),
            (&json!("lee"), &json!("clock_offset_set"), &json!(p), &json!(format!("episode {id} camera front"))),
            "{backend}: {entry}"
        );
        assert_eq!(
            entry["detail"],
            json!({"episode_id": id, "camera": "front", "previous_offset_ms": 0.0, "offset_ms": 66.7}),
            "{backend}"
        );

        // A stream's own offset: the joints' stamps 20 ms late, on top of the camera's.
        let r = app.post(&url, &lead, json!({"stream": "joints", "offset_ms": 20})).await;
        assert_eq!(r.json()["previous_offset_ms"], json!(0.0), "{backend}: {}", r.text());
        for &k in &frames {
            let v = app.get(&format!("/api/v1/episodes/{id}/frames/{k}/values"), &lead).await.json();
            // Joint stamp s shows at s − 20 ms + 66.7 ms.
            let i = joint_sample_at(frame_t[k] - offset + 20_000_000, samples);
            assert_eq!(values(&v), (i, i * JOINT_PERIOD_NS + offset - 20_000_000), "{backend}: frame {k}");
        }

        // Reverted (0) through the page's form, then the camera through the API.
        let form = "stream=joints&offset_ms=0";
        let r = app
            .raw(Method::POST, &format!("/episodes/{id}/clock-offsets"), &lead, Some(form.as_bytes().to_vec()), FORM)
            .await;
        assert_eq!(r.status, 303, "{backend}: {}", r.text());
        let r = app.post(&url, &lead, json!({"camera": "front", "offset_ms": 0})).await;
        assert_eq!(r.json()["previous_offset_ms"], json!(66.7), "{backend}");
        for &k in &frames {
            let v = app.get(&format!("/api/v1/episodes/{id}/frames/{k}/values"), &lead).await.json();
            let i = joint_sample_at(frame_t[k], samples);
            assert_eq!(values(&v), (i, i * JOINT_PERIOD_NS), "{backend}: frame {k} back as recorded");
        }
        let audit = app.get("/api/v1/audit", &adm).await.json();
        assert_eq!(audit[0]["detail"]["previous_offset_ms"], json!(66.7), "{backend}");
        assert_eq!(audit[1]["detail"]["stream"], json!("joints"), "{backend}");

        // Bad requests name their field; nothing is changed.
        for (body, field) in [
            (json!({"camera": "front", "stream": "joints", "offset_ms": 1}), "camera"),
            (json!({"offset_ms": 1}), "camera"),
            (json!({"camera": "side", "offset_ms": 1}), "camera"),
            (json!({"stream": "nope", "offset_ms": 1}), "stream"),
            (json!({"camera": "front", "offset_ms": 20000}), "offset_ms"),
        ] {
            let r = app.post(&url, &lead, body.clone()).await;
            assert_eq!(
                (r.status.as_u16(), r.json()["error"]["field"].as_str()),
                (422, Some(field)),
                "{backend}: {body}"
            );
        }
        let d = app.get(&format!("/api/v1/episodes/{id}"), &lead).await.json();
        assert_eq!(d["cameras"][0]["clock_offset_ns"], json!(0), "{backend}");

        // An annotator of the project may not; the page shows the estimate and its button to
        // the lead only.
        let ann = app.user("ann", Role::Annotator).await;
        app.state.store.add_member(p, ann.id, 0).await.expect("member");
        let ann = app.login("ann").await;
        let r = app.post(&url, &ann, json!({"camera": "front", "offset_ms": 5})).await;
        assert_eq!(r.status, 403, "{backend}");
        cairn::workflow::checks::work_once(&app.state, Some(p)).await.expect("checked");
        let page = app.raw(Method::GET, &format!("/episodes/{id}"), &lead, None, "").await.text();
        let section =
            page.split("id=\"clock-offsets\"").nth(1).expect("section").split("</section>").next().expect("end");
        assert!(section.contains("camera front") && section.contains("Apply "), "{backend}: {section}");
    }
}

/// Another process's change reaches this one's episode cache within a second: the change is
/// written to the store directly, as another `cairn serve` would, without this process's
/// `forget`.
#[tokio::test]
async fn another_process_s_offset_is_seen_within_a_second() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (_, ids) = flows::project_with(&app, &["checks_faults.hdf5"]).await;
        let id = ids[0];
        let lead = app.login("lee").await;
        let before = app.get(&format!("/api/v1/episodes/{id}"), &lead).await.json();
        assert_eq!(before["cameras"][0]["clock_offset_ns"], json!(0), "{backend}");
        let other = app.state.store.clone();
        other.set_clock_offset(id, cairn::db::Series::Camera, "front", 5_000_000).await.expect("set");
        // `state::episodes::REVALIDATE` is 1 s.
        tokio::time::sleep(std::time::Duration::from_millis(1100)).await;
        let after = app.get(&format!("/api/v1/episodes/{id}"), &lead).await.json();
        assert_eq!(after["cameras"][0]["clock_offset_ns"], json!(5_000_000), "{backend}");
    }
}

/// A limit-less joint stream (ALOHA's `qpos`) is held against the limits the project
/// configures: a joint that comes within the margin is flagged over exactly the frames where
/// it is, with the least margin; a stream whose file carries limits keeps them (the file's win).
#[tokio::test]
async fn configured_robot_limits_flag_a_joint_within_the_margin() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ids) = flows::project_with(&app, &["aloha_raw.hdf5", "checks_faults.hdf5"]).await;
        let (aloha, faults) = (ids[0], ids[1]);
        let lead = app.login("lee").await;
        // The joint's values as recorded (24 samples, one per frame: the fixture's truth).
        let w = app.get(&format!("/api/v1/episodes/{aloha}/streams/qpos"), &lead).await.json();
        let names = w["channel_names"].as_array().expect("names").clone();
        let c = names.iter().position(|n| n == "left_elbow").expect("left_elbow");
        let v: Vec<f64> = w["values"][c].as_array().expect("values").iter().map(|x| x.as_f64().expect("v")).collect();
        assert_eq!(v.len(), 24, "{backend}");
        let top = v.iter().copied().fold(f64::MIN, f64::max);
        let (lower, upper) = (top - 5.0, top + 0.03);
        let margin = 0.1; // the protocol's default joint_margin_rad
        let near: Vec<usize> = (0..v.len()).filter(|&i| (v[i] - lower).min(upper - v[i]) < margin).collect();
        let mut runs: Vec<(usize, usize)> = Vec::new();
        for &i in &near {
            match runs.last_mut() {
                Some(r) if r.1 + 1 == i => r.1 = i,
                _ => runs.push((i, i)),
            }
        }
        assert!(!runs.is_empty(), "{backend}: the fixture's joint comes near its maximum");

        let url = format!("/api/v1/projects/{p}/robot-limits");
        let robot = app.get(&format!("/api/v1/episodes/{aloha}"), &lead).await.json()["robot"].clone();
        let set = json!({"robots": [
            // j1 is a joint of checks_faults.hdf5, whose file carries its limits: these
            // would flag it everywhere if they were read.
            {"robot": "*", "joints": [{"name": "left_elbow", "lower": lower, "upper": upper},
                {"name": "j1", "lower": -0.001, "upper": 0.001}]},
            {"robot": "some-other-robot", "joints": [{"name": "left_elbow", "lower": -0.01, "upper": 0.01}]},
        ]});
        let r = app.call(Method::PUT, &url, &lead, Some(set.clone())).await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        assert_eq!(app.get(&url, &lead).await.json()["robots"].as_array().map(Vec::len), Some(2), "{backend}");
        assert!(robot.is_null() || robot != "some-other-robot", "{backend}: {robot}");

        // A bad set is refused naming the field and the joint, and leaves the saved one.
        let bad = json!({"robots": [{"robot": "*", "joints": [{"name": "left_elbow", "lower": 1.0, "upper": 0.5}]}]});
        let r = app.call(Method::PUT, &url, &lead, Some(bad)).await;
        assert_eq!(r.status, 422, "{backend}");
        assert_eq!(r.json()["error"]["field"], "robots[0].joints[0].upper", "{backend}");
        assert!(r.json()["error"]["message"].as_str().is_some_and(|m| m.contains("left_elbow")), "{backend}");
        let ann = app.user("ann", Role::Annotator).await;
        app.state.store.add_member(p, ann.id, 0).await.expect("member");
        let ann = app.login("ann").await;
        assert_eq!(app.call(Method::PUT, &url, &ann, Some(set)).await.status, 403, "{backend}");

        cairn::workflow::checks::work_once(&app.state, Some(p)).await.expect("checked");
        let flags = app.get(&format!("/api/v1/episodes/{aloha}/flags"), &lead).await.json()["flags"].clone();
        let joint: Vec<&Value> =
            flags.as_array().expect("flags").iter().filter(|f| f["code"] == "joint_limit").collect();
        let got: Vec<(i64, i64)> = joint
            .iter()
            .map(|f| (f["start_frame"].as_i64().unwrap_or(-1), f["end_frame"].as_i64().unwrap_or(-1)))
            .collect();
        let want: Vec<(i64, i64)> = runs.iter().map(|&(a, b)| (a as i64, b as i64)).collect();
        assert_eq!(got, want, "{backend}: {flags}");
        assert!(joint.iter().all(|f| f["channel"] == "left_elbow" && f["stream"] == "qpos"), "{backend}");
        let least = joint.iter().map(|f| f["value"].as_f64().unwrap_or(1.0)).fold(f64::MAX, f64::min);
        assert!((least - (upper - top)).abs() < 1e-6, "{backend}: {least}");
        assert!(joint[0]["detail"].as_str().is_some_and(|d| d.contains("configures for robot \"*\"")), "{backend}");

        // The faults fixture's joints carry their own limits: only its injected j4 finding.
        let flags = app.get(&format!("/api/v1/episodes/{faults}/flags"), &lead).await.json()["flags"].clone();
        let joint: Vec<&Value> =
            flags.as_array().expect("flags").iter().filter(|f| f["code"] == "joint_limit").collect();
        assert_eq!(joint.len(), 1, "{backend}: {joint:?}");
        assert_eq!(joint[0]["channel"], "j4", "{backend}");

        // The project page's form: a bad line is shown with the text kept; a good one saves.
        let form = "limits=%2A+left_elbow+-1+nope";
        let r = app
            .raw(Method::POST, &format!("/projects/{p}/robot-limits"), &lead, Some(form.as_bytes().to_vec()), FORM)
            .await;
        assert_eq!(r.status, 422, "{backend}");
        assert!(r.text().contains("line 1") && r.text().contains("* left_elbow -1 nope"), "{backend}");
        let form = "limits=panda+j1+-2.9+2.9%0Apanda+j2+-1.7+1.7";
        let r = app
            .raw(Method::POST, &format!("/projects/{p}/robot-limits"), &lead, Some(form.as_bytes().to_vec()), FORM)
            .await;
        assert_eq!(r.status, 303, "{backend}: {}", r.text());
        let saved = app.get(&url, &lead).await.json();
        assert_eq!(
            saved,
            json!({"robots": [{"robot": "panda", "joints": [
                {"name": "j1", "lower": -2.9, "upper": 2.9}, {"name": "j2", "lower": -1.7, "upper": 1.7}]}]}),
            "{backend}"
        );
        let page = app.raw(Method::GET, &format!("/projects/{p}"), &lead, None, "").await.text();
        assert!(page.contains("panda j1 -2.9 2.9\npanda j2 -1.7 1.7"), "{backend}");
    }
}
