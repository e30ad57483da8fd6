//! Bad input gets the one error shape with the right status and a message that names the
//! problem: malformed JSON, wrong types, missing and unknown fields, oversized bodies, unknown
//! resources and routes, wrong methods and media types. A 500 shows no internals.

mod common;

use axum::http::{Method, StatusCode};
use cairn::domain::Role;
use common::{Auth, TestApp};
use serde_json::json;

async fn lead_app() -> (TestApp, Auth) {
    let app = TestApp::new(common::sqlite()).await;
    app.user("lee", Role::Lead).await;
    let auth = app.login("lee").await;
    (app, auth)
}

fn assert_shape(r: &common::Resp, status: StatusCode, code: &str) {
    assert_eq!(r.status, status, "{}", r.text());
    let body = r.json();
    assert_eq!(body["error"]["code"], code, "{body}");
    assert!(body["error"]["message"].as_str().is_some_and(|m| !m.is_empty()), "{body}");
}

#[tokio::test]
async fn malformed_json_is_400_and_says_where() {
    let (app, auth) = lead_app().await;
    let r = app
        .raw(
            Method::POST,
            "/api/v1/projects",
            &auth,
            Some(b"{\"name\": \"x\",\n \"task_type\": }".to_vec()),
            "application/json",
        )
        .await;
    assert_shape(&r, StatusCode::BAD_REQUEST, "bad_request");
    let msg = r.json()["error"]["message"].as_str().expect("msg").to_owned();
    assert!(msg.contains("line 2 column"), "{msg}");
}

#[tokio::test]
async fn wrong_types_and_missing_fields_are_422_naming_the_field() {
    let (app, auth) = lead_app().await;
    let cases = [
        (json!({"name": 7, "task_type": "cloth"}), "name"),
        (json!({"name": "x"}), "body"),
        (json!({"name": "x", "task_type": "juggling"}), "task_type"),
        (json!({"name": "   ", "task_type": "cloth"}), "name"),
        (json!({"name": "x", "task_type": "cloth", "colour": "red"}), "colour"),
    ];
    for (body, field) in cases {
        let r = app.post("/api/v1/projects", &auth, body.clone()).await;
        assert_shape(&r, StatusCode::UNPROCESSABLE_ENTITY, "invalid_field");
        assert_eq!(r.json()["error"]["field"], field, "{body} → {}", r.text());
    }
    let r = app.post("/api/v1/projects", &auth, json!({"name": "x"})).await;
    assert!(r.text().contains("task_type"), "a missing field is named: {}", r.text());
    let r = app.post("/api/v1/projects", &auth, json!({"name": "x", "task_type": "cloth", "colour": "red"})).await;
    assert!(r.text().contains("colour"), "an unknown field is named: {}", r.text());
    let r = app.post("/api/v1/projects/1/members", &auth, json!({"username": "ghost"})).await;
    assert_eq!(r.status, StatusCode::NOT_FOUND, "project 1 does not exist yet");
    let p = app.post("/api/v1/projects", &auth, json!({"name": "P", "task_type": "cloth"})).await.json();
    let r = app.post(&format!("/api/v1/projects/{}/members", p["id"]), &auth, json!({"username": "ghost"})).await;
    assert_shape(&r, StatusCode::UNPROCESSABLE_ENTITY, "invalid_field");
    assert_eq!(r.json()["error"]["field"], "username");
}

#[tokio::test]
async fn duplicate_names_are_409() {
    let (app, auth) = lead_app().await;
    let body = json!({"name": "Same", "task_type": "cloth"});
    assert_eq!(app.post("/api/v1/projects", &auth, body.clone()).await.status, StatusCode::CREATED);
    assert_shape(&app.post("/api/v1/projects", &auth, body).await, StatusCode::CONFLICT, "conflict");
}

#[tokio::test]
async fn oversized_bodies_are_413_on_every_route() {
    let (app, auth) = lead_app().await;
    let big = format!("{{\"name\": \"{}\", \"task_type\": \"cloth\"}}", "x".repeat(2 * 1024 * 1024));
    for path in ["/api/v1/projects", "/api/v1/session", "/api/v1/me/tokens", "/api/v1/healthz-does-not-exist"] {
        let r = app.raw(Method::POST, path, &auth, Some(big.clone().into_bytes()), "application/json").await;
        assert_shape(&r, StatusCode::PAYLOAD_TOO_LARGE, "payload_too_large");
    }
    let form = format!("name={}&task_type=cloth", "x".repeat(2 * 1024 * 1024));
    let r =
        app.raw(Method::POST, "/projects", &auth, Some(form.into_bytes()), "application/x-www-form-urlencoded").await;
    assert_eq!(r.status, StatusCode::PAYLOAD_TOO_LARGE);
}

#[tokio::test]
async fn unknown_resources_routes_methods_and_media_types() {
    let (app, auth) = lead_app().await;
    assert_shape(&app.get("/api/v1/projects/424242", &auth).await, StatusCode::NOT_FOUND, "not_found");
    assert_shape(&app.get("/api/v1/projects/abc", &auth).await, StatusCode::BAD_REQUEST, "bad_request");
    assert_shape(&app.get("/api/v1/nothing-here", &auth).await, StatusCode::NOT_FOUND, "not_found");
    let r = app.call(Method::PATCH, "/api/v1/projects", &auth, None).await;
    assert_shape(&r, StatusCode::METHOD_NOT_ALLOWED, "method_not_allowed");
    let r = app.raw(Method::POST, "/api/v1/projects", &auth, Some(b"name=x".to_vec()), "text/plain").await;
    assert_shape(&r, StatusCode::UNSUPPORTED_MEDIA_TYPE, "unsupported_media_type");
    let r = app.raw(Method::GET, "/api/v1/me", &Auth::Bearer("cairn_nope".into()), None, "").await;
    assert_shape(&r, StatusCode::UNAUTHORIZED, "unauthorized");
    // A page that does not exist is an HTML page, not JSON.
    let r = app.get("/no/such/page", &auth).await;
    assert_eq!(r.status, StatusCode::NOT_FOUND);
    assert!(r.header("content-type").is_some_and(|c| c.starts_with("text/html")));
}

