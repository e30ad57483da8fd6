//! The authorization matrix: every route, walked by an anonymous client, an outsider, an
//! annotator, a reviewer, a lead and an admin, with session cookies and with API tokens, on
//! every backend. A resource of a project the caller is not in answers 404 and never leaks
//! its content.

mod common;

use axum::http::Method;
use cairn::domain::Role;
use common::{Auth, TestApp};
use serde_json::json;

const ACTORS: [(&str, Role); 5] = [
    ("outsider", Role::Lead), // a lead, but of no project here: role without membership is nothing
    ("ann", Role::Annotator),
    ("rev", Role::Reviewer),
    ("lee", Role::Lead),
    ("adm", Role::Admin),
];

struct Case {
    method: Method,
    path: String,
    body: Option<serde_json::Value>,
    form: Option<String>,
    multipart: bool,
    anonymous: u16,
    /// Expected status per actor, in the order of ACTORS.
    expect: [u16; 5],
}

fn api(method: Method, path: String, body: Option<serde_json::Value>, expect: [u16; 5]) -> Case {
    Case { method, path, body, form: None, multipart: false, anonymous: 401, expect }
}

fn upload(path: String, expect: [u16; 5]) -> Case {
    Case { method: Method::POST, path, body: None, form: None, multipart: true, anonymous: 401, expect }
}

fn page(method: Method, path: String, form: Option<&str>, expect: [u16; 5]) -> Case {
    Case { method, path, body: None, form: form.map(str::to_owned), multipart: false, anonymous: 303, expect }
}

/// Episodes the matrix reaches for: one in each project.
struct Episodes {
    in_p: i64,
    in_q: i64,
    /// The annotator's assignment on the episode in P.
    assignment: i64,
    /// The batches of those episodes.
    batch_p: i64,
    batch_q: i64,
    /// A (running) export of each project.
    export_p: i64,
    export_q: i64,
}

