//! Crafted HDF5 episode files for the ingest-limit and leftover tests, written with the HDF5
//! library the server links: structures no recorder writes but an attacker or a bad disk can.

#![allow(dead_code)]

use std::path::Path;

/// Creates `path` without an HDF5 file lock: libhdf5 opens files without close-on-exec, so a
/// parser child spawned meanwhile (tests run in parallel) would inherit the descriptor and
/// keep the file locked against its own parser.
fn create(path: &Path) -> hdf5::File {
    hdf5::File::with_options()
        .with_fapl(|p| p.fclose_degree(hdf5::file::FileCloseDegree::Strong).file_locking(false))
        .create(path)
        .expect("create")
}

/// A file whose groups each link the next group twice, `depth` deep: 2^depth paths to the
/// bottom through a handful of objects.
pub fn diamond(path: &Path, depth: usize) {
    let f = create(path);
    f.new_dataset::<f32>().shape((4, 2)).create("/timestamp").expect("ds");
    let mut groups: Vec<hdf5::Group> = (0..=depth).map(|d| f.create_group(&format!("g{d}")).expect("g")).collect();
    groups.reverse();
    for pair in groups.windows(2) {
        let (lower, upper) = (&pair[0], &pair[1]);
        upper.link_hard(&lower.name(), "a").expect("link");
        upper.link_hard(&lower.name(), "b").expect("link");
    }
}

/// An ALOHA file whose camera declares `frames` 480×640 frames (0.92 MB each) and stores
/// none of them.
pub fn declared_but_empty(path: &Path, frames: usize) {
    let f = create(path);
    f.new_dataset::<f32>().shape((frames, 14)).create("/observations/qpos").expect("qpos");
    f.new_dataset::<u8>()
        .chunk((1, 480, 640, 3))
        .deflate(4)
        .shape((frames, 480, 640, 3))
        .create("/observations/images/cam_high")
        .expect("cam");
}

/// A valid ALOHA file that is slow to parse: its `frames` 480×640 frames are black and
/// stored as ONE gzip chunk, so reading any frame inflates all of them (~1 MB per frame).
/// Small on disk, seconds of honest work for the parser: what the limit and leftover tests
/// need a parse in progress for.
pub fn slow_aloha(path: &Path, frames: usize) {
    let f = create(path);
    let qpos = ndarray::Array2::<f32>::zeros((frames, 14));
    f.new_dataset_builder().with_data(&qpos).create("/observations/qpos").expect("qpos");
    let cam = f
        .new_dataset::<u8>()
        .chunk((frames, 480, 640, 3))
        .deflate(1)
        .shape((frames, 480, 640, 3))
        .create("/observations/images/cam_high")
        .expect("cam");
    cam.write(&ndarray::Array4::<u8>::zeros((frames, 480, 640, 3))).expect("write");
}
