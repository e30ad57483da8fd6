//! A lead's corrections to an episode's recording that the checks suggest (issue 11): the
//! clock offset of a camera or a stream (the `clock_offset` finding's estimate, or any value),
//! applied to the alignment every reader sees (`media::EpisodeMedia`), recorded in the audit log
//! with the old and the new value and reverted by setting 0; and the joint limits a project
//! configures per robot for the `joint_limit` check.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::Series;
use crate::domain::robot_limits::{self, RobotLimits};
use crate::domain::status::AuditAction;
use crate::error::{Error, Result};
use crate::state::AppState;
use serde::{Deserialize, Serialize};
use serde_json::json;
use utoipa::ToSchema;

/// The largest offset accepted, ms: a clock 10 s off is no synchronization error but a
/// different recording.
pub const MAX_OFFSET_MS: f64 = 10_000.0;

/// Which series to shift, and by how much.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ClockOffsetRequest {
    /// A camera of the episode (give this or `stream`).
    #[schema(max_length = 200)]
    pub camera: Option<String>,
    /// A stream of the episode (give this or `camera`).
    #[schema(max_length = 200)]
    pub stream: Option<String>,
    /// How late the series' stamps are, ms (the `clock_offset` finding's value; 0 reverts to
    /// the recorded timing). At most 10 000 either way.
    #[schema(minimum = -10000, maximum = 10000)]
    pub offset_ms: f64,
}

/// An applied offset: the series, the new value and the one it replaced.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct ClockOffset {
    pub episode_id: i64,
    pub camera: Option<String>,
    pub stream: Option<String>,
    /// The offset now applied, ms.
    pub offset_ms: f64,
    /// The offset it replaced, ms.
    pub previous_offset_ms: f64,
}

fn ms(ns: i64) -> f64 {
    ns as f64 / 1e6
}

/// Applies `req` to episode `id` (leads and admins of its project), so that the alignment
/// served from now on (frame values, stream windows, exports) places the series' stamp `t` at
/// `t − offset`; records it in the audit log.
pub async fn set_clock_offset(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    req: &ClockOffsetRequest,
) -> Result<ClockOffset> {
    let e = authz::episode(state, user, id, ProjectAction::AlignClocks).await?;
    let (series, field, name) = match (&req.camera, &req.stream) {
        (Some(c), None) => (Series::Camera, "camera", c),
        (None, Some(s)) => (Series::Stream, "stream", s),
        _ => return Err(Error::invalid("camera", "give either a camera or a stream, not both and not neither")),
    };
    let known = match series {
        Series::Camera => e.cameras.iter().any(|c| &c.name == name),
        Series::Stream => e.streams.iter().any(|s| &s.name == name),
    };
    if !known {
        return Err(Error::invalid(field, format!("episode {id} has no {field} {name:?}")));
    }
    if !req.offset_ms.is_finite() || req.offset_ms.abs() > MAX_OFFSET_MS {
        return Err(Error::invalid("offset_ms", format!("must be a number from -{MAX_OFFSET_MS} to {MAX_OFFSET_MS}")));
    }
    let offset_ns = (req.offset_ms * 1e6).round() as i64;
    let old = state.store.set_clock_offset(id, series, name, offset_ns).await?;
    // This process sees the change at once; the others within `state::episodes::REVALIDATE`.
    state.episodes.forget(id);
    let out = ClockOffset {
        episode_id: id,
        camera: req.camera.clone(),
        stream: req.stream.clone(),
        offset_ms: ms(offset_ns),
        previous_offset_ms: ms(old),
    };
    let mut detail =
        json!({"episode_id": id, "previous_offset_ms": out.previous_offset_ms, "offset_ms": out.offset_ms});
    detail[field] = json!(name);
    let subject = format!("episode {id} {field} {name}");
    crate::workflow::audit::record(
        state,
        &crate::workflow::audit::by(user),
        AuditAction::ClockOffsetSet,
        Some(e.episode.project_id),
        &subject,
        detail,
    )
    .await?;
    Ok(out)
}

/// A project's configured joint limits per robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotLimitSet {
    /// Every robot's entry (`*`: any robot without its own); the whole set is replaced.
    pub robots: Vec<RobotLimits>,
}

/// Project `id`'s robot limits (members: the check's inputs, not anyone's labels).
pub async fn robot_limits(state: &AppState, user: &CurrentUser, id: i64) -> Result<RobotLimitSet> {
    let p = authz::project(state, user, id, ProjectAction::View).await?;
    Ok(RobotLimitSet { robots: state.store.robot_limits(p.id).await? })
}

/// Replaces project `id`'s robot limits (leads and admins), validated first (an error names
/// the field and the joint); recorded in the audit log with the set before. Takes effect at
/// the next check of an episode (`cairn check` re-checks now).
pub async fn save_robot_limits(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    set: &RobotLimitSet,
) -> Result<RobotLimitSet> {
    let p = authz::project(state, user, id, ProjectAction::ManageProtocol).await?;
    robot_limits::validate(&set.robots)?;
    let before = state.store.replace_robot_limits(p.id, &set.robots, Some(user.user.id), state.clock.now_ms()).await?;
    let detail = json!({ "before": before, "after": set.robots });
    let by = crate::workflow::audit::by(user);
    crate::workflow::audit::record(state, &by, AuditAction::RobotLimitsSaved, Some(p.id), &p.name, detail).await?;
    Ok(set.clone())
}