async fn walk(app: &TestApp, creds: &[Auth], round: &str, p: i64, q: i64, newbie: i64, eps: &Episodes) {
    let (ep, eq, a, bp, bq) = (eps.in_p, eps.in_q, eps.assignment, eps.batch_p, eps.batch_q);
    let (xp, xq) = (eps.export_p, eps.export_q);
    let leads = [404, 403, 403, 200, 200];
    let reviewers = [404, 403, 200, 200, 200];
    let protocol =
        serde_json::to_value(cairn::domain::protocol_spec::Protocol::for_task(cairn::domain::TaskType::PickPlace))
            .expect("protocol");
    let protocol_form = "required.success=on&phases=reach%0Agrasp&segment_count.min=2&segment_count.max=4&\
        expected_secs.min=30&expected_secs.max=60&thresholds.coverage=0.8&thresholds.speed=0.6&thresholds.ship=0.8&\
        thresholds.reconcile=0.6&thresholds.boundary_frames=3&thresholds.event_frames=5&thresholds.min_items=10&\
        overlap=2&tier1.min_confidence=0.9&tier1.spot_check=0.1";
    let assignee_only = [404, 200, 404, 404, 404];
    let member = [404, 200, 200, 200, 200];
    let admin_only = [404, 404, 404, 404, 200];
    let import_body = json!({"path": common::fixtures().join("aloha_raw.hdf5").display().to_string()});
    let cases = vec![
        api(Method::GET, format!("/api/v1/projects/{p}/episodes"), None, member),
        api(Method::GET, format!("/api/v1/projects/{q}/episodes"), None, admin_only),
        api(Method::GET, format!("/api/v1/projects/{p}/batches"), None, member),
        api(Method::GET, format!("/api/v1/projects/{q}/batches"), None, admin_only),
        api(Method::GET, format!("/api/v1/episodes/{ep}"), None, member),
        api(Method::GET, format!("/api/v1/episodes/{eq}"), None, admin_only),
        api(Method::GET, format!("/api/v1/episodes/{ep}/alignment"), None, member),
        api(Method::GET, format!("/api/v1/episodes/{ep}/flags"), None, member),
        api(Method::GET, format!("/api/v1/episodes/{eq}/flags"), None, admin_only),
        api(Method::GET, format!("/api/v1/projects/{p}/flags"), None, member),
        api(Method::GET, format!("/api/v1/projects/{q}/flags"), None, admin_only),
        api(Method::GET, format!("/api/v1/episodes/{ep}/prelabels"), None, reviewers),
        api(Method::GET, format!("/api/v1/episodes/{eq}/prelabels"), None, admin_only),
        api(Method::GET, format!("/api/v1/episodes/{eq}/alignment"), None, admin_only),
        api(Method::GET, format!("/api/v1/episodes/{ep}/cameras/cam_high/frames/0"), None, member),
        api(Method::GET, format!("/api/v1/episodes/{eq}/cameras/image/frames/0"), None, admin_only),
        api(Method::GET, format!("/api/v1/episodes/{ep}/cameras/cam_high/frames?start=0&count=4"), None, member),
        api(Method::GET, format!("/api/v1/episodes/{eq}/cameras/image/frames?start=0&count=4"), None, admin_only),
        api(Method::GET, format!("/api/v1/episodes/{ep}/cameras/cam_high/thumbnails?start=0&count=4"), None, member),
        api(Method::GET, format!("/api/v1/episodes/{eq}/cameras/image/thumbnails?start=0&count=4"), None, admin_only),
        api(Method::GET, format!("/api/v1/episodes/{ep}/streams/qpos"), None, member),
        api(Method::GET, format!("/api/v1/episodes/{eq}/streams/joint_positions"), None, admin_only),
        api(Method::GET, format!("/api/v1/episodes/{ep}/frames/0/values"), None, member),
        api(Method::GET, format!("/api/v1/episodes/{eq}/frames/0/values"), None, admin_only),
        api(Method::POST, format!("/api/v1/projects/{p}/import"), Some(import_body.clone()), [404, 403, 403, 200, 200]),
        api(Method::POST, format!("/api/v1/projects/{q}/import"), Some(import_body), [404, 404, 404, 404, 200]),
        upload(format!("/api/v1/projects/{p}/episodes"), [404, 403, 403, 200, 200]),
        api(Method::POST, format!("/api/v1/projects/{p}/next"), Some(json!({})), member),
        api(Method::POST, format!("/api/v1/projects/{q}/next"), Some(json!({})), admin_only),
        api(Method::GET, "/api/v1/me/assignments".into(), None, [200; 5]),
        // Flag and skip: the assignee only (a blank reason, so the walk changes nothing: 422
        // once allowed); the list and the return for leads (nothing is flagged: 404 once allowed).
        api(
            Method::POST,
            format!("/api/v1/assignments/{a}/skip"),
            Some(json!({"reason": " "})),
            [404, 422, 404, 404, 404],
        ),
        api(Method::GET, format!("/api/v1/projects/{p}/skipped"), None, leads),
        api(Method::GET, format!("/api/v1/projects/{q}/skipped"), None, admin_only),
        api(Method::POST, format!("/api/v1/projects/{p}/skipped/{ep}/return"), None, [404, 403, 403, 404, 404]),
        api(Method::POST, format!("/api/v1/projects/{q}/skipped/{eq}/return"), None, [404, 404, 404, 404, 404]),
        api(Method::GET, format!("/api/v1/me/assignments?project={q}"), None, admin_only),
        api(Method::GET, format!("/api/v1/assignments/{a}"), None, [404, 200, 404, 200, 200]),
        // The detectors' suggestions: the assignee only, and only when the protocol shows them
        // (it does not here: blind, 403; `suggestions_follow_the_protocol_flag` turns it on).
        api(Method::GET, format!("/api/v1/assignments/{a}/suggestions"), None, [404, 403, 404, 404, 404]),
        api(Method::PUT, format!("/api/v1/assignments/{a}/draft"), Some(json!({"frame": 3})), assignee_only),
        api(Method::POST, format!("/api/v1/assignments/{a}/heartbeat"), Some(json!({"active_ms": 10})), assignee_only),
        page(Method::GET, format!("/projects/{p}/queue"), None, member),
        page(Method::GET, format!("/projects/{q}/queue"), None, admin_only),
        page(Method::POST, format!("/projects/{p}/next"), Some(""), [404, 303, 303, 303, 303]),
        page(Method::GET, format!("/annotate/{a}"), None, assignee_only),
        // The admin's import above already put aloha_raw into Q, so its upload is "present".
        upload(format!("/api/v1/projects/{q}/episodes"), [404, 404, 404, 404, 200]),
        api(Method::GET, "/api/v1/me".into(), None, [200; 5]),
        api(Method::GET, "/api/v1/projects".into(), None, [200; 5]),
        api(Method::POST, "/api/v1/projects".into(), Some(json!({"task_type": "drawer"})), [201, 403, 403, 201, 201]),
        api(Method::GET, format!("/api/v1/projects/{p}"), None, [404, 200, 200, 200, 200]),
        api(Method::GET, format!("/api/v1/projects/{q}"), None, [404, 404, 404, 404, 200]),
        api(Method::GET, format!("/api/v1/projects/{p}/members"), None, [404, 200, 200, 200, 200]),
        api(Method::GET, format!("/api/v1/projects/{q}/members"), None, [404, 404, 404, 404, 200]),
        api(
            Method::POST,
            format!("/api/v1/projects/{p}/members"),
            Some(json!({"username": "newbie"})),
            [404, 403, 403, 200, 200],
        ),
        api(
            Method::POST,
            format!("/api/v1/projects/{q}/members"),
            Some(json!({"username": "newbie"})),
            [404, 404, 404, 404, 200],
        ),
        api(Method::DELETE, format!("/api/v1/projects/{p}/members/{newbie}"), None, [404, 403, 403, 204, 204]),
        api(Method::DELETE, format!("/api/v1/projects/{q}/members/{newbie}"), None, [404, 404, 404, 404, 204]),
        api(Method::GET, "/api/v1/me/tokens".into(), None, [200; 5]),
        api(Method::POST, "/api/v1/me/tokens".into(), Some(json!({"label": "matrix"})), [201; 5]),
        page(Method::GET, "/projects".into(), None, [200; 5]),
        page(Method::GET, format!("/projects/{p}"), None, [404, 200, 200, 200, 200]),
        page(Method::GET, format!("/projects/{q}"), None, [404, 404, 404, 404, 200]),
        page(Method::POST, format!("/projects/{p}/members"), Some("username=newbie"), [404, 403, 403, 303, 303]),
        page(Method::POST, format!("/projects/{q}/members"), Some("username=newbie"), [404, 404, 404, 404, 303]),
        page(Method::POST, format!("/projects/{p}/members/{newbie}/remove"), None, [404, 403, 403, 303, 303]),
        page(Method::GET, "/account".into(), None, [200; 5]),
        // Agreement, tier 1, halts and protocols (issue 5).
        api(Method::GET, format!("/api/v1/projects/{p}/agreement"), None, reviewers),
        api(Method::GET, format!("/api/v1/projects/{q}/agreement"), None, admin_only),
        api(Method::GET, format!("/api/v1/projects/{p}/agreement/history"), None, reviewers),
        api(Method::GET, format!("/api/v1/projects/{q}/agreement/history"), None, admin_only),
        api(Method::GET, format!("/api/v1/projects/{p}/tier1"), None, reviewers),
        api(Method::GET, format!("/api/v1/projects/{q}/tier1"), None, admin_only),
        // Correction rates (issue 11).
        api(Method::GET, format!("/api/v1/projects/{p}/corrections"), None, reviewers),
        api(Method::GET, format!("/api/v1/projects/{q}/corrections"), None, admin_only),
        // Allowed, but the batch is not halted: 409.
        api(
            Method::POST,
            format!("/api/v1/projects/{p}/batches/{bp}/reopen"),
            Some(json!({"note": "n"})),
            [404, 403, 403, 409, 409],
        ),
        api(
            Method::POST,
            format!("/api/v1/projects/{q}/batches/{bq}/reopen"),
            Some(json!({"note": "n"})),
            [404, 404, 404, 404, 409],
        ),
        api(
            Method::POST,
            format!("/api/v1/projects/{p}/batches/{bq}/reopen"),
            Some(json!({"note": "n"})),
            [404, 403, 403, 404, 404],
        ),
        api(Method::GET, format!("/api/v1/projects/{p}/protocol"), None, member),
        api(Method::GET, format!("/api/v1/projects/{q}/protocol"), None, admin_only),
        api(Method::PUT, format!("/api/v1/projects/{p}/protocol"), Some(protocol.clone()), [404, 403, 403, 201, 201]),
        api(Method::PUT, format!("/api/v1/projects/{q}/protocol"), Some(protocol), [404, 404, 404, 404, 201]),
        api(
            Method::POST,
            format!("/api/v1/projects/{p}/protocol/notes"),
            Some(json!({"text": "n"})),
            [404, 403, 201, 201, 201],
        ),
        api(
            Method::POST,
            format!("/api/v1/projects/{q}/protocol/notes"),
            Some(json!({"text": "n"})),
            [404, 404, 404, 404, 201],
        ),
        api(
            Method::POST,
            format!("/api/v1/projects/{p}/prelabels"),
            Some(json!({"source": "s", "labels": []})),
            [404, 403, 403, 200, 200],
        ),
        api(Method::GET, format!("/api/v1/reconciliation?project={p}"), None, reviewers),
        api(Method::GET, format!("/api/v1/reconciliation?project={q}"), None, admin_only),
        page(Method::GET, format!("/projects/{p}/dashboard"), None, reviewers),
        page(Method::GET, format!("/projects/{q}/dashboard"), None, admin_only),
        page(Method::GET, format!("/projects/{p}/reconcile"), None, reviewers),
        // Batch review and the episode browser (issue 13): bulk actions for leads (an include
        // of an episode that is not excluded changes nothing: 200 once allowed); the browser
        // for reviewers; the ingest page for leads.
        api(
            Method::POST,
            format!("/api/v1/projects/{p}/bulk"),
            Some(json!({"action": "include", "episode_ids": [ep]})),
            [404, 403, 403, 200, 200],
        ),
        api(
            Method::POST,
            format!("/api/v1/projects/{q}/bulk"),
            Some(json!({"action": "include", "episode_ids": [eq]})),
            [404, 404, 404, 404, 200],
        ),
        // Applied clock offsets and robot limits (issue 11): leads. Setting 0 where it is 0
        // changes nothing; the other project's episode names no camera of it (422 once allowed).
        api(
            Method::POST,
            format!("/api/v1/episodes/{ep}/clock-offsets"),
            Some(json!({"camera": "cam_high", "offset_ms": 0})),
            [404, 403, 403, 200, 200],
        ),
        api(
            Method::POST,
            format!("/api/v1/episodes/{eq}/clock-offsets"),
            Some(json!({"camera": "no-such-camera", "offset_ms": 0})),
            [404, 404, 404, 404, 422],
        ),
        page(
            Method::POST,
            format!("/episodes/{ep}/clock-offsets"),
            Some("camera=cam_high&offset_ms=0"),
            [404, 403, 403, 303, 303],
        ),
        api(Method::GET, format!("/api/v1/projects/{p}/robot-limits"), None, member),
        api(Method::GET, format!("/api/v1/projects/{q}/robot-limits"), None, admin_only),
        api(Method::PUT, format!("/api/v1/projects/{p}/robot-limits"), Some(json!({"robots": []})), leads),
        api(Method::PUT, format!("/api/v1/projects/{q}/robot-limits"), Some(json!({"robots": []})), admin_only),
        page(Method::POST, format!("/projects/{p}/robot-limits"), Some("limits="), [404, 403, 403, 303, 303]),
        page(Method::POST, format!("/projects/{q}/robot-limits"), Some("limits="), [404, 404, 404, 404, 303]),
        page(Method::GET, format!("/projects/{p}/episodes"), None, reviewers),
        page(Method::GET, format!("/episodes/{ep}"), None, reviewers),
        page(Method::GET, format!("/episodes/{eq}"), None, admin_only),
        page(Method::GET, format!("/projects/{q}/episodes"), None, admin_only),
        page(Method::GET, format!("/projects/{p}/upload"), None, leads),
        page(Method::GET, format!("/projects/{q}/upload"), None, admin_only),
        page(Method::GET, format!("/projects/{p}/batches/{bp}/review"), None, leads),
        page(Method::GET, format!("/projects/{q}/batches/{bq}/review"), None, admin_only),
        page(
            Method::POST,
            format!("/projects/{p}/batches/{bp}/review"),
            Some(&format!("action=include&episode={ep}")),
            leads,
        ),
        page(Method::GET, format!("/projects/{p}/skipped"), None, leads),
        page(Method::GET, format!("/projects/{q}/skipped"), None, admin_only),
        page(Method::POST, format!("/projects/{p}/skipped/{ep}/return"), Some(""), [404, 403, 403, 404, 404]),
        page(Method::GET, format!("/projects/{p}/protocol"), None, member),
        page(Method::GET, format!("/projects/{q}/protocol"), None, admin_only),
        page(Method::POST, format!("/projects/{p}/protocol"), Some(protocol_form), [404, 403, 403, 200, 200]),
        page(Method::POST, format!("/projects/{q}/protocol"), Some(protocol_form), [404, 404, 404, 404, 200]),
        page(Method::POST, format!("/projects/{p}/protocol/notes"), Some("text=n"), [404, 403, 303, 303, 303]),
        page(Method::POST, format!("/projects/{p}/batches/{bp}/reopen"), Some("note=n"), [404, 403, 403, 409, 409]),
        page(Method::POST, format!("/projects/{q}/batches/{bq}/reopen"), Some("note=n"), [404, 404, 404, 404, 409]),
        // Exports (issue 10): leads and admins. Allowed, but nothing is ready: 409; the
        // exports are still running, so a download is 409 too. Starting one in a project the
        // caller is not a member of is 404, as for one that does not exist.
        api(
            Method::POST,
            format!("/api/v1/projects/{p}/exports"),
            Some(json!({"format": "jsonl"})),
            [404, 403, 403, 409, 409],
        ),
        api(
            Method::POST,
            format!("/api/v1/projects/{q}/exports"),
            Some(json!({"format": "jsonl"})),
            [404, 404, 404, 404, 409],
        ),
        api(Method::GET, format!("/api/v1/projects/{p}/exports"), None, leads),
        api(Method::GET, format!("/api/v1/projects/{q}/exports"), None, admin_only),
        api(Method::GET, format!("/api/v1/exports/{xp}"), None, leads),
        api(Method::GET, format!("/api/v1/exports/{xq}"), None, admin_only),
        api(Method::GET, format!("/api/v1/exports/{xp}/download"), None, [404, 403, 403, 409, 409]),
        api(Method::GET, format!("/api/v1/exports/{xq}/download"), None, [404, 404, 404, 404, 409]),
        // The audit log (issue 15): admins only, whatever the projects.
        api(Method::GET, "/api/v1/audit".into(), None, [403, 403, 403, 403, 200]),
        page(Method::GET, "/admin/audit".into(), None, [403, 403, 403, 403, 200]),
        // User administration (issue 13): admins only. The create carries an invalid name and
        // the change is empty, so the walk changes nothing (422 and 200 once allowed).
        api(Method::GET, "/api/v1/users".into(), None, [403, 403, 403, 403, 200]),
        api(
            Method::POST,
            "/api/v1/users".into(),
            Some(json!({"username": "-bad", "role": "annotator"})),
            [403, 403, 403, 403, 422],
        ),
        api(Method::PATCH, format!("/api/v1/users/{newbie}"), Some(json!({})), [403, 403, 403, 403, 200]),
        page(Method::GET, "/admin/users".into(), None, [403, 403, 403, 403, 200]),
        page(Method::POST, "/admin/users".into(), Some("username=-bad&role=annotator"), [403, 403, 403, 403, 422]),
        page(Method::POST, format!("/admin/users/{newbie}"), Some("action=nothing"), [403, 403, 403, 403, 422]),
    ];
    let mut serial = 0;
    for case in &cases {
        let callers = std::iter::once((&Auth::None, case.anonymous, "anonymous"))
            .chain(creds.iter().zip(case.expect).zip(ACTORS).map(|((a, e), (name, _))| (a, e, name)));
        for (auth, expected, who) in callers {
            // Put the state back so each call sees the same starting point.
            app.state.store.add_member(p, newbie, 0).await.expect("re-add");
            app.state.store.add_member(q, newbie, 0).await.expect("re-add");
            serial += 1;
            let resp = if case.multipart {
                // aloha_raw is already in P, so an allowed upload answers 200 "already present".
                let file = std::fs::read(common::fixtures().join("aloha_raw.hdf5")).expect("fixture");
                let (body, ct) = common::multipart(&[("batch", "b1")], "aloha_raw.hdf5", &file);
                app.raw(case.method.clone(), &case.path, auth, Some(body), &ct).await
            } else if let Some(form) = &case.form {
                app.raw(
                    case.method.clone(),
                    &case.path,
                    auth,
                    Some(form.clone().into_bytes()),
                    "application/x-www-form-urlencoded",
                )
                .await
            } else if [Method::POST, Method::PUT, Method::PATCH].contains(&case.method) {
                let mut body = case.body.clone().unwrap_or(json!({}));
                if case.path == "/api/v1/projects" {
                    body["name"] = json!(format!("made by {who} {round} {serial}"));
                }
                app.call(case.method.clone(), &case.path, auth, Some(body)).await
            } else {
                app.call(case.method.clone(), &case.path, auth, None).await
            };
            assert_eq!(
                resp.status.as_u16(),
                expected,
                "{} {} as {who} ({auth:?}): {}",
                case.method,
                case.path,
                resp.text()
            );
            if expected == 404 {
                assert!(!resp.text().contains("Secret lab"), "a 404 must not leak the other project's content");
                assert!(!resp.text().contains("flat_ns"), "a 404 must not leak an episode's content");
            }
        }
    }
}

