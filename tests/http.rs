//! Cross-cutting HTTP behaviour: security headers, metrics, the OpenAPI document, static
//! assets, and the server-rendered pages (login flow, escaping of user text).

mod common;

use axum::http::{Method, StatusCode};
use cairn::domain::Role;
use common::{Auth, TestApp};
use serde_json::json;

fn assert_security_headers(r: &common::Resp, what: &str) {
    let csp = r.header("content-security-policy").unwrap_or_else(|| panic!("{what}: no CSP"));
    assert!(csp.contains("script-src 'self'") && !csp.contains("unsafe-inline"), "{what}: {csp}");
    assert!(csp.contains("frame-ancestors 'none'"), "{what}: {csp}");
    assert_eq!(r.header("x-content-type-options"), Some("nosniff"), "{what}");
    assert!(r.header("referrer-policy").is_some(), "{what}");
}

#[tokio::test]
async fn every_kind_of_response_carries_the_security_headers() {
    let app = TestApp::new(common::sqlite()).await;
    app.user("ann", Role::Annotator).await;
    let auth = app.login("ann").await;
    for (path, auth) in [
        ("/healthz", &Auth::None),
        ("/api/v1/me", &auth),
        ("/api/v1/me", &Auth::None),
        ("/login", &Auth::None),
        ("/projects", &auth),
        ("/static/css/app.css", &Auth::None),
        ("/nope", &auth),
        ("/api/v1/nope", &auth),
    ] {
        assert_security_headers(&app.get(path, auth).await, path);
    }
}

#[tokio::test]
async fn metrics_count_requests_by_matched_route() {
    let app = TestApp::new(common::sqlite()).await;
    app.user("ann", Role::Annotator).await;
    let auth = app.login("ann").await;
    for id in [1, 2, 3] {
        app.get(&format!("/api/v1/projects/{id}"), &auth).await;
    }
    let text = app.get("/metrics", &Auth::None).await.text();
    assert!(
        text.contains("cairn_http_requests_total{method=\"GET\",route=\"/api/v1/projects/{id}\",status=\"404\"} 3"),
        "{text}"
    );
    assert!(!text.contains("/api/v1/projects/1\""), "raw paths must not become series");
    assert!(text.contains(
        "cairn_http_request_duration_seconds_bucket{method=\"POST\",route=\"/api/v1/session\",le=\"+Inf\"} 1"
    ));
    assert!(text.contains("cairn_build_info{version=\"0.1.0\",backend=\"sqlite\"} 1"));
    assert!(text.contains("cairn_db_pool_max_connections "));
}

