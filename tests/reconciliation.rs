//! The reconciliation queue: items open where annotators disagree (and only there), reviewers
//! see both annotations and decide the final record with a rationale, once. Every backend.

mod common;

use axum::http::Method;
use cairn::domain::Role;
use common::{TestApp, flows};
use serde_json::{Value, json};

fn record(success: bool, score: i64) -> Value {
    flows::record(
        success,
        score,
        json!({"instruction": "pick up the red cube and place it on the tray",
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 10, "arm": null}]}),
    )
}

/// What an accepted submit does after storing: re-measure the episode's batch under the
/// current protocol (the queue is synced there, never on a read).
async fn remeasure(app: &TestApp, project: &cairn::domain::Project, episode: i64) {
    let store = &app.state.store;
    let batch = store.episode(episode).await.expect("episode").episode.batch_id;
    let current = store.current_protocol(project.id, project.task_type, 0).await.expect("protocol");
    cairn::workflow::submit::remeasure(&app.state, project.id, batch, current.version, &current.protocol)
        .await
        .expect("re-measure");
}

/// Project P with annotators ann and bob and reviewer rev as members.
async fn team(app: &TestApp) -> (cairn::domain::Project, [cairn::domain::User; 3]) {
    let users = [
        app.user("ann", Role::Annotator).await,
        app.user("bob", Role::Annotator).await,
        app.user("rev", Role::Reviewer).await,
    ];
    let p = app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
    for u in &users {
        app.state.store.add_member(p.id, u.id, 0).await.expect("member");
    }
    (p, users)
}

