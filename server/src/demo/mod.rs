//! Demo episodes: realistic synthetic pick-and-place demonstrations in the native layout.
//!
//! Each episode is a rendered scene (a gripper and a coloured cube drawn per frame, seen by a
//! front camera and a wrist camera at 30 fps), joint positions and velocities (250 Hz),
//! force/torque (500 Hz) with contact onset and release, and gripper width (100 Hz), through
//! reach / grasp / transport / place. Some episodes fail (missed grasp, drop in transport,
//! misplaced). Every frame carries its index as a pixel code in its top-left corner (12 blocks
//! of 8×8, white = 1, bit 0 leftmost) and as digits in its top-right, so frame accuracy can be
//! checked by eye and by machine.

mod scene;
mod signals;
mod writer;

pub use scene::{FRAME_CODE_BITS, read_frame_code};
pub use signals::{Outcome, Plan, Rng};

/// The generator used for a demo plan's variations.
pub fn signals_rng(seed: u64) -> Rng {
    Rng::new(seed.wrapping_mul(7919))
}
pub use writer::write_episode;

/// Camera frame rate of the demo episodes.
pub const FPS: f64 = 30.0;
