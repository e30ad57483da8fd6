//! The audit log (issue 15): memberships, protocol saves, pre-label imports and exports done
//! through the API, and account changes done at the command line, are recorded with who did
//! them; admins read them newest first (API and page, text escaped); nobody else can. Both
//! databases.

mod common;

use cairn::domain::Role;
use common::{Auth, TestApp};
use serde_json::{Value, json};
use std::process::{Command, Stdio};

fn actions(entries: &Value) -> Vec<(String, String, String)> {
    entries
        .as_array()
        .expect("entries")
        .iter()
        .map(|e| {
            let s = |k: &str| e[k].as_str().unwrap_or_default().to_owned();
            (s("actor"), s("action"), s("subject"))
        })
        .collect()
}

#[tokio::test]
async fn audited_actions_are_recorded_with_their_actor_and_only_admins_read_them() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        app.user("adm", Role::Admin).await;
        app.user("lee", Role::Lead).await;
        app.user("ann", Role::Annotator).await;
        let (adm, lee) = (app.login("adm").await, app.login("lee").await);
        let r = app.post("/api/v1/projects", &lee, json!({"name": "<b>Kitchen</b>", "task_type": "pick-place"})).await;
        assert_eq!(r.status, 201, "{}", r.text());
        let p = r.json()["id"].as_i64().expect("id");
        common::ingest_fixture(&app, p, "b", "flat.hdf5").await;
        let r = app.post(&format!("/api/v1/projects/{p}/members"), &lee, json!({"username": "ann"})).await;
        assert_eq!(r.status, 200, "{}", r.text());
        let ann_id = app.state.store.user_by_name("ann").await.expect("ann").id;
        let r =
            app.call(axum::http::Method::DELETE, &format!("/api/v1/projects/{p}/members/{ann_id}"), &lee, None).await;
        assert!(r.status.is_success(), "{}", r.text());
        let url = format!("/api/v1/projects/{p}/protocol");
        let body = app.get(&url, &lee).await.json()["protocol"].clone();
        assert_eq!(app.call(axum::http::Method::PUT, &url, &lee, Some(body)).await.status, 201);
        let labels = json!({"source": "vlm", "labels": [{"episode": "flat.hdf5", "success": true, "confidence": 0.9}]});
        assert_eq!(app.post(&format!("/api/v1/projects/{p}/prelabels"), &lee, labels).await.status, 200);
        let r = app
            .post(&format!("/api/v1/projects/{p}/exports"), &lee, json!({"format": "jsonl", "include_unready": true}))
            .await;
        let exported = r.status == 202;
        // At the command line: an operator changes a role.
        let out = Command::new(env!("CARGO_BIN_EXE_cairn"))
            .arg("--data-dir")
            .arg(app.db.dir.path())
            .arg("--database-url")
            .arg(&app.db.url)
            .args(["user", "set-role", "ann", "reviewer"])
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .output()
            .expect("cairn");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        // An export at the command line is audited like one through the API (it starts even
        // though nothing in it is labelled, and then fails saying so).
        let out_dir = tempfile::tempdir().expect("tmp");
        let dest = out_dir.path().join("x").display().to_string();
        Command::new(env!("CARGO_BIN_EXE_cairn"))
            .arg("--data-dir")
            .arg(app.db.dir.path())
            .arg("--database-url")
            .arg(&app.db.url)
            .args(["export", "--project", &p.to_string(), "--format", "jsonl", "--include-unready", "--out", &dest])
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .output()
            .expect("cairn export");

        let r = app.get("/api/v1/audit", &adm).await;
        assert_eq!(r.status, 200, "{}", r.text());
        let mut want = vec![
            ("operator (cli)", "export_started", format!("export to {dest}")),
            ("operator (cli)", "role_changed", "user ann".to_owned()),
            ("lee", "prelabels_imported", "pre-labels from vlm".to_owned()),
            ("lee", "protocol_saved", "protocol v2".to_owned()),
            ("lee", "member_removed", "user ann".to_owned()),
            ("lee", "member_added", "user ann".to_owned()),
            ("lee", "project_created", "project <b>Kitchen</b>".to_owned()),
        ];
        if exported {
            let id = r.json()[2]["detail"]["export_id"].as_i64().unwrap_or(0);
            want.insert(2, ("lee", "export_started", format!("export {id}")));
        }
        let got = actions(&r.json());
        let want: Vec<(String, String, String)> =
            want.into_iter().map(|(a, b, c)| (a.to_owned(), b.to_owned(), c)).collect();
        assert_eq!(got, want, "{backend}: newest first");
        let entries = r.json();
        assert_eq!(entries[1]["detail"], json!({"from": "annotator", "to": "reviewer"}), "{backend}");
        assert_eq!(entries[0]["detail"]["out"], dest.as_str(), "{backend}");
        let last_api = entries.as_array().expect("a").iter().find(|e| e["actor"] == "lee").expect("lee's entry");
        assert!(entries[0]["actor_id"].is_null() && last_api["actor_id"].is_i64(), "{backend}");
        // Paging: the two oldest, then nothing older.
        let last = entries.as_array().expect("a").last().expect("entry")["id"].as_i64().expect("id");
        let page = app.get(&format!("/api/v1/audit?limit=2&before={}", last + 2), &adm).await.json();
        assert_eq!(actions(&page).len(), 2);
        assert_eq!(app.get(&format!("/api/v1/audit?before={last}"), &adm).await.json(), json!([]));
        assert_eq!(app.get("/api/v1/audit?limit=0", &adm).await.json()["error"]["field"], "limit");
        // Nobody but admins; the page escapes what it shows.
        assert_eq!(app.get("/api/v1/audit", &lee).await.status, 403);
        assert_eq!(app.get("/api/v1/audit", &Auth::None).await.status, 401);
        let html = app.get("/admin/audit", &adm).await;
        assert_eq!(html.status, 200);
        let text = html.text();
        let row = text.lines().filter(|l| l.contains("Kitchen")).collect::<Vec<_>>().join("\n");
        assert!(
            text.contains("&#60;b&#62;Kitchen&#60;/b&#62;") && !text.contains("<b>Kitchen</b>"),
            "{backend}: escaped: {row}"
        );
        assert!(text.contains("role_changed") && text.contains("operator (cli)"), "{backend}");
        assert_eq!(app.get("/admin/audit", &lee).await.status, 403);
    }
}

