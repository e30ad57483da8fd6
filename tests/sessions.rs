//! Sessions, cookies, CSRF and login rate limiting, on every backend.

mod common;

use axum::http::{Method, StatusCode};
use cairn::domain::Role;
use common::{Auth, PASSWORD, TestApp};
use serde_json::json;
use std::sync::Arc;

fn login_body(user: &str, password: &str) -> serde_json::Value {
    json!({"username": user, "password": password})
}

#[tokio::test]
async fn login_sets_a_hardened_cookie_and_rotates_the_id() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        app.user("ann", Role::Annotator).await;
        let r = app.post("/api/v1/session", &Auth::None, login_body("ann", PASSWORD)).await;
        assert_eq!(r.status, StatusCode::OK);
        assert_eq!(r.json()["user"]["username"], "ann");
        assert!(r.json()["user"].get("password_hash").is_none());
        let set = r.header("set-cookie").expect("set-cookie").to_owned();
        for attr in ["HttpOnly", "SameSite=Lax", "Path=/", "Max-Age=43200"] {
            assert!(set.contains(attr), "{set} lacks {attr}");
        }
        assert!(!set.contains("Secure"), "plain HTTP by default");
        let first = r.session_cookie().expect("cookie");
        // The id is 128 random bits and only its hash is stored.
        let id = first.split_once('=').expect("pair").1;
        assert_eq!(id.len(), 32);
        assert!(app.state.store.session(id).await.expect("lookup").is_none(), "raw id must not be the key");
        let hashed = cairn::auth::secret::storage_hash(id);
        assert!(app.state.store.session(&hashed).await.expect("lookup").is_some());

        // Logging in again from the same browser issues a new id and ends the old session.
        let r2 = app.post("/api/v1/session", &Auth::Cookie(first.clone()), login_body("ann", PASSWORD)).await;
        let second = r2.session_cookie().expect("cookie");
        assert_ne!(first, second);
        assert_eq!(app.get("/api/v1/me", &Auth::Cookie(first.clone())).await.status, StatusCode::UNAUTHORIZED);
        assert_eq!(app.get("/api/v1/me", &Auth::Cookie(second.clone())).await.status, StatusCode::OK);

        // Logout deletes the session server-side, not just the cookie.
        let out = app.call(Method::DELETE, "/api/v1/session", &Auth::Cookie(second.clone()), None).await;
        assert_eq!(out.status, StatusCode::NO_CONTENT);
        assert!(out.header("set-cookie").expect("clears").contains("Max-Age=0"));
        assert_eq!(app.get("/api/v1/me", &Auth::Cookie(second)).await.status, StatusCode::UNAUTHORIZED);
        assert!(app.state.store.session(&hashed).await.expect("lookup").is_none());
    }
}

#[tokio::test]
async fn secure_mode_uses_the_host_prefix() {
    let db = common::sqlite();
    let mut config = db.config();
    config.secure_cookies = true;
    let app = TestApp::with_config(db, config).await;
    app.user("ann", Role::Annotator).await;
    let r = app
        .raw(
            Method::POST,
            "/api/v1/session",
            &Auth::CookieNoOrigin(String::new()),
            Some(login_body("ann", PASSWORD).to_string().into_bytes()),
            "application/json",
        )
        .await;
    // Over HTTPS the expected origin is https://…; the plain-http test origin is refused.
    assert_eq!(r.status, StatusCode::FORBIDDEN, "{}", r.text());
    let req = axum::http::Request::builder()
        .method(Method::POST)
        .uri("/api/v1/session")
        .header("host", "cairn.test")
        .header("origin", "https://cairn.test")
        .header("content-type", "application/json")
        .body(axum::body::Body::from(login_body("ann", PASSWORD).to_string()))
        .expect("req");
    let resp = tower::ServiceExt::oneshot(app.router.clone(), req).await.expect("resp");
    assert_eq!(resp.status(), StatusCode::OK);
    let set = resp.headers()["set-cookie"].to_str().expect("ascii").to_owned();
    assert!(set.starts_with("__Host-cairn_session="), "{set}");
    assert!(set.contains("; Secure") && set.contains("Path=/") && !set.contains("Domain"), "{set}");
}