#[tokio::test]
async fn every_route_for_every_role_with_cookies_and_tokens() {
    for db in common::backends().await {
        let backend = db.backend;
        let mut config = db.config();
        config.import_roots = vec![common::fixtures()];
        let app = TestApp::with_config(db, config).await;
        let store = app.state.store.clone();
        let mut users = Vec::new();
        for (name, role) in ACTORS {
            users.push(app.user(name, role).await);
        }
        let newbie = app.user("newbie", Role::Annotator).await;
        let p = store.create_project("Kitchen", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
        let q = store.create_project("Secret lab", cairn::domain::TaskType::Assembly, None, 0).await.expect("q");
        for u in &users[1..4] {
            store.add_member(p.id, u.id, 0).await.expect("member");
        }
        let in_p = common::ingest_fixture(&app, p.id, "b1", "aloha_raw.hdf5").await;
        // A second episode, so that every member can be handed one of P's four slots.
        common::ingest_fixture(&app, p.id, "b1", "flat.hdf5").await;
        let in_q = common::ingest_fixture(&app, q.id, "b1", "flat_ns.hdf5").await;
        let assignment = store.next_assignment(p.id, users[1].id, 0).await.expect("next").expect("an assignment").id;
        let batch_of = |e: i64| {
            let store = store.clone();
            async move { store.episode(e).await.expect("episode").episode.batch_id }
        };
        let export_p = store.create_export(p.id, None, "jsonl", "{}", 0).await.expect("export");
        let export_q = store.create_export(q.id, None, "jsonl", "{}", 0).await.expect("export");
        let eps = Episodes {
            in_p,
            in_q,
            assignment,
            batch_p: batch_of(in_p).await,
            batch_q: batch_of(in_q).await,
            export_p,
            export_q,
        };

        let mut cookies = Vec::new();
        for (name, _) in ACTORS {
            cookies.push(app.login(name).await);
        }
        walk(&app, &cookies, "cookie", p.id, q.id, newbie.id, &eps).await;

        let mut tokens = Vec::new();
        for u in &users {
            let t = cairn::auth::secret::new_api_token();
            store.create_token(u.id, &cairn::auth::secret::storage_hash(&t), "matrix", 0).await.expect("token");
            tokens.push(Auth::Bearer(t));
        }
        walk(&app, &tokens, "token", p.id, q.id, newbie.id, &eps).await;

        // What each actor sees in the project list is exactly their projects.
        for (auth, (name, _)) in cookies.iter().zip(ACTORS) {
            let list = app.get("/api/v1/projects", auth).await.json();
            let names: Vec<&str> = list.as_array().expect("array").iter().filter_map(|p| p["name"].as_str()).collect();
            match name {
                "adm" => assert!(names.contains(&"Kitchen") && names.contains(&"Secret lab"), "{backend}"),
                "outsider" => assert!(names.iter().all(|n| n.starts_with("made by outsider")), "{backend}: {names:?}"),
                _ => {
                    assert!(names.contains(&"Kitchen") && !names.contains(&"Secret lab"), "{backend}: {name} {names:?}")
                }
            }
        }
    }
}

/// The suggestions route with the protocol's flag on: the assignee gets 200 (everyone else
/// still 404: an assignment is its assignee's); off again, 403.
#[tokio::test]
async fn suggestions_follow_the_protocol_flag() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let mut users = Vec::new();
        for (name, role) in ACTORS {
            users.push(app.user(name, role).await);
        }
        let p = store.create_project("Kitchen", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
        for u in &users[1..4] {
            store.add_member(p.id, u.id, 0).await.expect("member");
        }
        common::ingest_fixture(&app, p.id, "b1", "aloha_raw.hdf5").await;
        let a = store.next_assignment(p.id, users[1].id, 0).await.expect("next").expect("an assignment").id;
        let mut cookies = Vec::new();
        for (name, _) in ACTORS {
            cookies.push(app.login(name).await);
        }
        let url = format!("/api/v1/projects/{}/protocol", p.id);
        let path = format!("/api/v1/assignments/{a}/suggestions");
        for (on, expect) in [(true, [404, 200, 404, 404, 404]), (false, [404, 403, 404, 404, 404])] {
            let mut protocol = app.get(&url, &cookies[3]).await.json()["protocol"].clone();
            protocol["detectors"]["suggestions_for_annotators"] = json!(on);
            let r = app.call(Method::PUT, &url, &cookies[3], Some(protocol)).await;
            assert_eq!(r.status.as_u16(), 201, "{backend}: {}", r.text());
            assert_eq!(app.call(Method::GET, &path, &Auth::None, None).await.status.as_u16(), 401, "{backend}");
            for ((auth, want), (who, _)) in cookies.iter().zip(expect).zip(ACTORS) {
                let r = app.call(Method::GET, &path, auth, None).await;
                assert_eq!(r.status.as_u16(), want, "{backend}: flag {on}, {who}: {}", r.text());
            }
        }
    }
}
