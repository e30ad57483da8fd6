-- The place pose of every episode the success detector called a success from its signals
-- (issue 11: where the object was set down, against the batch). The joints at the release
-- and their travel over the episode (JSON, `domain::detect::place::PlacePose`), the
-- signals' own call (JSON: success, confidence, reason, judged), and whether the stored
-- pre-labels carry the place rule's "set down far" failure instead. The rule re-judges a
-- project's episodes from this table after each detection, without reading their pre-labels.
create table place_poses (
    episode_id bigint  primary key references episodes (id) on delete cascade,
    project_id bigint  not null references projects (id) on delete cascade,
    batch_id   bigint  not null references batches (id) on delete cascade,
    pose       text    not null,
    signals    text    not null,
    far        boolean not null
);
create index place_poses_project on place_poses (project_id);
