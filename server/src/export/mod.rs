//! Export: training-ready datasets out of Cairn (issue 10, `docs/export.md`).
//!
//! [`episode::ExportEpisode`] is what every format writer receives: one episode with its final
//! label, training weight, batch agreement and opened media. The writers are
//! [`lerobot`] (LeRobot v3.0 dataset directory) and the others added beside it.

pub mod archive;
pub mod batches;
pub mod episode;
pub mod hashed;
pub mod hdf5;
pub mod job;
pub mod jsonl;
pub mod jsonl_line;
pub mod lerobot;
pub mod manifest;
pub mod writer;