#[tokio::test]
async fn openapi_documents_every_api_route() {
    let app = TestApp::new(common::sqlite()).await;
    let r = app.get("/api/v1/openapi.json", &Auth::None).await;
    assert_eq!(r.status, StatusCode::OK);
    let doc = r.json();
    assert!(doc["openapi"].as_str().is_some_and(|v| v.starts_with("3.")));
    let paths = doc["paths"].as_object().expect("paths");
    let expected = [
        ("/api/v1/session", "post"),
        ("/api/v1/session", "delete"),
        ("/api/v1/me", "get"),
        ("/api/v1/me/password", "post"),
        ("/api/v1/me/tokens", "get"),
        ("/api/v1/me/tokens", "post"),
        ("/api/v1/me/tokens/{id}", "delete"),
        ("/api/v1/projects", "get"),
        ("/api/v1/projects", "post"),
        ("/api/v1/projects/{id}", "get"),
        ("/api/v1/projects/{id}/members", "get"),
        ("/api/v1/projects/{id}/members", "post"),
        ("/api/v1/projects/{id}/members/{user_id}", "delete"),
        ("/api/v1/projects/{id}/episodes", "get"),
        ("/api/v1/projects/{id}/episodes", "post"),
        ("/api/v1/projects/{id}/batches", "get"),
        ("/api/v1/projects/{id}/import", "post"),
        ("/api/v1/episodes/{id}", "get"),
        ("/api/v1/episodes/{id}/alignment", "get"),
        ("/api/v1/episodes/{id}/flags", "get"),
        ("/api/v1/episodes/{id}/clock-offsets", "post"),
        ("/api/v1/projects/{id}/robot-limits", "get"),
        ("/api/v1/projects/{id}/robot-limits", "put"),
        ("/api/v1/episodes/{id}/prelabels", "get"),
        ("/api/v1/projects/{id}/flags", "get"),
        ("/api/v1/episodes/{id}/cameras/{camera}/frames", "get"),
        ("/api/v1/episodes/{id}/cameras/{camera}/frames/{index}", "get"),
        ("/api/v1/episodes/{id}/cameras/{camera}/thumbnails", "get"),
        ("/api/v1/episodes/{id}/streams/{name}", "get"),
        ("/api/v1/episodes/{id}/frames/{index}/values", "get"),
        ("/api/v1/projects/{id}/next", "post"),
        ("/api/v1/projects/{id}/agreement", "get"),
        ("/api/v1/projects/{id}/agreement/history", "get"),
        ("/api/v1/projects/{id}/tier1", "get"),
        ("/api/v1/projects/{id}/corrections", "get"),
        ("/api/v1/projects/{id}/batches/{batch_id}/reopen", "post"),
        ("/api/v1/projects/{id}/protocol", "get"),
        ("/api/v1/projects/{id}/protocol", "put"),
        ("/api/v1/projects/{id}/protocol/notes", "post"),
        ("/api/v1/reconciliation", "get"),
        ("/api/v1/projects/{id}/prelabels", "post"),
        ("/api/v1/reconciliation/{id}/resolve", "post"),
        ("/api/v1/reconciliation/{id}/send-back", "post"),
        ("/api/v1/assignments/{id}", "get"),
        ("/api/v1/assignments/{id}/draft", "put"),
        ("/api/v1/assignments/{id}/heartbeat", "post"),
        ("/api/v1/assignments/{id}/submit", "post"),
        ("/api/v1/assignments/{id}/skip", "post"),
        ("/api/v1/assignments/{id}/suggestions", "get"),
        ("/api/v1/projects/{id}/skipped", "get"),
        ("/api/v1/projects/{id}/skipped/{episode_id}/return", "post"),
        ("/api/v1/projects/{id}/bulk", "post"),
        ("/api/v1/me/assignments", "get"),
        ("/api/v1/projects/{id}/exports", "post"),
        ("/api/v1/projects/{id}/exports", "get"),
        ("/api/v1/exports/{id}", "get"),
        ("/api/v1/exports/{id}/download", "get"),
        ("/api/v1/audit", "get"),
        ("/api/v1/users", "get"),
        ("/api/v1/users", "post"),
        ("/api/v1/users/{id}", "patch"),
        ("/healthz", "get"),
        ("/readyz", "get"),
    ];
    for (path, method) in expected {
        assert!(paths.get(path).and_then(|p| p.get(method)).is_some(), "{method} {path} missing from OpenAPI");
    }
    let n: usize = paths.values().map(|p| p.as_object().map_or(0, |o| o.len())).sum();
    assert_eq!(n, expected.len(), "the document lists exactly the routed operations");
    assert!(doc["components"]["securitySchemes"]["token"].is_object());
}

#[tokio::test]
async fn static_assets_have_strong_etags() {
    let app = TestApp::new(common::sqlite()).await;
    let r = app.get("/static/css/app.css", &Auth::None).await;
    assert_eq!(r.status, StatusCode::OK);
    assert!(r.header("content-type").is_some_and(|c| c.starts_with("text/css")));
    assert!(r.text().contains(":root"));
    let etag = r.header("etag").expect("etag").to_owned();
    assert!(etag.starts_with('"') && !etag.starts_with("W/"));
    let req = axum::http::Request::builder()
        .uri("/static/css/app.css")
        .header("if-none-match", &etag)
        .body(axum::body::Body::empty())
        .expect("req");
    let resp = tower::ServiceExt::oneshot(app.router.clone(), req).await.expect("resp");
    assert_eq!(resp.status(), StatusCode::NOT_MODIFIED);
    assert_eq!(app.get("/static/nope.js", &Auth::None).await.status, StatusCode::NOT_FOUND);
    assert_eq!(
        app.get("/static/js/app.js", &Auth::None).await.header("content-type"),
        Some("text/javascript; charset=utf-8")
    );
}

