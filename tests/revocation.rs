//! The access cache's bound, on every backend: a revocation made by another instance (here a
//! second store over the same database, as another `cairn serve` would write) is refused within
//! `ACCESS_TTL` (1 s) plus a margin; one made through this instance's API is refused at once.

mod common;

use axum::http::{Method, StatusCode};
use cairn::auth::secret;
use cairn::clock::system_ms;
use cairn::domain::Role;
use cairn::state::ACCESS_TTL;
use common::{Auth, TestApp};
use serde_json::json;
use std::time::{Duration, Instant};

/// Slack for a loaded machine and a debug build on top of the bound itself.
const MARGIN: Duration = Duration::from_millis(500);

/// Asks `path` until it answers `want`; returns how long that took. Fails past the bound.
async fn refused_within(app: &TestApp, path: &str, auth: &Auth, want: StatusCode, what: &str) -> Duration {
    let t = Instant::now();
    loop {
        let got = app.get(path, auth).await.status;
        if got == want {
            let took = t.elapsed();
            assert!(took <= ACCESS_TTL + MARGIN, "{what}: refused only after {took:?}");
            return took;
        }
        assert!(t.elapsed() <= ACCESS_TTL + MARGIN, "{what}: still {got} after {:?}", t.elapsed());
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

async fn token(app: &TestApp, user_id: i64) -> (Auth, i64) {
    let t = secret::new_api_token();
    let row = app.state.store.create_token(user_id, &secret::storage_hash(&t), "t", system_ms()).await.expect("token");
    (Auth::Bearer(t), row.id)
}

#[tokio::test]
async fn revocations_by_another_instance_take_effect_within_the_bound() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let other = app.db.store().await; // another instance's writes: no epoch of ours is bumped
        let admin = app.user("root", Role::Admin).await;
        let ann = app.user("ann", Role::Annotator).await;
        let lee = app.user("lee", Role::Lead).await;
        let p = app.state.store.create_project("p", cairn::domain::TaskType::Bimanual, Some(admin.id), 0).await;
        let p = p.expect("project").id;
        for u in [ann.id, lee.id] {
            app.state.store.add_member(p, u, 0).await.expect("member");
        }
        let project = format!("/api/v1/projects/{p}");
        let (ann_token, ann_token_id) = token(&app, ann.id).await;
        let ann_cookie = app.login("ann").await;
        let (lee_token, _) = token(&app, lee.id).await;
        for auth in [&ann_token, &ann_cookie, &lee_token] {
            assert_eq!(app.get(&project, auth).await.status, StatusCode::OK, "warm");
        }
        let skipped = format!("{project}/skipped");
        assert_eq!(app.get(&skipped, &lee_token).await.status, StatusCode::OK, "a lead's route");

        // A removed membership: the project is a 404 again.
        other.remove_member(p, ann.id).await.expect("remove");
        let took = refused_within(&app, &project, &ann_token, StatusCode::NOT_FOUND, "removed member").await;
        eprintln!("{}: membership removal took {took:?}", app.db.backend);
        // A role change: a lead made annotator loses the lead's routes.
        other.set_role("lee", Role::Annotator).await.expect("role");
        refused_within(&app, &skipped, &lee_token, StatusCode::FORBIDDEN, "demoted lead").await;
        // A deleted token.
        other.delete_token(ann.id, ann_token_id).await.expect("delete token");
        refused_within(&app, "/api/v1/me", &ann_token, StatusCode::UNAUTHORIZED, "deleted token").await;
        // A disabled user: their session ends.
        assert_eq!(app.get("/api/v1/me", &ann_cookie).await.status, StatusCode::OK);
        other.disable_user("ann").await.expect("disable");
        refused_within(&app, "/api/v1/me", &ann_cookie, StatusCode::UNAUTHORIZED, "disabled user").await;
    }
}

#[tokio::test]
async fn revocations_through_this_instance_take_effect_at_once() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let admin = app.user("root", Role::Admin).await;
        let ann = app.user("ann", Role::Annotator).await;
        let root = app.login("root").await;
        let p = app.post("/api/v1/projects", &root, json!({"name": "p", "task_type": "bimanual"})).await;
        assert_eq!(p.status, StatusCode::CREATED, "{}", p.text());
        let p = p.json()["id"].as_i64().expect("id");
        let project = format!("/api/v1/projects/{p}");
        let add = app.post(&format!("{project}/members"), &root, json!({"username": "ann"})).await;
        assert!(add.status.is_success(), "{}", add.text());
        let (ann_token, ann_token_id) = token(&app, ann.id).await;
        let ann_cookie = app.login("ann").await;
        assert_eq!(app.get(&project, &ann_token).await.status, StatusCode::OK);
        assert_eq!(app.get(&project, &ann_cookie).await.status, StatusCode::OK);

        let gone = app.call(Method::DELETE, &format!("{project}/members/{}", ann.id), &root, None).await;
        assert_eq!(gone.status, StatusCode::NO_CONTENT, "{}", gone.text());
        assert_eq!(app.get(&project, &ann_token).await.status, StatusCode::NOT_FOUND, "membership, at once");
        let add = app.post(&format!("{project}/members"), &root, json!({"username": "ann"})).await;
        assert!(add.status.is_success());
        assert_eq!(app.get(&project, &ann_token).await.status, StatusCode::OK, "a new membership, at once");

        let ann_own = app.login("ann").await;
        let tok = app.call(Method::DELETE, &format!("/api/v1/me/tokens/{ann_token_id}"), &ann_own, None).await;
        assert!(tok.status.is_success(), "{}", tok.text());
        assert_eq!(app.get("/api/v1/me", &ann_token).await.status, StatusCode::UNAUTHORIZED, "token, at once");

        let ann_path = format!("/api/v1/users/{}", ann.id);
        let role = app.call(Method::PATCH, &ann_path, &root, Some(json!({"role": "lead"}))).await;
        assert!(role.status.is_success(), "{}", role.text());
        let me = app.get("/api/v1/me", &ann_cookie).await;
        assert_eq!(me.json()["user"]["role"], "lead", "a role change, at once");

        let off = app.call(Method::PATCH, &ann_path, &root, Some(json!({"disabled": true}))).await;
        assert!(off.status.is_success(), "{}", off.text());
        assert_eq!(app.get("/api/v1/me", &ann_cookie).await.status, StatusCode::UNAUTHORIZED, "disabled, at once");
        assert_eq!(app.call(Method::DELETE, "/api/v1/session", &root, None).await.status, StatusCode::NO_CONTENT);
        assert_eq!(app.get("/api/v1/me", &root).await.status, StatusCode::UNAUTHORIZED, "logged out, at once");
        let _ = admin;
    }
}
