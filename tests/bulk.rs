//! The batch review's bulk actions and the episode browser, on every backend: approve accepts
//! pre-labels as tier 1 only where no annotator started, exclusion keeps an episode out of
//! `next` and of exports until it is included again, tier 2 hands an accepted episode out
//! again; bad input changes nothing; every action is audited; the pages show the same.

mod common;

use axum::http::Method;
use cairn::domain::Role;
use common::{Auth, TestApp, flows};
use serde_json::{Value, json};

/// A project with four media-less episodes of batch `b`, pre-labels for the first three, an
/// annotator `ann` holding the first: (app, project, episodes, lead's and ann's credentials).
async fn setup(app: &TestApp) -> (i64, Vec<i64>, Auth, Auth) {
    let lee = app.user("lee", Role::Lead).await;
    let ann = app.user("ann", Role::Annotator).await;
    let store = &app.state.store;
    let p = store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p").id;
    store.add_member(p, ann.id, 0).await.expect("member");
    let eps = common::insert_episodes(store, p, "b", 4, 30).await;
    let lead = app.login("lee").await;
    let labels: Vec<Value> =
        eps[..3].iter().map(|id| json!({"episode_id": id, "success": true, "confidence": 0.7})).collect();
    let r =
        app.post(&format!("/api/v1/projects/{p}/prelabels"), &lead, json!({"source": "clf", "labels": labels})).await;
    assert_eq!(r.status, 200, "{}", r.text());
    let ann = app.login("ann").await;
    let a = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
    assert_eq!(a["assignment"]["episode_id"], eps[0], "ann holds the first episode");
    (p, eps, lead, ann)
}

/// The episodes `next` hands out to fresh annotators (overlap 2) until none is left.
async fn handed_out(app: &TestApp, p: i64, tag: &str) -> Vec<i64> {
    let mut out = Vec::new();
    for i in 0..12 {
        let u = app.user(&format!("{tag}{i}"), Role::Annotator).await;
        app.state.store.add_member(p, u.id, 0).await.expect("member");
        match app.state.store.next_assignment_with(p, u.id, 2, 0).await.expect("next") {
            Some(a) => out.push(a.episode_id),
            None => break,
        }
    }
    out.sort_unstable();
    out
}

fn items(r: &Value) -> Vec<(i64, bool, Option<String>)> {
    r["items"]
        .as_array()
        .expect("items")
        .iter()
        .map(|i| {
            (i["episode_id"].as_i64().expect("id"), i["changed"] == true, i["why_not"].as_str().map(str::to_owned))
        })
        .collect()
}