#[tokio::test]
async fn page_login_flow_and_redirects() {
    let app = TestApp::new(common::sqlite()).await;
    app.user("ann", Role::Annotator).await;
    // Anonymous page requests go to the login page and come back afterwards.
    let r = app.get("/projects/7?x=1", &Auth::None).await;
    assert_eq!(r.status, StatusCode::SEE_OTHER);
    assert_eq!(r.header("location"), Some("/login?next=/projects/7%3Fx%3D1"));
    let form = app.get("/login?next=/account", &Auth::None).await;
    assert!(form.text().contains("name=\"next\" value=\"/account\""));
    let bad = app
        .raw(
            Method::POST,
            "/login",
            &Auth::None,
            Some(b"username=ann&password=wrong&next=/account".to_vec()),
            "application/x-www-form-urlencoded",
        )
        .await;
    assert_eq!(bad.status, StatusCode::UNAUTHORIZED);
    assert!(bad.text().contains("invalid username or password"));
    let body = format!("username=ann&password={}&next=https://evil.example/", common::PASSWORD.replace(' ', "+"));
    let ok = app
        .raw(Method::POST, "/login", &Auth::None, Some(body.into_bytes()), "application/x-www-form-urlencoded")
        .await;
    assert_eq!(ok.status, StatusCode::SEE_OTHER);
    assert_eq!(ok.header("location"), Some("/projects"), "no open redirect");
    let cookie = Auth::Cookie(ok.session_cookie().expect("cookie"));
    assert_eq!(app.get("/projects", &cookie).await.status, StatusCode::OK);
    // Logging out through the form ends the session.
    let out = app.raw(Method::POST, "/logout", &cookie, Some(Vec::new()), "application/x-www-form-urlencoded").await;
    assert_eq!((out.status, out.header("location")), (StatusCode::SEE_OTHER, Some("/login")));
    assert_eq!(app.get("/api/v1/me", &cookie).await.status, StatusCode::UNAUTHORIZED);
}

#[tokio::test]
async fn user_text_is_escaped_on_pages() {
    let app = TestApp::new(common::sqlite()).await;
    app.user("lee", Role::Lead).await;
    let auth = app.login("lee").await;
    let evil = "<script>alert(1)</script> & \"quotes\"";
    let r = app.post("/api/v1/projects", &auth, json!({"name": evil, "task_type": "cloth"})).await;
    assert_eq!(r.status, StatusCode::CREATED);
    let id = r.json()["id"].as_i64().expect("id");
    let label = app.post("/api/v1/me/tokens", &auth, json!({"label": "<img src=x onerror=alert(2)>"})).await;
    assert_eq!(label.status, StatusCode::CREATED);
    for path in ["/projects".to_owned(), format!("/projects/{id}"), "/account".to_owned()] {
        let html = app.get(&path, &auth).await.text();
        assert!(!html.contains("<script>alert"), "{path} renders user text as HTML");
        assert!(!html.contains("<img src=x"), "{path} renders user text as HTML");
        // askama escapes `<` as `&#60;`.
        assert!(html.contains("&#60;script&#62;") || html.contains("&#60;img"), "{path}: escaped text expected");
        assert!(!html.contains("<script>"), "{path}: no inline scripts");
    }
}

