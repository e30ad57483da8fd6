//! The six task types a project starts from (see `shared/domain.md`, "Task types").

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use utoipa::ToSchema;

/// The kind of task a project's episodes show; it selects the protocol defaults.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "kebab-case")]
pub enum TaskType {
    /// Simple pick-place: success + language, 30–60 s per episode.
    PickPlace,
    /// Multi-step assembly: success + 8–12 segments + contact events + language, 3–5 min.
    Assembly,
    /// Precision insertion: success + contact events + quality score + F/T, 2–4 min.
    Insertion,
    /// Drawer/cabinet opening: success + 4–6 segments + language, 1–2 min.
    Drawer,
    /// Cloth/deformable: partial credit + segments + quality score + language, 3–6 min.
    Cloth,
    /// Bimanual: success + per-arm segments + sync labels + language, 4–8 min.
    Bimanual,
}

impl TaskType {
    /// Every task type.
    pub const ALL: [TaskType; 6] = [
        TaskType::PickPlace,
        TaskType::Assembly,
        TaskType::Insertion,
        TaskType::Drawer,
        TaskType::Cloth,
        TaskType::Bimanual,
    ];

    /// The name used in the database, the API and the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            TaskType::PickPlace => "pick-place",
            TaskType::Assembly => "assembly",
            TaskType::Insertion => "insertion",
            TaskType::Drawer => "drawer",
            TaskType::Cloth => "cloth",
            TaskType::Bimanual => "bimanual",
        }
    }

    /// A human label for pages.
    pub fn label(self) -> &'static str {
        match self {
            TaskType::PickPlace => "Pick and place",
            TaskType::Assembly => "Multi-step assembly",
            TaskType::Insertion => "Precision insertion",
            TaskType::Drawer => "Drawer / cabinet opening",
            TaskType::Cloth => "Cloth / deformable",
            TaskType::Bimanual => "Bimanual",
        }
    }
}

impl fmt::Display for TaskType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

impl FromStr for TaskType {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        TaskType::ALL.into_iter().find(|t| t.as_str() == s).ok_or_else(|| {
            format!(
                "unknown task type {s:?}: expected one of pick-place, assembly, insertion, \
                 drawer, cloth, bimanual"
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_match_serde() {
        for t in TaskType::ALL {
            assert_eq!(t.as_str().parse::<TaskType>(), Ok(t));
            let json = serde_json::to_string(&t).expect("serialize");
            assert_eq!(json, format!("\"{}\"", t.as_str()));
        }
        assert!("pick_place".parse::<TaskType>().is_err());
    }
}