#[tokio::test]
async fn bulk_actions_route_exclude_and_include_with_an_audit_trail() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, eps, lead, ann) = setup(&app).await;
        let url = format!("/api/v1/projects/{p}/bulk");

        // Bad input names its field and changes nothing.
        for (body, field) in [
            (json!({"action": "approve", "episode_ids": []}), "episode_ids"),
            (json!({"action": "approve", "episode_ids": [eps[1], 999_999]}), "episode_ids"),
            (json!({"action": "exclude", "episode_ids": [eps[2]]}), "reason"),
            (json!({"action": "exclude", "episode_ids": [eps[2]], "reason": "  "}), "reason"),
        ] {
            let r = app.post(&url, &lead, body).await;
            assert_eq!(
                (r.status.as_u16(), r.json()["error"]["field"].as_str()),
                (422, Some(field)),
                "{backend}: {}",
                r.text()
            );
        }
        let tier1 = app.get(&format!("/api/v1/projects/{p}/tier1"), &lead).await.json();
        assert_eq!(tier1["episodes"], json!([]), "{backend}: the refused approve routed nothing");
        let r = app.post(&url, &ann, json!({"action": "approve", "episode_ids": [eps[1]]})).await;
        assert_eq!(r.status, 403, "{backend}: annotators cannot");

        // Approve: only where a pre-label exists and nobody started.
        let r =
            app.post(&url, &lead, json!({"action": "approve", "episode_ids": [eps[0], eps[1], eps[3], eps[1]]})).await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        assert_eq!(r.json()["changed"], 1, "{backend}");
        assert_eq!(
            items(&r.json()),
            [
                (eps[0], false, Some("annotators have started it".to_owned())),
                (eps[1], true, None),
                (eps[3], false, Some("no pre-label to accept".to_owned())),
            ],
            "{backend}: duplicates count once"
        );
        let tier1 = app.get(&format!("/api/v1/projects/{p}/tier1"), &lead).await.json();
        let routes: Vec<(i64, String)> = tier1["episodes"]
            .as_array()
            .expect("routes")
            .iter()
            .map(|e| (e["episode_id"].as_i64().expect("id"), e["route"].as_str().expect("route").to_owned()))
            .collect();
        assert_eq!(routes, [(eps[1], "auto_accepted".to_owned())], "{backend}");

        // Exclude: out of `next`; include again: back in.
        let r =
            app.post(&url, &lead, json!({"action": "exclude", "episode_ids": [eps[2]], "reason": "wrong task"})).await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        // eps[0]: one more (ann has one); eps[1]: accepted (none); eps[2]: excluded; eps[3]: two.
        assert_eq!(handed_out(&app, p, "u").await, [eps[0], eps[3], eps[3]], "{backend}");
        let r = app.post(&url, &lead, json!({"action": "include", "episode_ids": [eps[2], eps[3]]})).await;
        assert_eq!(
            items(&r.json()),
            [(eps[2], true, None), (eps[3], false, Some("not excluded".to_owned()))],
            "{backend}"
        );
        assert_eq!(handed_out(&app, p, "v").await, [eps[2], eps[2]], "{backend}: the included episode is handed out");

        // Tier 2: the accepted episode takes the overlap again.
        let r = app.post(&url, &lead, json!({"action": "send_to_tier2", "episode_ids": [eps[1]]})).await;
        assert_eq!(items(&r.json()), [(eps[1], true, None)], "{backend}");
        assert_eq!(handed_out(&app, p, "w").await, [eps[1], eps[1]], "{backend}");

        // The audit log has each action with the episodes it changed.
        app.user("root", Role::Admin).await;
        let log = app.get("/api/v1/audit?limit=50", &app.login("root").await).await.json();
        let entries: Vec<(String, Value)> = log
            .as_array()
            .expect("entries")
            .iter()
            .filter(|e| e["action"].as_str().is_some_and(|a| a.starts_with("episodes_")))
            .map(|e| (e["action"].as_str().expect("action").to_owned(), e["detail"]["episode_ids"].clone()))
            .collect();
        assert_eq!(
            entries,
            [
                ("episodes_sent_to_tier2".to_owned(), json!([eps[1]])),
                ("episodes_included".to_owned(), json!([eps[2]])),
                ("episodes_excluded".to_owned(), json!([eps[2]])),
                ("episodes_approved".to_owned(), json!([eps[1]])),
            ],
            "{backend}: newest first"
        );
    }
}