#[tokio::test]
async fn sessions_expire_when_idle_and_absolutely() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        app.user("ann", Role::Annotator).await;
        let minute = 60_000;
        // Idle: 1 h without a request ends the session.
        let a = app.login("ann").await;
        app.state.clock.advance(59 * minute);
        assert_eq!(app.get("/api/v1/me", &a).await.status, StatusCode::OK, "59 min idle is fine");
        app.state.clock.advance(59 * minute);
        assert_eq!(app.get("/api/v1/me", &a).await.status, StatusCode::OK, "the last request refreshed it");
        app.state.clock.advance(61 * minute);
        assert_eq!(app.get("/api/v1/me", &a).await.status, StatusCode::UNAUTHORIZED, "61 min idle expires");
        // Absolute: 12 h after login, however active.
        let b = app.login("ann").await;
        for _ in 0..13 {
            app.state.clock.advance(55 * minute); // never idle for an hour; 715 min in all
            assert_eq!(app.get("/api/v1/me", &b).await.status, StatusCode::OK);
        }
        app.state.clock.advance(10 * minute); // 725 min after login, 10 min idle
        assert_eq!(app.get("/api/v1/me", &b).await.status, StatusCode::UNAUTHORIZED, "past 12 h absolute");
    }
}

#[tokio::test]
async fn csrf_origin_check_on_state_changing_cookie_requests() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        app.user("lee", Role::Lead).await;
        let Auth::Cookie(cookie) = app.login("lee").await else { unreachable!() };
        let body = Some(json!({"name": "P", "task_type": "cloth"}).to_string().into_bytes());
        // No Origin (and no Referer): refused.
        let r = app
            .raw(
                Method::POST,
                "/api/v1/projects",
                &Auth::CookieNoOrigin(cookie.clone()),
                body.clone(),
                "application/json",
            )
            .await;
        assert_eq!((r.status, r.code().as_str()), (StatusCode::FORBIDDEN, "csrf"));
        // A foreign Origin: refused, and nothing was created.
        let req = axum::http::Request::builder()
            .method(Method::POST)
            .uri("/api/v1/projects")
            .header("host", "cairn.test")
            .header("cookie", &cookie)
            .header("origin", "http://evil.example")
            .header("content-type", "application/json")
            .body(axum::body::Body::from(body.clone().expect("body")))
            .expect("req");
        let resp = tower::ServiceExt::oneshot(app.router.clone(), req).await.expect("resp");
        assert_eq!(resp.status(), StatusCode::FORBIDDEN);
        assert!(app.state.store.list_projects().await.expect("list").is_empty());
        // A cross-site form post to the login page is refused too (login CSRF).
        let r = app
            .raw(
                Method::POST,
                "/login",
                &Auth::CookieNoOrigin(String::new()),
                Some(b"username=lee&password=x".to_vec()),
                "application/x-www-form-urlencoded",
            )
            .await;
        assert_eq!(r.status, StatusCode::FORBIDDEN);
        // The same-origin request goes through; so does a bearer-token request without Origin.
        let r =
            app.raw(Method::POST, "/api/v1/projects", &Auth::Cookie(cookie.clone()), body, "application/json").await;
        assert_eq!(r.status, StatusCode::CREATED, "{}", r.text());
        let t =
            app.post("/api/v1/me/tokens", &Auth::Cookie(cookie.clone()), json!({"label": "ci"})).await.json()["token"]
                .as_str()
                .expect("token")
                .to_owned();
        let r = app.post("/api/v1/projects", &Auth::Bearer(t), json!({"name": "Q", "task_type": "cloth"})).await;
        assert_eq!(r.status, StatusCode::CREATED);
        // Safe methods are never blocked.
        assert_eq!(app.get("/api/v1/me", &Auth::CookieNoOrigin(cookie)).await.status, StatusCode::OK);
    }
}

