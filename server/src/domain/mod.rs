//! Domain types and rules with no I/O: roles, task types, names, and the records the store
//! returns. Everything here is plain data and pure functions, easy to test on its own.

pub mod adjudicate;
pub mod agreement;
pub mod annotation;
pub mod batch_agreement;
pub mod batch_stats;
pub mod browse;
pub mod check_clock;
pub mod check_frames;
pub mod check_gripper;
pub mod check_outliers;
pub mod check_signals;
pub mod check_thresholds;
pub mod checks;
pub mod corrections;
pub mod detect;
pub mod differences;
pub mod effort;
mod episode;
pub mod final_label;
pub mod gates;
pub mod holds;
mod model;
pub mod prelabel;
pub mod protocol;
pub mod protocol_spec;
pub mod readiness;
pub mod reconcile;
pub mod robot_limits;
mod role;
pub mod status;
mod task_type;
pub mod text;
pub mod tier1;
mod validate;
pub mod views;
pub mod vocabulary;
pub mod weights;

pub use episode::{Batch, Camera, EpisodeDetail, EpisodeSummary, Stream};
pub use model::{ApiToken, Member, Project, User};
pub use role::Role;
pub use task_type::TaskType;
pub use validate::{
    FieldError, batch_name, parse_row_interval, validate_batch_name, validate_password, validate_project_name,
    validate_row_interval, validate_username,
};
