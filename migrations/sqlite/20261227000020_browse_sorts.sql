-- The episode browser sorts a project's episodes in the database (`db/browse_query.rs`):
-- by source name and by frame count, ties by id, one index range each instead of a sort of
-- every episode of the project.
create index episodes_project_source on episodes (project_id, source_name, id);
create index episodes_project_frames on episodes (project_id, frame_count, id);
