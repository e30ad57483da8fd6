//! Server-rendered pages (askama templates in `web/`). Text from users is always escaped by
//! askama's HTML escaping; no template marks user data `safe`. Forms post back to these
//! routes and are protected by the same CSRF Origin check as the API.

mod account;
mod annotate;
mod audit;
mod dashboard;
mod dashboard_checks;
mod dashboard_corrections;
mod dashboard_effort;
mod dashboard_rows;
mod episode;
mod episodes;
mod exports;
mod login;
mod player;
mod projects;
mod protocol;
mod protocol_form;
mod reconcile;
mod reconcile_view;
mod redirect;
mod review;
mod skipped;
mod sparkline;
mod upload;
mod users;

pub use redirect::safe_next;

use crate::auth::CurrentUser;
use crate::domain::Role;
use crate::error::Error;
use crate::state::AppState;
use askama::Template;
use axum::Router;
use axum::http::StatusCode;
use axum::http::header::LOCATION;
use axum::response::{Html, IntoResponse, Redirect, Response};
use axum::routing::{get, post};

/// The page routes.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/", get(|| async { Redirect::to("/projects") }))
        .route("/login", get(login::form).post(login::submit))
        .route("/logout", post(login::logout))
        .route("/projects", get(projects::list).post(projects::create))
        .route("/projects/{id}", get(projects::show))
        .route("/projects/{id}/members", post(projects::add_member))
        .route("/projects/{id}/robot-limits", post(projects::save_limits))
        .route("/episodes/{id}/clock-offsets", post(episode::set_clock_offset))
        .route("/projects/{id}/members/{user_id}/remove", post(projects::remove_member))
        .route("/projects/{id}/queue", get(annotate::queue))
        .route("/projects/{id}/dashboard", get(dashboard::show))
        .route("/projects/{id}/protocol", get(protocol::show).post(protocol::save))
        .route("/projects/{id}/protocol/notes", post(protocol::note))
        .route("/projects/{id}/batches/{batch_id}/reopen", post(dashboard::reopen))
        .route("/projects/{id}/exports", post(dashboard::export))
        .route("/projects/{id}/reconcile", get(reconcile::list))
        .route("/projects/{id}/skipped", get(skipped::show))
        .route("/projects/{id}/episodes", get(episodes::show))
        .route("/projects/{id}/upload", get(upload::show))
        .route("/episodes/{id}", get(episode::show))
        .route("/projects/{id}/batches/{batch_id}/review", get(review::show).post(review::apply))
        .route("/projects/{id}/skipped/{episode}/return", post(skipped::return_to_pool))
        .route("/reconcile/{id}", get(reconcile::show).post(reconcile::resolve))
        .route("/reconcile/{id}/send-back", post(reconcile::send_back))
        .route("/projects/{id}/next", post(annotate::next))
        .route("/annotate/{id}", get(annotate::annotate))
        .route("/account", get(account::show))
        .route("/admin/audit", get(audit::show))
        .route("/admin/users", get(users::show).post(users::create))
        .route("/admin/users/{id}", post(users::change))
        .route("/account/password", post(account::change_password))
        .route("/account/tokens", post(account::create_token))
        .route("/account/tokens/{id}/delete", post(account::delete_token))
}

/// `?notice=` after a redirect: a key the page maps to one of its fixed texts, so the
/// parameter itself is never shown.
#[derive(serde::Deserialize)]
pub struct NoticeQuery {
    #[serde(default)]
    notice: String,
}

/// A page handler's failure: a login redirect or an error rendered as HTML.
#[derive(Debug)]
pub enum PageError {
    /// Not logged in: go to the login page, then come back to `next`.
    Login {
        /// The path to return to.
        next: String,
    },
    /// Any other failure, shown as an error page with its status.
    App(Error),
}

impl<E: Into<Error>> From<E> for PageError {
    fn from(e: E) -> Self {
        PageError::App(e.into())
    }
}

impl IntoResponse for PageError {
    fn into_response(self) -> Response {
        match self {
            PageError::Login { next } => login_redirect(&next),
            PageError::App(e) => error_page(e),
        }
    }
}

/// The signed-in user as the top bar shows them.
pub struct Nav {
    /// Login name.
    pub username: String,
    /// Role name.
    pub role: &'static str,
}

impl Nav {
    /// The top bar for `user`.
    pub fn of(user: &CurrentUser) -> Option<Nav> {
        Some(Nav { username: user.user.username.clone(), role: user.user.role.as_str() })
    }
}

/// The version shown in the footer.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Renders a template with a status.
pub fn render<T: Template>(status: StatusCode, page: &T) -> Response {
    match page.render() {
        Ok(html) => (status, Html(html)).into_response(),
        Err(e) => {
            tracing::error!(error = %e, "template rendering failed");
            (StatusCode::INTERNAL_SERVER_ERROR, "internal server error").into_response()
        }
    }
}

#[derive(Template)]
#[template(path = "error.html")]
struct ErrorPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    status: String,
    message: String,
}

/// An error as an HTML page with its status.
pub fn error_page(e: Error) -> Response {
    let (status, _) = e.status_and_code();
    let message = e.public_message();
    let title = format!("{} {}", status.as_u16(), status.canonical_reason().unwrap_or(""));
    render(status, &ErrorPage { nav: None, section: "", version: VERSION, status: title, message })
}

/// A 303 to the login page that returns to `next` afterwards.
pub fn login_redirect(next: &str) -> Response {
    let target = format!("/login?next={}", encode_component(safe_next(next)));
    (StatusCode::SEE_OTHER, [(LOCATION, target)]).into_response()
}

/// Percent-encodes everything but unreserved characters and `/`.
pub fn encode_component(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' | b'/' => (b as char).to_string(),
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// A 303 after a successful form post.
pub fn see_other(path: &str) -> Response {
    (StatusCode::SEE_OTHER, [(LOCATION, path.to_owned())]).into_response()
}

/// Whether the user may manage members (lead or admin; project membership is checked by authz).
pub fn is_lead(user: &CurrentUser) -> bool {
    user.user.role >= Role::Lead
}

/// Unix ms as `YYYY-MM-DD HH:MM UTC` (civil-from-days, Howard Hinnant's algorithm).
pub fn fmt_ms(ms: i64) -> String {
    let secs = ms.div_euclid(1000);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02} {:02}:{:02} UTC", rem / 3600, rem % 3600 / 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_dates() {
        // Reference: `date -u -d @0` and `date -u -d @1765539480` (2025-12-12 11:38 UTC).
        assert_eq!(fmt_ms(0), "1970-01-01 00:00 UTC");
        assert_eq!(fmt_ms(1_765_539_480_000), "2025-12-12 11:38 UTC");
        assert_eq!(fmt_ms(951_782_400_000), "2000-02-29 00:00 UTC");
    }
}