#[tokio::test]
async fn login_is_rate_limited_per_account_and_per_address() {
    for db in common::backends().await {
        let mut config = db.config();
        config.login_failures_per_account = 3;
        config.login_failures_per_address = 5;
        let app = TestApp::with_config(db, config).await;
        for name in ["ann", "bob", "cat"] {
            app.user(name, Role::Annotator).await;
        }
        for _ in 0..3 {
            let r = app.post("/api/v1/session", &Auth::None, login_body("ann", "wrong password!")).await;
            assert_eq!(r.status, StatusCode::UNAUTHORIZED);
            assert_eq!(r.json()["error"]["message"], "invalid username or password");
        }
        // Blocked now, even with the right password, with Retry-After.
        let r = app.post("/api/v1/session", &Auth::None, login_body("ann", PASSWORD)).await;
        assert_eq!((r.status, r.code().as_str()), (StatusCode::TOO_MANY_REQUESTS, "rate_limited"));
        assert_eq!(r.header("retry-after"), Some("900"));
        // Other accounts are unaffected by ann's lock...
        assert_eq!(app.post("/api/v1/session", &Auth::None, login_body("bob", PASSWORD)).await.status, StatusCode::OK);
        // ...until the address has failed too often (3 for ann + 2 more = 5 from "unknown").
        for name in ["bob", "nobody"] {
            assert_eq!(
                app.post("/api/v1/session", &Auth::None, login_body(name, "nope nope nope")).await.status,
                StatusCode::UNAUTHORIZED
            );
        }
        let r = app.post("/api/v1/session", &Auth::None, login_body("cat", PASSWORD)).await;
        assert_eq!(r.status, StatusCode::TOO_MANY_REQUESTS, "the address is blocked");
        // The window passes.
        app.state.clock.advance(15 * 60_000 + 1);
        assert_eq!(app.post("/api/v1/session", &Auth::None, login_body("ann", PASSWORD)).await.status, StatusCode::OK);
    }
}