#[tokio::test]
async fn pages_let_leads_manage_members_and_create_projects() {
    let app = TestApp::new(common::sqlite()).await;
    app.user("lee", Role::Lead).await;
    app.user("ann", Role::Annotator).await;
    let auth = app.login("lee").await;
    let form = "name=Bench+insertion&task_type=insertion";
    let r = app
        .raw(Method::POST, "/projects", &auth, Some(form.as_bytes().to_vec()), "application/x-www-form-urlencoded")
        .await;
    assert_eq!(r.status, StatusCode::SEE_OTHER, "{}", r.text());
    let location = r.header("location").expect("location").to_owned();
    let r = app
        .raw(
            Method::POST,
            &format!("{location}/members"),
            &auth,
            Some(b"username=ann".to_vec()),
            "application/x-www-form-urlencoded",
        )
        .await;
    assert_eq!(r.status, StatusCode::SEE_OTHER);
    let page = app.get(&location, &auth).await.text();
    assert!(
        page.contains("Bench insertion") && page.contains("Precision insertion") && page.contains(">ann<"),
        "{page}"
    );
    let dup = app
        .raw(Method::POST, "/projects", &auth, Some(form.as_bytes().to_vec()), "application/x-www-form-urlencoded")
        .await;
    assert_eq!(dup.status, StatusCode::CONFLICT);
    assert!(dup.text().contains("already exists"));
    let ghost = app
        .raw(
            Method::POST,
            &format!("{location}/members"),
            &auth,
            Some(b"username=ghost".to_vec()),
            "application/x-www-form-urlencoded",
        )
        .await;
    assert_eq!(ghost.status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(ghost.text().contains("no user named"));
}

#[tokio::test]
async fn page_titles_are_plain_text() {
    // A template slip once put a whole table into <title>: titles hold a short text only.
    let app = TestApp::new(common::sqlite()).await;
    app.user("lee", Role::Lead).await;
    let auth = app.login("lee").await;
    let id = app.post("/api/v1/projects", &auth, json!({"name": "Bench", "task_type": "cloth"})).await.json()["id"]
        .as_i64()
        .expect("id");
    for (path, who) in [
        ("/projects".to_owned(), &auth),
        (format!("/projects/{id}"), &auth),
        ("/account".to_owned(), &auth),
        ("/login".to_owned(), &Auth::None),
    ] {
        let html = app.get(&path, who).await.text();
        let title = html.split("<title>").nth(1).and_then(|t| t.split("</title>").next()).expect("a title");
        assert!(!title.contains('<') && title.len() < 120, "{path}: <title>{title}</title>");
    }
}

#[tokio::test]
async fn login_never_redirects_off_site() {
    let app = TestApp::new(common::sqlite()).await;
    app.user("ann", Role::Annotator).await;
    // `next` as it arrives in the URL or the form (percent-encoded once by the client).
    let bypasses = [
        "%2F%09%2Fevil.example",
        "%2F%0A%2Fevil.example",
        "%2F%2Fevil.example",
        "%2F%5Cevil.example",
        "%5C%5Cevil.example",
        "%2F%252F%2Fevil.example",
        "%2F%255Cevil.example",
        "%2F%2509%2Fevil.example",
        "https%3A%2F%2Fevil.example",
        "javascript%3Aalert(1)",
        "%2F%C2%A0%2Fevil.example",
        "%2F%E3%80%80%2Fevil.example",
        "%09%2F%2Fevil.example",
    ];
    let login_form =
        |next: &str| format!("username=ann&password={}&next={next}", common::PASSWORD.replace(' ', "+")).into_bytes();
    let form = "application/x-www-form-urlencoded";
    for next in bypasses {
        let r = app.raw(Method::POST, "/login", &Auth::None, Some(login_form(next)), form).await;
        assert_eq!(r.status, StatusCode::SEE_OTHER, "{next}: {}", r.text());
        assert_eq!(r.header("location"), Some("/projects"), "POST /login with next={next}");
        // Already logged in, the login page sends the user straight on: to the same place.
        let cookie = Auth::Cookie(r.session_cookie().expect("cookie"));
        let r = app.get(&format!("/login?next={next}"), &cookie).await;
        assert_eq!(r.status, StatusCode::SEE_OTHER);
        assert_eq!(r.header("location"), Some("/projects"), "GET /login?next={next}");
        // The form does not carry it on either.
        let r = app.get(&format!("/login?next={next}"), &Auth::None).await;
        assert!(r.text().contains("name=\"next\" value=\"/projects\""), "{next}");
    }
    // A path on this site is still followed.
    let r = app.raw(Method::POST, "/login", &Auth::None, Some(login_form("%2Fprojects%2F3%3Fx%3D1")), form).await;
    assert_eq!(r.header("location"), Some("/projects/3?x=1"));
    let cookie = Auth::Cookie(r.session_cookie().expect("cookie"));
    assert_eq!(app.get("/login?next=/account", &cookie).await.header("location"), Some("/account"));
}

/// A real server over TCP on a free port, with `tune` applied to its configuration. The app
/// keeps the database alive; dropping the sender stops the server.
async fn tcp_server(
    tune: impl FnOnce(&mut cairn::config::Config),
) -> (TestApp, std::net::SocketAddr, tokio::sync::oneshot::Sender<()>) {
    let db = common::sqlite();
    let mut config = db.config();
    tune(&mut config);
    let app = TestApp::with_config(db, config).await;
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let addr = listener.local_addr().expect("addr");
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(cairn::serve::serve_on(app.state.clone(), listener, async move {
        let _ = stopped.await;
    }));
    (app, addr, stop)
}

/// Everything the server sends until it closes the connection; panics if it is still open
/// after `within` (a guard against hanging, not a timing measurement).
async fn until_closed(conn: &mut tokio::net::TcpStream, within: std::time::Duration) -> String {
    use tokio::io::AsyncReadExt;
    let mut got = Vec::new();
    match tokio::time::timeout(within, conn.read_to_end(&mut got)).await {
        Ok(Ok(_)) => {}
        Ok(Err(e)) => assert_eq!(e.kind(), std::io::ErrorKind::ConnectionReset, "{e}"),
        Err(_) => panic!("the server kept the connection open for {within:?}: {}", String::from_utf8_lossy(&got)),
    }
    String::from_utf8_lossy(&got).into_owned()
}

async fn connect_and_send(addr: std::net::SocketAddr, bytes: &[u8]) -> tokio::net::TcpStream {
    use tokio::io::AsyncWriteExt;
    let mut conn = tokio::net::TcpStream::connect(addr).await.expect("connect");
    conn.write_all(bytes).await.expect("write");
    conn
}

const GUARD: std::time::Duration = std::time::Duration::from_secs(10);

#[tokio::test]
async fn unfinished_headers_and_idle_keep_alive_are_cut_off_by_the_header_timeout() {
    let timeout = std::time::Duration::from_millis(500);
    let (_app, addr, _stop) = tcp_server(|c| c.http_header_read_timeout = timeout).await;
    // Half a request header, then nothing: closed without an answer.
    let started = std::time::Instant::now();
    let mut slow = connect_and_send(addr, b"GET /healthz HTTP/1.1\r\nHost: x\r\n").await;
    assert_eq!(until_closed(&mut slow, GUARD).await, "");
    assert!(started.elapsed() >= timeout, "closed by the timeout, not before it");
    // A finished request is answered, and the idle keep-alive connection is closed after it.
    let mut kept = connect_and_send(addr, b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").await;
    let got = until_closed(&mut kept, GUARD).await;
    assert!(got.starts_with("HTTP/1.1 200"), "{got}");
}

#[tokio::test]
async fn a_stalled_request_body_is_cut_off_by_the_idle_timeout() {
    let (_app, addr, _stop) = tcp_server(|c| {
        c.http_header_read_timeout = std::time::Duration::from_secs(60);
        c.http_idle_timeout = std::time::Duration::from_millis(500);
    })
    .await;
    let head = format!(
        "POST /api/v1/session HTTP/1.1\r\nHost: {addr}\r\nOrigin: http://{addr}\r\n\
         Content-Type: application/json\r\nContent-Length: 100\r\n\r\n{{\"username\": "
    );
    let mut conn = connect_and_send(addr, head.as_bytes()).await;
    let got = until_closed(&mut conn, GUARD).await;
    assert!(got.starts_with("HTTP/1.1 400"), "answered, then closed: {got}");
}

#[tokio::test]
async fn slow_clients_cannot_take_more_than_the_connection_cap() {
    let cap = 8;
    let (_app, addr, _stop) = tcp_server(|c| {
        c.http_header_read_timeout = std::time::Duration::from_secs(60);
        c.http_max_connections = cap;
    })
    .await;
    let request = b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n";
    let half = b"GET /healthz HTTP/1.1\r\nHost: x\r\n";
    // cap - 1 slow clients hold connections: a normal request is still served.
    let mut slow = Vec::new();
    for _ in 0..cap - 1 {
        slow.push(connect_and_send(addr, half).await);
    }
    let got = until_closed(&mut connect_and_send(addr, request).await, GUARD).await;
    assert!(got.starts_with("HTTP/1.1 200"), "{got}");
    // One more slow client fills the cap: the next request waits (accepted in order)...
    slow.push(connect_and_send(addr, half).await);
    let mut waiting = connect_and_send(addr, request).await;
    let early = tokio::time::timeout(std::time::Duration::from_millis(500), async {
        use tokio::io::AsyncReadExt;
        let mut byte = [0u8; 1];
        waiting.read(&mut byte).await
    })
    .await;
    assert!(early.is_err(), "served over the cap: {early:?}");
    // ...until a slot frees: a slow client gives up and the waiting request is served.
    drop(slow.remove(0));
    let got = until_closed(&mut waiting, GUARD).await;
    assert!(got.starts_with("HTTP/1.1 200"), "{got}");
}

#[tokio::test]
async fn frames_keep_their_headers_etags_and_metrics() {
    let app = TestApp::new(common::sqlite()).await;
    let lead = app.user("lee", Role::Lead).await;
    let p = app.state.store.create_project("p", cairn::domain::TaskType::Bimanual, Some(lead.id), 0).await;
    let id = common::ingest_fixture(&app, p.expect("project").id, "b", "aloha_raw.hdf5").await;
    let auth = app.login("lee").await;
    let ep = app.get(&format!("/api/v1/episodes/{id}"), &auth).await.json();
    let cam = ep["cameras"][0]["name"].as_str().expect("camera").to_owned();
    let path = format!("/api/v1/episodes/{id}/cameras/{cam}/frames/1");
    let r = app.get(&path, &auth).await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!(r.header("content-type"), Some("image/jpeg"));
    assert_eq!(r.header("cache-control"), Some("private, max-age=31536000, immutable"));
    assert!(r.header("content-security-policy").is_some_and(|v| v.contains("default-src 'none'")));
    assert_eq!(r.header("x-content-type-options"), Some("nosniff"));
    assert!(r.body.starts_with(&[0xFF, 0xD8]) && r.body.ends_with(&[0xFF, 0xD9]), "a whole JPEG");
    let etag = r.header("etag").expect("etag").to_owned();
    assert!(etag.starts_with('"') && etag.ends_with("-c0-f1\""), "{etag}");
    let Auth::Cookie(cookie) = &auth else { panic!("cookie") };
    let req = axum::http::Request::builder()
        .uri(&path)
        .header("cookie", cookie)
        .header("if-none-match", format!("\"other\", {etag}"))
        .body(axum::body::Body::empty())
        .expect("req");
    let resp = tower::ServiceExt::oneshot(app.router.clone(), req).await.expect("resp");
    assert_eq!(resp.status(), StatusCode::NOT_MODIFIED);
    assert_eq!(resp.headers()["etag"], etag.as_str());
    // A run: each frame length-prefixed, the same bytes as one at a time, its length declared.
    let run = app.get(&format!("/api/v1/episodes/{id}/cameras/{cam}/frames?start=0&count=3"), &auth).await;
    assert_eq!(run.status, StatusCode::OK);
    assert_eq!(run.header("x-cairn-count"), Some("3"));
    assert_eq!(run.header("content-length"), Some(run.body.len().to_string().as_str()));
    let (mut at, mut frames) = (0, Vec::new());
    while at < run.body.len() {
        let n = u32::from_le_bytes(run.body[at..at + 4].try_into().expect("prefix")) as usize;
        frames.push(run.body[at + 4..at + 4 + n].to_vec());
        at += 4 + n;
    }
    assert_eq!(frames.len(), 3);
    assert_eq!(frames[1], r.body);
    let metrics = app.get("/metrics", &Auth::None).await.text();
    let counted = "route=\"/api/v1/episodes/{id}/cameras/{camera}/frames/{index}\",status=\"200\"} 1";
    assert!(metrics.contains(counted), "{metrics}");
    assert!(metrics.contains("route=\"/api/v1/episodes/{id}/cameras/{camera}/frames/{index}\",status=\"304\"} 1"));
}