#[tokio::test]
async fn disagreements_open_items_that_reviewers_resolve_once() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let (p, [ann, bob, rev]) = team(&app).await;
        // Episode 0: agreement. Episode 1: success differs. Episode 2: scores 90 and 30.
        let labels = [[(true, 90), (true, 85)], [(true, 90), (false, 10)], [(true, 90), (true, 30)]];
        let ids = common::insert_episodes(&store, p.id, "b", 3, 30).await;
        flows::double_annotate(&store, p.id, &ids, [ann.id, bob.id], &labels, record, 1).await;
        // Reading the queue writes nothing: straight-to-store submits have opened no items yet.
        let reviewer = app.login("rev").await;
        let url = format!("/api/v1/reconciliation?project={}", p.id);
        assert_eq!(app.get(&url, &reviewer).await.json(), json!([]), "{backend}: a GET opened items");
        // What an accepted submit does after storing: re-measure the batch (the queue is synced
        // there, never on a read).
        remeasure(&app, &p, ids[0]).await;
        assert_eq!(app.get(&url, &app.login("ann").await).await.status, 403, "annotators stay blind");
        let items = app.get(&url, &reviewer).await;
        assert_eq!(items.status, 200, "{}", items.text());
        let items = items.json();
        let by_episode: Vec<(i64, Vec<String>)> = items
            .as_array()
            .expect("items")
            .iter()
            .map(|i| {
                (
                    i["episode_id"].as_i64().expect("e"),
                    i["reasons"]
                        .as_array()
                        .expect("r")
                        .iter()
                        .map(|r| r["code"].as_str().expect("c").to_owned())
                        .collect(),
                )
            })
            .collect();
        assert_eq!(
            by_episode,
            [
                (ids[1], vec!["success".to_owned(), "partial_credit".to_owned()]),
                (ids[2], vec!["partial_credit".to_owned()])
            ],
            "{backend}"
        );
        let first = &items[0];
        assert_eq!(first["annotations"].as_array().map(Vec::len), Some(2), "both annotations side by side");
        assert_eq!(first["annotations"][1]["username"], "bob");
        assert_eq!(first["status"], "open");
        // Asking again opens nothing new.
        assert_eq!(app.get(&url, &reviewer).await.json().as_array().map(Vec::len), Some(2));

        let id = first["id"].as_i64().expect("id");
        let resolve = format!("/api/v1/reconciliation/{id}/resolve");
        let mut bad = record(true, 90);
        bad["score"] = json!(101);
        let r = app.post(&resolve, &reviewer, json!({"record": bad, "rationale": "x"})).await;
        assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("record.score")));
        let r = app.post(&resolve, &reviewer, json!({"record": record(true, 88), "rationale": "  "})).await;
        assert_eq!(r.json()["error"]["field"], "rationale");
        let r = app.post(&resolve, &reviewer, json!({"record": record(true, 88),
            "rationale": "the cube ends on the tray; bob missed the regrasp", "protocol_note": "a regrasp after a slip still counts as success"})).await;
        assert_eq!(r.status, 200, "{}", r.text());
        let done = r.json();
        assert_eq!((done["status"].as_str(), done["resolved_by"].as_i64()), (Some("resolved"), Some(rev.id)));
        assert_eq!(done["final_record"]["score"], 88);
        assert_eq!(
            app.post(&resolve, &reviewer, json!({"record": record(true, 88), "rationale": "again"})).await.status,
            409
        );
        let notes = app.get(&format!("/api/v1/projects/{}/protocol", p.id), &reviewer).await.json();
        assert_eq!(notes["notes"][0]["text"], "a regrasp after a slip still counts as success");
        // The dashboard shows the batch (success kappa 0: halt), the gates and the queue.
        let dash = app.get(&format!("/projects/{}/dashboard", p.id), &reviewer).await;
        assert_eq!(dash.status, 200);
        let html = dash.text();
        assert!(html.contains("Agreement and quality") && html.contains("status-halt"), "{html}");
        assert!(html.contains("<dt>Awaiting reconciliation</dt><dd>1</dd>"), "one item left open");
        assert!(html.contains("0 of 6 submits rejected"), "the gates-too-permissive warning");
        // Failure causes: bob called one of the six annotations a grasp failure; the files
        // name no operator.
        let causes = html.split(r#"id="failure-causes""#).nth(1).expect("failure causes card");
        assert!(
            causes.contains(r#"<th scope="row">b</th><td class="right">6</td><td class="right">1</td>"#)
                && causes.contains(r#"<td class="right">1 (17%)</td>"#)
                && causes.contains(r#"<th scope="row">unknown operator</th>"#),
            "{backend}: {causes}"
        );
        assert_eq!(app.get(&format!("/projects/{}/dashboard", p.id), &app.login("ann").await).await.status, 403);
        // Open items come first.
        let after = app.get(&url, &reviewer).await.json();
        assert_eq!((after[0]["status"].as_str(), after[1]["status"].as_str()), (Some("open"), Some("resolved")));
    }
}

/// The reviewer's page: every differing field must be chosen, contradicting choices are
/// refused with the reason, a save lands on the next open item, and a resolved item shows its
/// decision read-only. The queue says why it is empty.
#[tokio::test]
async fn the_review_page_needs_a_choice_per_difference_and_shows_decisions_read_only() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let (p, [ann, bob, _]) = team(&app).await;
        let reviewer = app.login("rev").await;
        let queue = format!("/projects/{}/reconcile", p.id);
        let html = app.get(&queue, &reviewer).await.text();
        assert!(html.contains("Nothing compared yet: no episode has two submitted annotations."), "{backend}: {html}");

        // Episode 0: success differs (and so the failure cause). Episode 1: scores 90 and 30.
        let ids = common::insert_episodes(&store, p.id, "b", 2, 30).await;
        let labels = [[(true, 90), (false, 10)], [(true, 90), (true, 30)]];
        flows::double_annotate(&store, p.id, &ids, [ann.id, bob.id], &labels, record, 1).await;
        remeasure(&app, &p, ids[0]).await;
        let items = app.get(&format!("/api/v1/reconciliation?project={}", p.id), &reviewer).await.json();
        let item_of = |e: i64| {
            items
                .as_array()
                .and_then(|i| i.iter().find(|x| x["episode_id"] == e))
                .map(|x| x["id"].as_i64().expect("id"))
        };
        let (first, second) = (item_of(ids[0]).expect("item 0"), item_of(ids[1]).expect("item 1"));
        let page = format!("/reconcile/{first}");
        let html = app.get(&page, &reviewer).await.text();
        assert!(!html.contains("checked"), "{backend}: no side is chosen for the reviewer");
        assert!(html.contains("3 fields differ"), "{backend}: success, failure cause, partial credit");

        let post = |form: &'static str| {
            let (app, reviewer, page) = (&app, &reviewer, page.clone());
            async move {
                app.raw(
                    Method::POST,
                    &page,
                    reviewer,
                    Some(form.as_bytes().to_vec()),
                    "application/x-www-form-urlencoded",
                )
                .await
            }
        };
        // Nothing chosen: refused, naming every differing field; the rationale is kept.
        let r = post("rationale=looked+again").await;
        assert_eq!(r.status, 422, "{backend}");
        let html = r.text();
        assert!(
            html.contains(
                "choose A, B or an edit for every field that differs: Success, Failure cause, Partial credit"
            ),
            "{backend}: {html}"
        );
        assert!(html.contains(">looked again</textarea>"), "{backend}");
        // Success from A (true) with B's failure cause: refused with the reason, not dropped.
        let r = post("take_success=a&take_failure_cause=b&take_score=a&rationale=x").await;
        assert_eq!(r.status, 422, "{backend}");
        assert!(
            r.text().contains("success is taken from A (succeeded) but the failure cause from B (grasp)"),
            "{backend}: {}",
            r.text()
        );
        // Consistent: saved, and the reviewer lands on the next open item.
        let r =
            post("take_success=b&take_failure_cause=b&take_score=edit&edit_score=15&rationale=the+cube+slipped").await;
        assert_eq!(r.status, 303, "{backend}: {}", r.text());
        assert_eq!(r.header("location"), Some(&*format!("/reconcile/{second}?notice=resolved")), "{backend}");
        let done = app.get(&format!("/api/v1/reconciliation?project={}", p.id), &reviewer).await.json();
        let done = done.as_array().and_then(|i| i.iter().find(|x| x["id"] == first).cloned()).expect("resolved item");
        assert_eq!(
            (&done["final_record"]["success"], &done["final_record"]["failure_cause"], &done["final_record"]["score"]),
            (&json!(false), &json!("grasp"), &json!(15)),
            "{backend}"
        );
        // Resolved: the decision, read-only; a second save is refused on the page as well.
        let html = app.get(&page, &reviewer).await.text();
        assert!(
            html.contains("Decided by <strong>rev</strong>") && html.contains("the cube slipped"),
            "{backend}: {html}"
        );
        assert!(!html.contains("<form method=\"post\" action=\"/reconcile/"), "{backend}: no form once resolved");
        assert_eq!(post("take_success=a&take_failure_cause=a&take_score=a&rationale=again").await.status, 409);
        // The queue marks it resolved, distinctly.
        let html = app.get(&queue, &reviewer).await.text();
        assert!(html.contains("class=\"item-resolved\"") && html.contains("class=\"item-open\""), "{backend}: {html}");
        assert!(!html.contains("events, events"), "{backend}: each reason once");
    }
}