/// Sends all `attempts` (username, password) at once through the API and returns how many
/// got 401, 429 and 200.
async fn burst(app: &Arc<TestApp>, attempts: Vec<(String, &'static str)>) -> (usize, usize, usize) {
    let tasks: Vec<_> = attempts
        .into_iter()
        .map(|(user, password)| {
            let app = Arc::clone(app);
            tokio::spawn(
                async move { app.post("/api/v1/session", &Auth::None, login_body(&user, password)).await.status },
            )
        })
        .collect();
    let (mut unauthorized, mut limited, mut ok) = (0, 0, 0);
    for task in tasks {
        match task.await.expect("task") {
            StatusCode::UNAUTHORIZED => unauthorized += 1,
            StatusCode::TOO_MANY_REQUESTS => limited += 1,
            StatusCode::OK => ok += 1,
            other => panic!("unexpected {other}"),
        }
    }
    (unauthorized, limited, ok)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_burst_of_logins_cannot_pass_the_account_limit() {
    for db in common::backends().await {
        let backend = db.backend;
        let mut config = db.config();
        config.login_failures_per_account = 10;
        config.login_failures_per_address = 10_000;
        let app = Arc::new(TestApp::with_config(db, config).await);
        app.user("ann", Role::Annotator).await;
        let wrong = (0..100).map(|_| ("ann".to_owned(), "wrong password!")).collect();
        // Exactly the limit get their password checked (401); the rest are refused unchecked.
        assert_eq!(burst(&app, wrong).await, (10, 90, 0), "{backend}");
        // The right password inside a later burst is refused like the wrong ones.
        let mixed =
            (0..40).map(|i| ("ann".to_owned(), if i % 4 == 0 { PASSWORD } else { "wrong password!" })).collect();
        assert_eq!(burst(&app, mixed).await, (0, 40, 0), "{backend}");
        // The window passes: one login, which clears the account's failures.
        app.state.clock.advance(15 * 60_000 + 1);
        assert_eq!(app.post("/api/v1/session", &Auth::None, login_body("ann", PASSWORD)).await.status, StatusCode::OK);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_burst_of_logins_cannot_pass_the_address_limit() {
    for db in common::backends().await {
        let backend = db.backend;
        let mut config = db.config();
        config.login_failures_per_account = 10_000;
        config.login_failures_per_address = 10;
        let app = Arc::new(TestApp::with_config(db, config).await);
        app.user("bob", Role::Annotator).await;
        // One address (every in-process request comes from "unknown"), 100 accounts.
        let spray = (0..100).map(|i| (format!("user{i}"), "wrong password!")).collect();
        assert_eq!(burst(&app, spray).await, (10, 90, 0), "{backend}");
        let r = app.post("/api/v1/session", &Auth::None, login_body("bob", PASSWORD)).await;
        assert_eq!(r.status, StatusCode::TOO_MANY_REQUESTS, "{backend}: the address is blocked for everyone");
    }
}

#[tokio::test]
async fn disabled_users_lose_sessions_and_tokens() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        app.user("ann", Role::Annotator).await;
        let cookie = app.login("ann").await;
        let token =
            app.post("/api/v1/me/tokens", &cookie, json!({})).await.json()["token"].as_str().expect("t").to_owned();
        assert_eq!(app.get("/api/v1/me", &Auth::Bearer(token.clone())).await.status, StatusCode::OK);
        app.state.store.disable_user("ann").await.expect("disable");
        assert_eq!(app.get("/api/v1/me", &cookie).await.status, StatusCode::UNAUTHORIZED);
        assert_eq!(app.get("/api/v1/me", &Auth::Bearer(token)).await.status, StatusCode::UNAUTHORIZED);
        assert_eq!(
            app.post("/api/v1/session", &Auth::None, login_body("ann", PASSWORD)).await.status,
            StatusCode::UNAUTHORIZED
        );
    }
}

#[tokio::test]
async fn password_change_ends_other_sessions() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        app.user("ann", Role::Annotator).await;
        let here = app.login("ann").await;
        let elsewhere = app.login("ann").await;
        let bad = app
            .post(
                "/api/v1/me/password",
                &here,
                json!({"current_password": "not it at all", "new_password": "another good password"}),
            )
            .await;
        assert_eq!(
            (bad.status, bad.json()["error"]["field"].as_str()),
            (StatusCode::UNPROCESSABLE_ENTITY, Some("current_password"))
        );
        let weak = app
            .post("/api/v1/me/password", &here, json!({"current_password": PASSWORD, "new_password": "short"}))
            .await;
        assert_eq!(weak.json()["error"]["field"], "new_password");
        let ok = app
            .post(
                "/api/v1/me/password",
                &here,
                json!({"current_password": PASSWORD, "new_password": "another good password"}),
            )
            .await;
        assert_eq!(ok.status, StatusCode::NO_CONTENT, "{}", ok.text());
        assert_eq!(app.get("/api/v1/me", &here).await.status, StatusCode::OK);
        assert_eq!(app.get("/api/v1/me", &elsewhere).await.status, StatusCode::UNAUTHORIZED);
        let r = app.post("/api/v1/session", &Auth::None, login_body("ann", "another good password")).await;
        assert_eq!(r.status, StatusCode::OK);
    }
}

#[tokio::test]
async fn a_session_from_one_instance_is_accepted_by_another() {
    // Two servers over one database (as behind a load balancer): nothing that matters is in
    // process memory.
    for db in common::backends().await {
        let a = TestApp::new(db).await;
        let b_state = cairn::state::AppState::new(a.db.store().await, a.db.config()).expect("state");
        let b = TestApp { router: cairn::http::router(b_state.clone()), state: b_state, db: common::sqlite() };
        a.user("ann", Role::Annotator).await;
        let cookie = a.login("ann").await;
        let me = b.get("/api/v1/me", &cookie).await;
        assert_eq!(me.status, StatusCode::OK, "{}", me.text());
        assert_eq!(me.json()["user"]["username"], "ann");
        // Logging out on B ends the session on A too.
        assert_eq!(b.call(Method::DELETE, "/api/v1/session", &cookie, None).await.status, StatusCode::NO_CONTENT);
        assert_eq!(a.get("/api/v1/me", &cookie).await.status, StatusCode::UNAUTHORIZED);
        // Rate-limit counts are shared as well.
        for _ in 0..5 {
            a.post("/api/v1/session", &Auth::None, login_body("ann", "wrong wrong wrong")).await;
            b.post("/api/v1/session", &Auth::None, login_body("ann", "wrong wrong wrong")).await;
        }
        assert_eq!(
            b.post("/api/v1/session", &Auth::None, login_body("ann", PASSWORD)).await.status,
            StatusCode::TOO_MANY_REQUESTS
        );
    }
}
