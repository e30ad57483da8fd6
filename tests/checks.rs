//! The episode checks on real-format files with injected faults whose positions are known
//! (tests/fixtures/make_faults.py writes them and the truth): every fault found where it was
//! put, with the right count, and nothing else; the background worker's claims; the flags'
//! API with its filters. Every backend.

mod common;

use axum::http::Method;
use cairn::domain::Role;
use common::{TestApp, flows};
use serde_json::{Value, json};

fn expected() -> Value {
    let text = std::fs::read_to_string(common::fixtures().join("faults.expected.json")).expect("truth");
    serde_json::from_str(&text).expect("json")
}

#[tokio::test]
async fn injected_faults_are_found_where_they_were_put_and_clean_files_pass() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ids) = flows::project_with(&app, &["faults.hdf5", "aloha_raw.hdf5"]).await;
        let (faulty, clean) = (ids[0], ids[1]);

        // The worker claims both, checks them, and then has nothing left to do.
        let n = cairn::workflow::checks::work_once(&app.state, Some(p)).await.expect("work");
        assert_eq!(n, 2, "{backend}");
        assert_eq!(cairn::workflow::checks::work_once(&app.state, Some(p)).await.expect("again"), 0, "{backend}");

        let lead = app.login("lee").await;
        let flags = app.get(&format!("/api/v1/episodes/{faulty}/flags"), &lead).await.json()["flags"].clone();
        let list = flags.as_array().expect("flags").clone();
        let of = |code: &str| list.iter().filter(|f| f["code"] == code).cloned().collect::<Vec<_>>();
        let truth = expected();

        let drops: Vec<(i64, i64, i64)> = of("dropped_frames")
            .iter()
            .map(|f| {
                (
                    f["value"].as_f64().expect("v") as i64,
                    f["start_frame"].as_i64().expect("s"),
                    f["end_frame"].as_i64().expect("e"),
                )
            })
            .collect();
        let want: Vec<(i64, i64, i64)> = truth["dropped_frames"]
            .as_array()
            .expect("drops")
            .iter()
            .map(|d| {
                (
                    d["missing"].as_i64().expect("m"),
                    d["start_frame"].as_i64().expect("s"),
                    d["end_frame"].as_i64().expect("e"),
                )
            })
            .collect();
        assert_eq!(drops, want, "{backend}: every drop counted exactly, at its frames");
        assert!(of("dropped_frames").iter().all(|f| f["camera"] == "front"), "{backend}");

        let frozen = of("frozen_frames");
        let t = &truth["frozen_frames"];
        assert_eq!(frozen.len(), 1, "{backend}: {frozen:?}");
        assert_eq!((&frozen[0]["camera"], &frozen[0]["value"]), (&t["camera"], &json!(t["run"].as_f64())), "{backend}");
        assert_eq!(
            (&frozen[0]["start_frame"], &frozen[0]["end_frame"]),
            (&t["start_frame"], &t["end_frame"]),
            "{backend}"
        );

        let joints = of("joint_limit");
        let t = &truth["joint_limit"];
        assert_eq!(joints.len(), 1, "{backend}: {joints:?}");
        assert_eq!(joints[0]["channel"], t["channel"], "{backend}");
        assert!((joints[0]["value"].as_f64().expect("v") - 0.05).abs() < 1e-6, "{backend}");
        assert_eq!(
            (&joints[0]["start_frame"], &joints[0]["end_frame"]),
            (&t["start_frame"], &t["end_frame"]),
            "{backend}"
        );

        let sat = of("ft_saturation");
        let t = &truth["ft_saturation"];
        assert_eq!(sat.len(), 1, "{backend}: {sat:?}");
        assert_eq!((&sat[0]["channel"], &sat[0]["value"]), (&t["channel"], &t["value"]), "{backend}");
        assert_eq!((&sat[0]["start_frame"], &sat[0]["end_frame"]), (&t["start_frame"], &t["end_frame"]), "{backend}");
        assert_eq!(list.len(), 6, "{backend}: nothing but the injected faults: {list:?}");

        let clean_flags = app.get(&format!("/api/v1/episodes/{clean}/flags"), &lead).await.json();
        assert_eq!(clean_flags["flags"], json!([]), "{backend}: a clean file has no flags");

        // The project list and its filters.
        let all = app.get(&format!("/api/v1/projects/{}/flags", p), &lead).await.json();
        assert_eq!(all["flags"].as_array().map(Vec::len), Some(6), "{backend}");
        let q = app.get(&format!("/api/v1/projects/{}/flags?code=dropped_frames&batch=b", p), &lead).await.json();
        assert_eq!(q["flags"].as_array().map(Vec::len), Some(3), "{backend}");
        let q = app.get(&format!("/api/v1/projects/{}/flags?severity=exclude", p), &lead).await.json();
        assert_eq!(q["flags"], json!([]), "{backend}");
        let r = app.get(&format!("/api/v1/projects/{}/flags?severity=fatal", p), &lead).await;
        assert_eq!(r.status.as_u16() / 100, 4, "{backend}: an unknown severity is refused");
        let long = "x".repeat(65);
        let r = app.get(&format!("/api/v1/projects/{}/flags?code={long}", p), &lead).await;
        assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("code")), "{backend}");

        // The dashboard's card: both episodes checked, one of two with each finding.
        let page = app.raw(Method::GET, &format!("/projects/{p}/dashboard"), &lead, None, "").await.text();
        let card =
            page.split("id=\"checks\"").nth(1).expect("card").split("</section>").next().expect("end").to_owned();
        assert!(card.contains("<th scope=\"row\">b</th><td class=\"right\">2 of 2</td>"), "{backend}: {card}");
        assert_eq!(card.matches("1 (50%)").count(), 4, "{backend}: four codes, one episode each: {card}");

        // The episode browser filters on them.
        let html = app
            .raw(Method::GET, &format!("/projects/{}/episodes?check=frozen_frames", p), &lead, None, "")
            .await
            .text();
        assert!(
            html.contains(&format!("<tr data-episode=\"{faulty}\""))
                && !html.contains(&format!("<tr data-episode=\"{clean}\"")),
            "{backend}"
        );
    }
}

