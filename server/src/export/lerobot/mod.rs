//! LeRobot v3.0 dataset writer (see `docs/export.md`). Built in the export worktree.