#[tokio::test]
async fn internal_errors_show_no_details() {
    let (app, auth) = lead_app().await;
    app.state.store.close().await; // the database goes away under the server
    let r = app.get("/api/v1/projects", &auth).await;
    assert_shape(&r, StatusCode::INTERNAL_SERVER_ERROR, "internal");
    assert_eq!(r.json()["error"]["message"], "internal server error");
    let r = app.get("/readyz", &Auth::None).await;
    assert_eq!(r.status, StatusCode::SERVICE_UNAVAILABLE, "{}", r.text());
    assert!(!r.text().to_lowercase().contains("pool"), "{}", r.text());
}

#[tokio::test]
async fn a_body_that_is_not_a_json_object_is_422_on_every_json_route() {
    let (app, auth) = lead_app().await;
    let bodies: [(&[u8], &str); 6] = [
        (b"[\"x\"]", "an array"),
        (b" [\"Q\", \"cloth\"]", "an array"),
        (b"\"x\"", "a string"),
        (b"7", "a number"),
        (b"true", "a boolean"),
        (b"null", "null"),
    ];
    // A token, a project, a password change, a login: structs that serde would fill from an
    // array, and `draft`, which takes any JSON value.
    let routes = [
        (Method::POST, "/api/v1/me/tokens"),
        (Method::POST, "/api/v1/projects"),
        (Method::POST, "/api/v1/me/password"),
        (Method::POST, "/api/v1/session"),
        (Method::PUT, "/api/v1/assignments/1/draft"),
    ];
    for (method, path) in routes {
        for (body, kind) in bodies {
            let r = app.raw(method.clone(), path, &auth, Some(body.to_vec()), "application/json").await;
            assert_shape(&r, StatusCode::UNPROCESSABLE_ENTITY, "invalid_field");
            let err = &r.json()["error"];
            assert_eq!(err["field"], "body", "{path}: {}", r.text());
            assert!(
                err["message"].as_str().is_some_and(|m| m.contains("must be a JSON object") && m.contains(kind)),
                "{path} {}: {}",
                String::from_utf8_lossy(body),
                r.text()
            );
        }
    }
    // Nothing was created from the arrays.
    let tokens = app.get("/api/v1/me/tokens", &auth).await.json();
    assert_eq!(tokens.as_array().map(Vec::len), Some(0), "{tokens}");
    assert_eq!(app.get("/api/v1/projects", &auth).await.json().as_array().map(Vec::len), Some(0));
    // Malformed JSON that is not an object is still a 400 with its position, and an object
    // still works.
    let r = app.raw(Method::POST, "/api/v1/projects", &auth, Some(b"[\"x\",".to_vec()), "application/json").await;
    assert_shape(&r, StatusCode::BAD_REQUEST, "bad_request");
    let r = app.post("/api/v1/projects", &auth, json!({"name": "Q", "task_type": "cloth"})).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.text());
}

#[tokio::test]
async fn upload_and_import_check_batch_and_dt_as_the_cli_does() {
    let (app, auth) = lead_app().await;
    let p = app.post("/api/v1/projects", &auth, json!({"name": "P", "task_type": "bimanual"})).await.json()["id"]
        .as_i64()
        .expect("id");
    let upload = format!("/api/v1/projects/{p}/episodes");
    for (fields, field, says) in [
        (vec![("batch", "")], "batch", "must be 1 to 100 characters"),
        (vec![("batch", "  ")], "batch", "must be 1 to 100 characters"),
        (vec![("dt", "1e300")], "dt", "got 1e300"),
        (vec![("dt", "nan")], "dt", "got NaN"),
        (vec![("dt", "1e-7")], "dt", "got 1e-7"),
        (vec![("dt", "fast")], "dt", "is not a number"),
    ] {
        let (body, ct) = common::multipart(&fields, "x.hdf5", b"not read");
        let r = app.raw(Method::POST, &upload, &auth, Some(body), &ct).await;
        assert_shape(&r, StatusCode::UNPROCESSABLE_ENTITY, "invalid_field");
        let err = &r.json()["error"];
        assert_eq!(err["field"], field, "{fields:?}: {}", r.text());
        assert!(err["message"].as_str().is_some_and(|m| m.contains(says)), "{fields:?}: {}", r.text());
    }
    let import = format!("/api/v1/projects/{p}/import");
    for (body, field) in [
        (json!({"path": "x", "dt": 1e300}), "dt"),
        (json!({"path": "x", "dt": 0}), "dt"),
        (json!({"path": "x", "batch": ""}), "batch"),
    ] {
        let r = app.post(&import, &auth, body.clone()).await;
        assert_shape(&r, StatusCode::UNPROCESSABLE_ENTITY, "invalid_field");
        assert_eq!(r.json()["error"]["field"], field, "{body}: {}", r.text());
    }
}