/// The attribute value `name="…"` of the first element carrying it, HTML-unescaped (askama
/// escapes attribute values; the browser decodes them the same way).
fn attribute(html: &str, name: &str) -> String {
    let start = html.find(&format!("{name}=\"")).expect("the attribute") + name.len() + 2;
    let value = &html[start..start + html[start..].find('"').expect("its end")];
    value
        .replace("&#34;", "\"")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

/// The reviewer's player reads everything it needs from the page: the episode, both sides'
/// marks, the tolerances and the difference list the server computed (moved, missing and
/// extra marks, in frame order), which the page also lists, each naming its form row; the
/// resolved item keeps the player. Every backend.
#[tokio::test]
async fn the_review_page_carries_the_players_data_and_lists_the_differences() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let (p, [ann, bob, _]) = team(&app).await;
        let ids = common::insert_episodes(&store, p.id, "b", 1, 30).await;
        // ann (90): grasp|transport at 20, first contact at 8. bob (30): the cut at 26, the
        // contact at 15, and a release at 28 that ann does not mark.
        let marks = |_: bool, score: i64| {
            let (cut, events) = if score == 90 {
                (20, json!([{"type": "first_contact", "frame": 8}]))
            } else {
                (26, json!([{"type": "first_contact", "frame": 15}, {"type": "release", "frame": 28}]))
            };
            record(true, score)
                .as_object()
                .cloned()
                .map(|mut r| {
                    r.insert(
                        "segments".into(),
                        json!([
                        {"phase": "reach", "start_frame": 0, "end_frame": 10, "arm": null},
                        {"phase": "grasp", "start_frame": 10, "end_frame": cut, "arm": null},
                        {"phase": "transport", "start_frame": cut, "end_frame": 30, "arm": null}]),
                    );
                    r.insert("events".into(), events);
                    Value::Object(r)
                })
                .expect("a record")
        };
        flows::double_annotate(&store, p.id, &ids, [ann.id, bob.id], &[[(true, 90), (true, 30)]], marks, 1).await;
        remeasure(&app, &p, ids[0]).await;
        let reviewer = app.login("rev").await;
        let queue = format!("/api/v1/reconciliation?project={}", p.id);
        let item = app.get(&queue, &reviewer).await.json()[0]["id"].as_i64().expect("an item");
        let html = app.get(&format!("/reconcile/{item}"), &reviewer).await.text();
        let data: Value = serde_json::from_str(&attribute(&html, "data-player")).expect("the player's JSON");
        assert_eq!((&data["episode"], &data["names"]), (&json!(ids[0]), &json!(["ann", "bob"])), "{backend}");
        assert_eq!(data["tolerance"], json!({"boundary": 3, "event": 5}), "{backend}");
        assert_eq!(data["protocol"]["phases"][0], "reach", "{backend}");
        assert_eq!(data["marks"][0]["segments"][2]["start_frame"], 20, "{backend}");
        assert_eq!(data["marks"][1]["events"].as_array().map(Vec::len), Some(2), "{backend}");
        let diffs: Vec<(String, i64, Value, Value, String)> = data["differences"]
            .as_array()
            .expect("differences")
            .iter()
            .map(|d| {
                let s = |k: &str| d[k].as_str().expect("text").to_owned();
                (s("kind"), d["frame"].as_i64().expect("frame"), d["a"].clone(), d["b"].clone(), s("field"))
            })
            .collect();
        let row = |k: &str, f: i64, a: Value, b: Value, field: &str| (k.to_owned(), f, a, b, field.to_owned());
        assert_eq!(
            diffs,
            [
                row("event", 8, json!(8), json!(15), "events"),
                row("boundary", 20, json!(20), json!(26), "segments"),
                row("event", 28, Value::Null, json!(28), "events"),
            ],
            "{backend}"
        );
        // The same list without the script, each item naming the form row it is about.
        assert_eq!(html.matches("<li data-diff=").count(), 3, "{backend}");
        assert!(
            html.contains(r#"<li data-diff="0" data-field="events"><span class="diff-frame">8</span> <span class="diff-detail">first contact: A at 8, B at 15, 7 frames apart (tolerance ±5)</span></li>"#),
            "{backend}: {html}"
        );
        assert!(
            html.contains("boundary grasp → transport: A at 20, B at 26, 6 frames apart (tolerance ±3)"),
            "{backend}"
        );
        assert!(html.contains("release at 28: only B marks it"), "{backend}");
        assert!(html.contains(r#"<tr id="row-segments" class="differs">"#), "{backend}: {html}");
        assert!(html.contains(r#"<tr id="row-events" class="differs">"#), "{backend}");
        // The SVG fallback outlines the same marks; the player's script and styles are served.
        assert_eq!(html.matches(r#"class="event diff""#).count(), 3, "{backend}: both contacts, bob's release");
        assert!(
            html.contains(&format!(r#"href="/episodes/{}""#, ids[0])),
            "{backend}: the link opens the episode page"
        );
        assert!(html.contains(r#"<script type="module" src="/static/js/reconcile/main.js">"#), "{backend}");
        for asset in ["/static/js/reconcile/main.js", "/static/js/reconcile/lanes.js", "/static/css/reconcile.css"] {
            assert_eq!(app.get(asset, &reviewer).await.status, 200, "{asset}");
        }
        let project_page = app.get(&format!("/projects/{}", p.id), &reviewer).await.text();
        assert!(project_page.contains(&format!(r#"<tr id="episode-{}">"#, ids[0])), "{backend}: the link's target");

        // Resolved: the decision read-only, the player still there.
        let r = app
            .post(
                &format!("/api/v1/reconciliation/{item}/resolve"),
                &reviewer,
                json!({"record": marks(true, 90), "rationale": "ann's cut"}),
            )
            .await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        let html = app.get(&format!("/reconcile/{item}"), &reviewer).await.text();
        assert!(html.contains(r#"id="decision""#) && !html.contains(r#"id="resolve""#), "{backend}");
        let data: Value = serde_json::from_str(&attribute(&html, "data-player")).expect("the player's JSON");
        assert_eq!(data["differences"].as_array().map(Vec::len), Some(3), "{backend}");
    }
}

/// A batch in the reconcile band whose episodes each agree within the tolerances has no queue
/// items; the queue says so and why, instead of "the annotators agree".
#[tokio::test]
async fn a_reconcile_band_batch_without_items_is_explained_on_the_queue() {
    let app = TestApp::new(common::sqlite()).await;
    let store = app.state.store.clone();
    let (p, [ann, bob, _]) = team(&app).await;
    // Scores always within one band of each other, but far from equal: partial-credit
    // agreement in the reconcile band, no episode beyond the tolerance.
    let labels =
        [[(true, 90), (true, 78)], [(true, 30), (true, 42)], [(true, 85), (true, 66)], [(true, 50), (true, 64)]];
    let ids = common::insert_episodes(&store, p.id, "noisy", labels.len(), 30).await;
    flows::double_annotate(&store, p.id, &ids, [ann.id, bob.id], &labels, record, 1).await;
    remeasure(&app, &p, ids[0]).await;
    let reviewer = app.login("rev").await;
    let agreement = app.get(&format!("/api/v1/projects/{}/agreement", p.id), &reviewer).await.json();
    let credit = agreement["batches"][0]["types"]
        .as_array()
        .and_then(|t| t.iter().find(|x| x["type"] == "partial_credit").cloned());
    assert_eq!(credit.as_ref().map(|c| &c["status"]), Some(&json!("reconcile")), "{agreement}");
    assert_eq!(app.get(&format!("/api/v1/reconciliation?project={}", p.id), &reviewer).await.json(), json!([]));
    let html = app.get(&format!("/projects/{}/reconcile", p.id), &reviewer).await.text();
    assert!(html.contains("noisy: partial credit"), "{html}");
    assert!(
        html.contains("is in the reconcile band, but no episode&#39;s two annotations differ beyond the tolerances"),
        "{html}"
    );
    assert!(html.contains("Nothing to reconcile: the 4 episodes with two annotations agree"), "{html}");

    // The dashboard: a verdict per batch, batches without annotations listed, and a kappa
    // that is undefined because everyone agrees said so in words.
    common::insert_episodes(&store, p.id, "later", 2, 30).await;
    let lead = app.user("lee", Role::Lead).await;
    store.add_member(p.id, lead.id, 0).await.expect("member");
    let html = app.get(&format!("/projects/{}/dashboard", p.id), &app.login("lee").await).await.text();
    // Every record carries the same instruction: the copy-paste check holds the batch back.
    assert!(
        html.contains(r#"<th scope="row" class="sticky">noisy</th><td class="verdict verdict-not_ready">not ready: instruction_uniqueness"#),
        "{html}"
    );
    assert!(
        html.contains(r#"<th scope="row" class="sticky">later</th><td class="verdict verdict-not_started">not started: no annotations yet</td>"#),
        "{html}"
    );
    assert!(html.contains("all agree (κ undefined)") && !html.contains("undefined (raw"), "{html}");
}

/// Send-back: a reviewer returns one annotation to its annotator with a comment; it is
/// withdrawn, the annotator's assignment is in progress again with the record as its draft and
/// the comment on their queue and page, the item closes, and after the new submit the batch's
/// re-measure opens it again if the two still disagree. Every backend.
#[tokio::test]
async fn a_reviewer_sends_an_annotation_back_with_a_comment() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let (p, [ann, bob, _]) = team(&app).await;
        let ids = common::insert_episodes(&store, p.id, "b", 1, 30).await;
        flows::double_annotate(&store, p.id, &ids, [ann.id, bob.id], &[[(true, 90), (true, 30)]], record, 1).await;
        remeasure(&app, &p, ids[0]).await;
        let reviewer = app.login("rev").await;
        let queue = format!("/api/v1/reconciliation?project={}", p.id);
        let item = app.get(&queue, &reviewer).await.json()[0]["id"].as_i64().expect("an item");
        let url = format!("/api/v1/reconciliation/{item}/send-back");
        let r = app.post(&url, &reviewer, json!({"annotator": "cat", "comment": "look again"})).await;
        assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("annotator")), "{backend}");
        let r = app.post(&url, &reviewer, json!({"annotator": "bob", "comment": " "})).await;
        assert_eq!(r.json()["error"]["field"], "comment", "{backend}");
        assert_eq!(
            app.post(&url, &app.login("ann").await, json!({"annotator": "bob", "comment": "x"})).await.status,
            403
        );
        let r = app
            .post(&url, &reviewer, json!({"annotator": "bob", "comment": "the cube ends on the tray: check the score"}))
            .await;
        assert_eq!(r.status, 204, "{backend}: {}", r.text());
        assert_eq!(app.get(&queue, &reviewer).await.json(), json!([]), "{backend}: the item closed");
        assert_eq!(app.post(&url, &reviewer, json!({"annotator": "bob", "comment": "again"})).await.status, 404);

        // Bob's assignment is in progress again, his record the draft, the comment shown.
        let bob_auth = app.login("bob").await;
        let mine = app.get(&format!("/api/v1/me/assignments?project={}", p.id), &bob_auth).await.json();
        let id = mine[0]["id"].as_i64().expect("bob's assignment");
        let v = app.get(&format!("/api/v1/assignments/{id}"), &bob_auth).await.json();
        assert_eq!(v["assignment"]["status"], "in_progress", "{backend}");
        assert_eq!((&v["annotation"], &v["draft"]["form"]["score"]), (&Value::Null, &json!(30)), "{backend}");
        assert_eq!(v["returned"]["comment"], "the cube ends on the tray: check the score", "{backend}");
        assert_eq!(v["returned"]["reviewer"], "rev", "{backend}");
        let html = app.get(&format!("/projects/{}/queue", p.id), &bob_auth).await.text();
        assert!(html.contains("sent back by rev: the cube ends on the tray: check the score"), "{backend}: {html}");
        // Withdrawn: the agreement no longer counts it.
        let ag = app.get(&format!("/api/v1/projects/{}/agreement", p.id), &reviewer).await.json();
        assert_eq!(ag["batches"][0]["episodes"], 1, "{backend}: {ag}");
        assert_eq!(store.project_annotations(p.id).await.expect("annotations").len(), 1, "{backend}");

        // Bob keeps 30: after his new submit the two still disagree, and the item is back.
        let a = store.assignment(id).await.expect("assignment");
        store.submit(&a, &record(true, 30).to_string(), true, "[]", 1, 0).await.expect("submit");
        remeasure(&app, &p, ids[0]).await;
        assert_eq!(app.get(&queue, &reviewer).await.json().as_array().map(Vec::len), Some(1), "{backend}");
        let v = app.get(&format!("/api/v1/assignments/{id}"), &bob_auth).await.json();
        assert_eq!(v["returned"], Value::Null, "{backend}: answered");
        // The reviewer's page sends one back too, and lands on the queue when none is left.
        let item = app.get(&queue, &reviewer).await.json()[0]["id"].as_i64().expect("the reopened item");
        let html = app.get(&format!("/reconcile/{item}"), &reviewer).await.text();
        assert!(
            html.contains(r#"<form method="post" action="/reconcile/"#) && html.contains("id=\"send-back\""),
            "{backend}"
        );
        let form = b"annotator=ann&comment=check+the+grasp+phase".to_vec();
        let r = app
            .raw(
                Method::POST,
                &format!("/reconcile/{item}/send-back"),
                &reviewer,
                Some(form),
                "application/x-www-form-urlencoded",
            )
            .await;
        assert_eq!(r.status, 303, "{backend}: {}", r.text());
        assert_eq!(r.header("location"), Some(&*format!("/projects/{}/reconcile?notice=sent_back", p.id)), "{backend}");
    }
}