/// An excluded episode is listed in an export's manifest with the lead's reason, and the
/// export records which episodes it included (the browser's "exported").
#[tokio::test]
async fn an_excluded_episode_is_not_exported_and_exported_ones_are_recorded() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, eps, lead, _) = setup(&app).await;
        let store = &app.state.store;
        let (u1, u2) = (app.user("x1", Role::Annotator).await, app.user("x2", Role::Annotator).await);
        // Two annotators agree on the last three episodes (ann's assignment stays open on eps[0]).
        for u in [&u1, &u2] {
            store.add_member(p, u.id, 0).await.expect("member");
        }
        // ann's episode is excluded first, so the two annotators are handed the other three.
        let bulk = format!("/api/v1/projects/{p}/bulk");
        let r = app
            .post(&bulk, &lead, json!({"action": "exclude", "episode_ids": [eps[0]], "reason": "camera dead"}))
            .await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        let version = store.current_protocol(p, cairn::domain::TaskType::PickPlace, 0).await.expect("protocol").version;
        flows::double_annotate(
            store,
            p,
            &eps[1..],
            [u1.id, u2.id],
            &[[(true, 90); 2]; 3],
            |s, score| flows::record(s, score, json!({})),
            version,
        )
        .await;
        let r = app
            .post(&bulk, &lead, json!({"action": "exclude", "episode_ids": [eps[2]], "reason": "gripper cable loose"}))
            .await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        let r = app
            .post(&format!("/api/v1/projects/{p}/exports"), &lead, json!({"format": "jsonl", "include_unready": true}))
            .await;
        assert_eq!(r.status, 202, "{backend}: {}", r.text());
        let id = r.json()["id"].as_i64().expect("id");
        let v = flows::wait_export(&app, &lead, id).await;
        assert_eq!(v["state"], "done", "{backend}: {v}");
        let excluded = v["manifest"]["excluded"].as_array().expect("excluded").clone();
        let mine = excluded.iter().find(|e| e["episode_id"] == eps[2]).expect("eps[2] excluded");
        assert_eq!(mine["reason"], "excluded", "{backend}");
        assert_eq!(mine["detail"], "excluded by a lead: gripper cable loose", "{backend}");
        let included: Vec<i64> = v["manifest"]["episodes"]
            .as_array()
            .expect("episodes")
            .iter()
            .map(|e| e["episode_id"].as_i64().expect("id"))
            .collect();
        assert_eq!(included, [eps[1], eps[3]], "{backend}");
        assert_eq!(store.exported_episodes(p).await.expect("exported"), included, "{backend}");

        // The browser shows the same: exported, excluded, in progress.
        let page = |q: &str| {
            let (app, lead, q) = (&app, lead.clone(), q.to_owned());
            async move { app.raw(Method::GET, &format!("/projects/{p}/episodes?{q}"), &lead, None, "").await }
        };
        let rows = |html: &str| -> Vec<i64> {
            html.match_indices("<tr data-episode=\"")
                .map(|(i, m)| html[i + m.len()..].split('"').next().expect("id").parse().expect("number"))
                .collect()
        };
        assert_eq!(rows(&page("state=exported").await.text()), [eps[1], eps[3]], "{backend}");
        assert_eq!(rows(&page("flag=excluded").await.text()), [eps[0], eps[2]], "{backend}");
        assert_eq!(rows(&page("state=in_progress").await.text()), [eps[0]], "{backend}");
        assert_eq!(rows(&page("annotator=ann").await.text()), [eps[0]], "{backend}");
        assert_eq!(rows(&page("annotator=x1&sort=id&dir=desc").await.text()), [eps[3], eps[2], eps[1]], "{backend}");
        let bad = page("state=done").await;
        assert_eq!(bad.status, 422, "{backend}");
        assert!(bad.text().contains("state"), "{backend}: names the parameter");
        let ann = app.login("ann").await;
        let r = app.raw(Method::GET, &format!("/projects/{p}/episodes"), &ann, None, "").await;
        assert_eq!(r.status, 403, "{backend}: annotators do not browse others' labels");

        // The episode page: both annotations side by side, its state, its flags; not for annotators.
        let html = app.raw(Method::GET, &format!("/episodes/{}", eps[1]), &lead, None, "").await.text();
        assert!(html.contains("<th scope=\"col\">A x1</th><th scope=\"col\">B x2</th>"), "{backend}: {html}");
        assert!(html.contains("id=\"episode-state\">exported<"), "{backend}");
        assert!(
            html.contains("<tr id=\"row-score\"><th scope=\"row\">Partial credit</th><td>90</td><td>90</td></tr>"),
            "{backend}"
        );
        let html = app.raw(Method::GET, &format!("/episodes/{}", eps[2]), &lead, None, "").await.text();
        assert!(html.contains("excluded by lee: gripper cable loose"), "{backend}");
        let html = app.raw(Method::GET, &format!("/episodes/{}", eps[0]), &lead, None, "").await.text();
        assert!(html.contains("No annotation submitted yet.") && html.contains("In progress: ann."), "{backend}");
        assert_eq!(
            app.raw(Method::GET, &format!("/episodes/{}", eps[1]), &ann, None, "").await.status,
            403,
            "{backend}"
        );
        assert_eq!(app.raw(Method::GET, "/episodes/999999", &lead, None, "").await.status, 404, "{backend}");
    }
}

/// The batch review page lists the batch with its pre-labels and applies a bulk action from
/// its form (repeated `episode` fields), showing what changed and why the rest did not.
#[tokio::test]
async fn the_review_page_applies_a_bulk_action_from_its_form() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, eps, lead, ann) = setup(&app).await;
        let batch = app.state.store.batches(p).await.expect("batches")[0].id;
        let url = format!("/projects/{p}/batches/{batch}/review");
        let r = app.raw(Method::GET, &url, &lead, None, "").await;
        assert_eq!(r.status, 200, "{backend}");
        assert_eq!(r.text().matches("clf: success, 0.70").count(), 3, "{backend}: three pre-labels shown");
        let form = format!("action=approve&episode={}&episode={}", eps[1], eps[3]);
        let r = app.raw(Method::POST, &url, &lead, Some(form.into_bytes()), "application/x-www-form-urlencoded").await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        let html = r.text();
        assert!(html.contains("1 episode accepted on their pre-labels."), "{backend}");
        assert!(html.contains(&format!("episode {}: no pre-label to accept", eps[3])), "{backend}");
        assert!(html.contains("accepted (tier 1)"), "{backend}");
        let form = format!("action=exclude&episode={}&reason=", eps[2]);
        let r = app.raw(Method::POST, &url, &lead, Some(form.into_bytes()), "application/x-www-form-urlencoded").await;
        assert_eq!(r.status, 422, "{backend}: an exclusion needs a reason");
        let kept = format!("value=\"{}\" aria-label=\"Select b-2\" checked", eps[2]);
        assert!(r.text().contains(&kept), "{backend}: the selection is kept");
        let r = app.raw(Method::GET, &url, &ann, None, "").await;
        assert_eq!(r.status, 403, "{backend}");
    }
}
