//! The records the store hands out. Times are unix milliseconds.

use super::{Role, TaskType};
use serde::Serialize;
use utoipa::ToSchema;

/// An account. The password hash never leaves the store through this type.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, ToSchema)]
pub struct User {
    pub id: i64,
    /// Unique login name.
    pub username: String,
    /// Global role.
    pub role: Role,
    /// A disabled user cannot log in and its sessions and tokens are refused.
    pub disabled: bool,
    /// Creation time, unix ms.
    pub created_ms: i64,
}

/// A project: episodes, members and (later) a protocol.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, ToSchema)]
pub struct Project {
    pub id: i64,
    /// Unique name.
    pub name: String,
    /// The task type the protocol defaults come from.
    pub task_type: TaskType,
    /// Creation time, unix ms.
    pub created_ms: i64,
}

/// A member of a project, as listed on the project page.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, ToSchema)]
pub struct Member {
    /// The user's id.
    pub user_id: i64,
    /// The user's login name.
    pub username: String,
    /// The user's global role.
    pub role: Role,
    /// When the user was added, unix ms.
    pub added_ms: i64,
}

/// An API token's metadata; the secret itself is shown once at creation and stored hashed.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, ToSchema)]
pub struct ApiToken {
    pub id: i64,
    /// Owner.
    pub user_id: i64,
    /// Free-text label ("ingest pipeline").
    pub label: String,
    /// Creation time, unix ms.
    pub created_ms: i64,
    /// Last use, unix ms (updated at most once a minute).
    pub last_used_ms: Option<i64>,
}
