//! The OpenAPI 3 document, assembled by utoipa from the handlers' `#[utoipa::path]`
//! annotations and the schema derives, so it cannot fall behind the code.

use super::{
    agreement, assignments, audit, episodes, exports, me, media, prelabels, projects, protocol, reconciliation,
    session, tier1,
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
        episodes::list, episodes::batches, episodes::show, episodes::upload, episodes::import,
        agreement::show, agreement::history, agreement::reopen, tier1::show, protocol::show, protocol::save, protocol::note, reconciliation::list, reconciliation::resolve, prelabels::import,
        assignments::next, assignments::show, assignments::draft, assignments::heartbeat, assignments::submit,
        assignments::mine,
        exports::create, exports::list, exports::show, exports::download,
        audit::list,
        media::frame, media::frames, media::thumbnails, media::stream, media::values_at, media::alignment,
        crate::http::health::healthz, crate::http::health::readyz,
    ),
    components(schemas(User, Project, Member, ApiToken, Role, TaskType, ErrorBody, ErrorDetail,
        Batch, EpisodeSummary, EpisodeDetail, Camera, Stream)),
    modifiers(&Security),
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

/// `GET /api/v1/openapi.json`.
pub async fn document() -> Json<utoipa::openapi::OpenApi> {
    Json(ApiDoc::openapi())
}
