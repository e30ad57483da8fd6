//! The OpenAPI 3 document, assembled by utoipa from the handlers' `#[utoipa::path]`
//! annotations and the schema derives, so it cannot fall behind the code.

use super::{
    agreement, assignments, audit, bulk, corrections, episodes, exports, flags, me, media, prelabels, projects,
    protocol, reconciliation, session, skips, suggestions, tier1, timing, upload, users,
};
use crate::domain::{
    ApiToken, Batch, Camera, EpisodeDetail, EpisodeSummary, Member, Project, Role, Stream, TaskType, User,
};
use crate::http::error::{ErrorBody, ErrorDetail};
use axum::Json;
use utoipa::openapi::security::{ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

/// The whole API.
#[derive(OpenApi)]
#[openapi(
    info(title = "Cairn API", description = "Annotation server for robot demonstration episodes. \
        Authenticate with the session cookie from `POST /api/v1/session` (browsers; state-changing \
        requests must carry a matching `Origin`) or with `Authorization: Bearer <token>` (scripts). \
        Every error has the body `{\"error\": {\"code\", \"message\"}}`."),
    paths(
        session::login, session::logout,
        me::me, me::change_password, me::list_tokens, me::create_token, me::delete_token,
        projects::list, projects::create, projects::show, projects::members, projects::add_member,
        projects::remove_member,
        episodes::list, episodes::batches, episodes::show, upload::upload, episodes::import,
        flags::episode, flags::project, timing::set_clock_offset, timing::robot_limits, timing::save_robot_limits,
        agreement::show, agreement::history, agreement::reopen, tier1::show, corrections::show, protocol::show, protocol::save, protocol::note, reconciliation::list, reconciliation::resolve, reconciliation::send_back, prelabels::import, prelabels::episode,
        assignments::next, assignments::show, assignments::draft, assignments::heartbeat, assignments::submit,
        assignments::mine, suggestions::show, skips::skip, skips::list, skips::return_to_pool, bulk::apply,
        exports::create, exports::list, exports::show, exports::download,
        audit::list, users::list, users::create, users::update,
        media::frame, media::frames, media::thumbnails, media::stream, media::values_at, media::alignment,
        crate::http::health::healthz, crate::http::health::readyz,
    ),
    components(schemas(User, Project, Member, ApiToken, Role, TaskType, ErrorBody, ErrorDetail,
        Batch, EpisodeSummary, EpisodeDetail, Camera, Stream)),
    modifiers(&Security, &CommonResponses),
    security(("session" = []), ("token" = [])),
)]
pub struct ApiDoc;

struct Security;

impl Modify for Security {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        let components = doc.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "session",
            SecurityScheme::ApiKey(ApiKey::Cookie(ApiKeyValue::new(crate::auth::session::COOKIE_PLAIN))),
        );
        components.add_security_scheme(
            "token",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

/// The answers every route can give besides its own: 400 for a malformed request (a path or
/// query parameter of the wrong type or out of range, unparsable JSON), 401 without valid
/// credentials (every operation but the public ones, which declare no security), and for
/// operations with a body 413 (over `max_body_bytes`) and 415 (not `application/json`). Added
/// here once instead of on each route, so the document cannot forget one.
struct CommonResponses;

impl Modify for CommonResponses {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::{ContentBuilder, Ref, RefOr, ResponseBuilder};
        let error = |description: &str| -> RefOr<utoipa::openapi::Response> {
            ResponseBuilder::new()
                .description(description)
                .content(
                    "application/json",
                    ContentBuilder::new().schema(Some(Ref::from_schema_name("ErrorBody"))).build(),
                )
                .build()
                .into()
        };
        for item in doc.paths.paths.values_mut() {
            let ops = [&mut item.get, &mut item.put, &mut item.post, &mut item.delete, &mut item.patch];
            for op in ops.into_iter().flatten() {
                let public = op.security.as_ref().is_some_and(|s| s.iter().any(|r| r == &Default::default()));
                let has_body = op.request_body.is_some();
                let r = &mut op.responses.responses;
                r.entry("400".into()).or_insert_with(|| {
                    error("Malformed request: a path or query parameter of the wrong type or out of range, or unparsable JSON")
                });
                if !public {
                    r.entry("401".into()).or_insert_with(|| error("No valid session cookie or API token"));
                }
                if has_body {
                    r.entry("413".into()).or_insert_with(|| error("Body larger than the limit (max_body_bytes)"));
                    r.entry("415".into()).or_insert_with(|| error("Body is not application/json"));
                }
            }
        }
    }
}

/// `GET /api/v1/openapi.json`.
pub async fn document() -> Json<utoipa::openapi::OpenApi> {
    Json(ApiDoc::openapi())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::text::{self, TextRule};

    /// The document states each free-text field's rule with the numbers and the pattern the
    /// server checks (`domain::text`), so the two cannot drift apart.
    #[test]
    fn text_fields_carry_the_rules_the_server_checks() {
        let doc = serde_json::to_value(ApiDoc::openapi()).expect("document");
        let fields: [(&str, &str, TextRule); 7] = [
            ("NewProject", "name", text::PROJECT_NAME),
            ("ImportRequest", "batch", text::BATCH_NAME),
            ("UploadForm", "batch", text::BATCH_NAME),
            ("TokenRequest", "label", text::TOKEN_LABEL),
            ("PrelabelImport", "source", text::PRELABEL_SOURCE),
            ("NewNote", "text", text::PROTOCOL_NOTE),
            ("Reopen", "note", text::REOPEN_NOTE),
        ];
        for (schema, field, rule) in fields {
            let p = &doc["components"]["schemas"][schema]["properties"][field];
            assert_eq!(p["pattern"], rule.pattern(), "{schema}.{field}: {p}");
            assert_eq!(p["maxLength"], rule.max_chars, "{schema}.{field}: {p}");
        }
    }
}