/// User administration over the API (admins): create with a generated password shown once,
/// change the role, disable and enable, reset the password; every change audited with the
/// admin as actor; an admin cannot lock themselves out. Both databases.
#[tokio::test]
async fn admins_manage_accounts_and_every_change_is_audited() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let adm = app.user("adm", Role::Admin).await;
        app.user("lee", Role::Lead).await;
        let admin = app.login("adm").await;
        let login = |name: &'static str, pw: String| {
            let app = &app;
            async move {
                app.post("/api/v1/session", &Auth::None, json!({"username": name, "password": pw}))
                    .await
                    .status
                    .as_u16()
            }
        };
        assert_eq!(app.get("/api/v1/users", &app.login("lee").await).await.status, 403, "{backend}: admins only");
        let r = app.post("/api/v1/users", &admin, json!({"username": "newann", "role": "annotator"})).await;
        assert_eq!(r.status, 201, "{backend}: {}", r.text());
        let created = r.json();
        let pw = created["password"].as_str().expect("password shown once").to_owned();
        assert_eq!(pw.len(), 20);
        let id = created["user"]["id"].as_i64().expect("id");
        assert_eq!(login("newann", pw.clone()).await, 200, "{backend}: the generated password works");
        assert_eq!(app.post("/api/v1/users", &admin, json!({"username": "newann", "role": "lead"})).await.status, 409);
        let listed = app.get("/api/v1/users", &admin).await.json();
        assert!(listed.as_array().expect("users").iter().any(|u| u["username"] == "newann"), "{backend}");

        let patch = |body: Value| {
            let (app, admin) = (&app, &admin);
            async move { app.call(axum::http::Method::PATCH, &format!("/api/v1/users/{id}"), admin, Some(body)).await }
        };
        let r = patch(json!({"role": "reviewer"})).await;
        assert_eq!((r.status.as_u16(), r.json()["user"]["role"].as_str()), (200, Some("reviewer")), "{backend}");
        assert!(r.json().get("password").is_none(), "{backend}: no password unless reset");
        assert_eq!(patch(json!({"disabled": true})).await.json()["user"]["disabled"], true);
        assert_eq!(login("newann", pw.clone()).await, 401, "{backend}: disabled");
        assert_eq!(patch(json!({"disabled": false})).await.json()["user"]["disabled"], false);
        assert_eq!(login("newann", pw.clone()).await, 200, "{backend}: enabled again");
        let reset = patch(json!({"reset_password": true})).await.json();
        let new_pw = reset["password"].as_str().expect("new password").to_owned();
        assert_ne!(new_pw, pw);
        assert_eq!(login("newann", pw).await, 401, "{backend}: the old password is gone");
        assert_eq!(login("newann", new_pw).await, 200, "{backend}");
        // No lock-out: an admin cannot demote or disable their own account.
        let own = format!("/api/v1/users/{}", adm.id);
        for body in [json!({"role": "lead"}), json!({"disabled": true})] {
            let r = app.call(axum::http::Method::PATCH, &own, &admin, Some(body.clone())).await;
            assert_eq!(r.status, 409, "{backend}: {body}");
        }
        assert_eq!(patch(json!({"role": "boss"})).await.status, 422, "{backend}: an unknown role");

        let log = actions(&app.get("/api/v1/audit?limit=20", &admin).await.json());
        let mine: Vec<&str> =
            log.iter().filter(|(a, _, s)| a == "adm" && s == "user newann").map(|(_, x, _)| x.as_str()).collect();
        assert_eq!(
            mine,
            ["password_set", "user_enabled", "user_disabled", "role_changed", "user_created"],
            "{backend}: newest first: {log:?}"
        );
    }
}

/// The project page's add-member picker lists the active accounts that are not members yet,
/// to leads only (annotators learn no names from it).
#[tokio::test]
async fn leads_pick_new_members_from_the_accounts_that_are_not_members() {
    let app = TestApp::new(common::sqlite()).await;
    let lee = app.user("lee", Role::Lead).await;
    let ann = app.user("ann", Role::Annotator).await;
    app.user("bob", Role::Annotator).await;
    app.user("gone", Role::Annotator).await;
    app.state.store.disable_user("gone").await.expect("disable");
    let p = app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
    app.state.store.add_member(p.id, ann.id, 0).await.expect("member");
    let html = app.get(&format!("/projects/{}", p.id), &app.login("lee").await).await.text();
    let picker = html.split("<datalist id=\"member-candidates\">").nth(1).and_then(|r| r.split("</datalist>").next());
    assert_eq!(picker, Some(r#"<option value="bob">"#), "{html}");
    let html = app.get(&format!("/projects/{}", p.id), &app.login("ann").await).await.text();
    assert!(!html.contains(r#"<option value="bob">"#), "annotators see no picker");
}