/// A finding of severity `exclude` keeps the episode from annotators and out of exports, with
/// the finding as the reason, until a lead includes it again (recorded). Every backend.
#[tokio::test]
async fn an_exclude_finding_holds_the_episode_until_a_lead_overrides_it() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ids) = flows::project_with(&app, &["faults.hdf5"]).await;
        let faulty = ids[0];
        let lead = app.login("lee").await;
        // A stricter protocol: 8 frozen frames of 100 are enough to exclude.
        let url = format!("/api/v1/projects/{}/protocol", p);
        let mut protocol = app.get(&url, &lead).await.json()["protocol"].clone();
        protocol["checks"]["frozen_exclude_share"] = json!(0.05);
        let r = app.call(Method::PUT, &url, &lead, Some(protocol)).await;
        assert_eq!(r.status, 201, "{backend}: {}", r.text());
        let flags = cairn::workflow::checks::check_episode(&app.state, faulty).await.expect("check");
        assert!(
            flags.iter().any(|f| f.code == "frozen_frames" && f.severity == cairn::domain::checks::Severity::Exclude),
            "{backend}"
        );

        let ann = app.user("ann", Role::Annotator).await;
        app.state.store.add_member(p, ann.id, 0).await.expect("member");
        let next = || app.state.store.next_assignment_with(p, ann.id, 2, 0);
        assert!(next().await.expect("next").is_none(), "{backend}: nobody is handed an excluded episode");

        let r = app
            .post(
                &format!("/api/v1/projects/{}/exports", p),
                &lead,
                json!({"format": "jsonl", "include_unready": true}),
            )
            .await;
        let id = r.json()["id"].as_i64().expect("export id");
        let v = flows::wait_export(&app, &lead, id).await;
        // Its only episode excluded, the export has nothing to write and says why.
        assert_eq!(v["state"], "failed", "{backend}: {v}");
        assert!(v["error"].as_str().is_some_and(|e| e.contains("1 check_excluded")), "{backend}: {v}");

        let r = app
            .post(&format!("/api/v1/projects/{}/bulk", p), &lead, json!({"action": "include", "episode_ids": [faulty]}))
            .await;
        assert_eq!(r.json()["changed"], 1, "{backend}: {}", r.text());
        let again = cairn::workflow::checks::check_episode(&app.state, faulty).await.expect("re-check");
        assert!(
            again.iter().any(|f| f.severity == cairn::domain::checks::Severity::Exclude),
            "{backend}: the finding stays"
        );
        let a = next().await.expect("next").expect("handed out after the override, also after a re-check");
        assert_eq!(a.episode_id, faulty, "{backend}");
    }
}

