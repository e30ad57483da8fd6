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
