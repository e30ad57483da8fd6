//! Roles, ordered by what they may do: annotator < reviewer < lead < admin.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use utoipa::ToSchema;

/// A user's role. The order of the variants is the order of privilege, so `role >= Role::Lead`
/// reads as "lead or more".
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Labels episodes.
    Annotator,
    /// Senior reviewer: works the reconciliation queue.
    Reviewer,
    /// Project lead: manages projects, members and protocols; reads dashboards.
    Lead,
    /// Administers the whole server; sees every project.
    Admin,
}

impl Role {
    /// Every role, lowest first.
    pub const ALL: [Role; 4] = [Role::Annotator, Role::Reviewer, Role::Lead, Role::Admin];

    /// The name used in the database, the API and the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Annotator => "annotator",
            Role::Reviewer => "reviewer",
            Role::Lead => "lead",
            Role::Admin => "admin",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

impl FromStr for Role {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Role::ALL
            .into_iter()
            .find(|r| r.as_str() == s)
            .ok_or_else(|| format!("unknown role {s:?}: expected annotator, reviewer, lead or admin"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_privilege() {
        assert!(Role::Annotator < Role::Reviewer);
        assert!(Role::Reviewer < Role::Lead);
        assert!(Role::Lead < Role::Admin);
    }

    #[test]
    fn parses_every_name_and_rejects_others() {
        for r in Role::ALL {
            assert_eq!(r.as_str().parse::<Role>(), Ok(r));
        }
        assert!("Admin".parse::<Role>().is_err());
        assert!("root".parse::<Role>().is_err());
    }
}