fn truth_of(name: &str) -> Value {
    let text = std::fs::read_to_string(common::fixtures().join(name)).expect("truth");
    serde_json::from_str(&text).expect("json")
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// `tests/fixtures/make_checks.py` renders a textured scene moving with the joints and injects
/// a camera clock offset, blurred and black frames, a joint at its limit, a gripper that does
/// not open and one that chatters, a force/torque bias drift and a jump: every one is found
/// where the truth file puts it, nothing else is, and the clean episode has no flags. A
/// hardware-timestamp protocol (10 ms slop) also flags the second camera's −40 ms, within a
/// frame. Every backend.
#[tokio::test]
async fn the_checks_fixture_faults_are_found_and_its_clean_twin_passes() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ids) = flows::project_with(&app, &["checks_faults.hdf5", "checks_clean.hdf5"]).await;
        let (faulty, clean) = (ids[0], ids[1]);
        assert_eq!(cairn::workflow::checks::work_once(&app.state, Some(p)).await.expect("work"), 2, "{backend}");
        let lead = app.login("lee").await;
        let flags = app.get(&format!("/api/v1/episodes/{faulty}/flags"), &lead).await.json()["flags"].clone();
        let list = flags.as_array().expect("flags").clone();
        let of = |code: &str| list.iter().filter(|f| f["code"] == code).cloned().collect::<Vec<_>>();
        let truth = truth_of("checks_faults.expected.json");
        let frames = |f: &Value| (f["start_frame"].as_i64().expect("s"), f["end_frame"].as_i64().expect("e"));
        let near = |a: (i64, i64), b: (i64, i64)| (a.0 - b.0).abs() <= 1 && (a.1 - b.1).abs() <= 1;

        let clock = of("clock_offset");
        assert_eq!(clock.len(), 1, "{backend}: only the front camera is beyond 50 ms: {clock:?}");
        assert_eq!((&clock[0]["camera"], &clock[0]["stream"]), (&json!("front"), &json!("joints")), "{backend}");
        let want = num(&truth["clock_offset"][0]["offset_ms"]);
        assert!(
            (num(&clock[0]["value"]) - want).abs() < 1000.0 / 30.0,
            "{backend}: within a frame of {want}: {clock:?}"
        );

        let blur = of("blur");
        let t = &truth["blur"][0];
        assert_eq!(blur.len(), 1, "{backend}: {blur:?}");
        assert_eq!(blur[0]["camera"], t["camera"], "{backend}");
        assert_eq!(frames(&blur[0]), frames(t), "{backend}: the blurred run, exactly");

        let black = of("frozen_frames");
        let t = &truth["black"][0];
        assert_eq!(black.len(), 1, "{backend}: {black:?}");
        assert_eq!((&black[0]["camera"], num(&black[0]["value"])), (&t["camera"], num(&t["run"])), "{backend}");
        assert_eq!(frames(&black[0]), frames(t), "{backend}");
        assert!(black[0]["detail"].as_str().is_some_and(|d| d.contains("black")), "{backend}");

        let joint = of("joint_limit");
        let t = &truth["joint_limit"][0];
        assert_eq!(joint.len(), 1, "{backend}: {joint:?}");
        assert_eq!(joint[0]["channel"], t["channel"], "{backend}");
        assert!((num(&joint[0]["value"]) - num(&t["margin"])).abs() < 1e-6, "{backend}: {joint:?}");
        assert_eq!(frames(&joint[0]), frames(t), "{backend}");

        let mismatch = of("gripper_mismatch");
        assert_eq!(mismatch.len(), 1, "{backend}: {mismatch:?}");
        assert!(near(frames(&mismatch[0]), frames(&truth["gripper_mismatch"][0])), "{backend}: {mismatch:?}");
        assert_eq!(mismatch[0]["stream"], "gripper", "{backend}");

        let chatter = of("gripper_chatter");
        let t = frames(&truth["gripper_chatter"][0]);
        assert_eq!(chatter.len(), 1, "{backend}: {chatter:?}");
        let c = frames(&chatter[0]);
        assert!(c.0 >= t.0 - 1 && c.1 <= t.1 + 1 && c.1 - c.0 >= (t.1 - t.0) / 2, "{backend}: {c:?} within {t:?}");

        let drift = of("ft_drift");
        let t = &truth["ft_drift"][0];
        assert_eq!(drift.len(), 1, "{backend}: {drift:?}");
        assert_eq!(drift[0]["channel"], t["channel"], "{backend}");
        assert!((num(&drift[0]["value"]) - num(&t["window_drift"])).abs() < 1e-6, "{backend}: {drift:?} against {t}");

        let jumps: Vec<i64> = of("ft_jump").iter().map(|f| f["start_frame"].as_i64().expect("frame")).collect();
        let want: Vec<i64> =
            truth["ft_jump"].as_array().expect("jumps").iter().map(|j| j["frame"].as_i64().expect("f")).collect();
        assert_eq!(jumps.len(), want.len(), "{backend}: {jumps:?}");
        assert!(jumps.iter().zip(&want).all(|(a, b)| (a - b).abs() <= 1), "{backend}: {jumps:?} against {want:?}");
        assert_eq!(list.len(), 9, "{backend}: nothing but the injected faults: {list:#?}");

        let clean_flags = app.get(&format!("/api/v1/episodes/{clean}/flags"), &lead).await.json();
        assert_eq!(clean_flags["flags"], json!([]), "{backend}: the clean twin has no flags");

        // Hardware timestamps: a 10 ms slop also flags the wrist camera's −40 ms.
        let url = format!("/api/v1/projects/{p}/protocol");
        let mut protocol = app.get(&url, &lead).await.json()["protocol"].clone();
        protocol["checks"]["clock_slop_ms"] = json!(10.0);
        let r = app.call(Method::PUT, &url, &lead, Some(protocol)).await;
        assert_eq!(r.status, 201, "{backend}: {}", r.text());
        let again = cairn::workflow::checks::check_episode(&app.state, faulty).await.expect("re-check");
        let wrist: Vec<&cairn::domain::checks::Flag> =
            again.iter().filter(|f| f.code == "clock_offset" && f.camera.as_deref() == Some("wrist")).collect();
        assert_eq!(wrist.len(), 1, "{backend}: {again:?}");
        let want = num(&truth["clock_offset"][1]["offset_ms"]);
        assert!((wrist[0].value - want).abs() < 1000.0 / 30.0, "{backend}: {wrist:?} against {want}");
        // On the clean episode (5 s: few moves to correlate), whatever is estimated stays within
        // a frame of the truth, 0.
        let clean_again = cairn::workflow::checks::check_episode(&app.state, clean).await.expect("clean");
        assert!(
            clean_again.iter().all(|f| f.code == "clock_offset" && f.value.abs() < 1000.0 / 30.0),
            "{backend}: {clean_again:?}"
        );
    }
}

/// The batch comparison: metrics stored per checked episode, outliers judged once the batch
/// has enough of them and re-judged as it changes. Every backend.
#[tokio::test]
async fn outliers_are_judged_over_the_checked_episodes_of_a_batch() {
    use cairn::domain::check_outliers::EpisodeMetrics;
    use cairn::domain::checks::{CHECK_VERSION, CheckThresholds};
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ids) = flows::project_with(&app, &["checks_clean.hdf5"]).await;
        assert_eq!(cairn::workflow::checks::work_once(&app.state, Some(p)).await.expect("work"), 1, "{backend}");
        let batch = app.state.episode(ids[0]).await.expect("episode").episode.batch_id;
        let stored = app.state.store.batch_metrics(batch, CHECK_VERSION).await.expect("metrics");
        // The clean episode: 150 frames at 30 fps, and a joint stream that moved.
        let m = stored[0].1;
        assert!((m.duration_s - 149.0 / 30.0).abs() < 0.01, "{backend}: {m:?}");
        assert!(m.path_length > 0.5 && m.idle_s >= 0.0 && m.idle_s < m.duration_s + 1.3, "{backend}: {m:?}");

        // Seven more episodes in the batch, stored as checked with metrics like it, then one of
        // 60 s: outliers are judged from the eighth on (the default outlier_min_batch).
        let more = common::insert_episodes(&app.state.store, p, "b", 8, 150).await;
        let like = |k: usize| EpisodeMetrics { duration_s: m.duration_s + k as f64 * 0.2, ..m };
        let t = CheckThresholds::default();
        for (k, &id) in more.iter().take(6).enumerate() {
            app.state.store.store_check(id, CHECK_VERSION, Ok((&[], &like(k))), 0).await.expect("store");
        }
        cairn::workflow::checks::judge_batch(&app.state, batch, &t).await.expect("judge");
        let lead = app.login("lee").await;
        let outliers = || async {
            let v = app.get(&format!("/api/v1/projects/{p}/flags?code=outlier"), &lead).await.json();
            v["flags"].as_array().expect("flags").clone()
        };
        assert_eq!(outliers().await, Vec::<Value>::new(), "{backend}: seven checked episodes are too few");
        let long = EpisodeMetrics { duration_s: 60.0, ..m };
        app.state.store.store_check(more[6], CHECK_VERSION, Ok((&[], &long)), 0).await.expect("store");
        cairn::workflow::checks::judge_batch(&app.state, batch, &t).await.expect("judge");
        let got = outliers().await;
        assert_eq!(got.len(), 1, "{backend}: {got:?}");
        assert_eq!(
            (got[0]["episode_id"].as_i64(), &got[0]["channel"]),
            (Some(more[6]), &json!("duration")),
            "{backend}"
        );
        assert!(num(&got[0]["value"]) > 3.5, "{backend}: {got:?}");
        // Re-checking an episode of the batch keeps the judgement (re-judged, not dropped).
        cairn::workflow::checks::check_episode(&app.state, ids[0]).await.expect("re-check");
        assert_eq!(outliers().await.len(), 1, "{backend}");
        // A batch that grows into it: 60 s is no longer far from the median once most are long.
        for &id in &more[..6] {
            app.state.store.store_check(id, CHECK_VERSION, Ok((&[], &long)), 0).await.expect("store");
        }
        cairn::workflow::checks::judge_batch(&app.state, batch, &t).await.expect("judge");
        let got = outliers().await;
        assert!(got.iter().all(|f| f["episode_id"].as_i64() != Some(more[6])), "{backend}: {got:?}");
    }
}
