-- Batches, episodes, and the cameras and streams of each episode. Bulk data (frames, samples)
-- lives in the media store; these rows describe it. An episode row is inserted only after its
-- media folder is complete, in one transaction with its cameras and streams.

create table batches (
    id         integer primary key,
    project_id integer not null references projects (id) on delete cascade,
    name       text    not null,
    created_ms integer not null,
    unique (project_id, name)
);

create table episodes (
    id               integer primary key,
    project_id       integer not null references projects (id) on delete cascade,
    batch_id         integer not null references batches (id) on delete cascade,
    -- SHA-256 of the source file: the identity used for idempotent ingest.
    content_hash     text    not null,
    -- Folder of the episode's media under <data-dir>/media.
    media_key        text    not null,
    source_name      text    not null,
    source_bytes     integer not null,
    format           text    not null,
    task             text,
    robot            text,
    operator         text,
    start_ns         integer not null,
    duration_ns      integer not null,
    reference_camera text    not null,
    frame_count      integer not null,
    -- Format-specific attributes and timing checks, as JSON.
    details          text    not null,
    created_by       integer references users (id) on delete set null,
    created_ms       integer not null,
    unique (project_id, content_hash)
);
create index episodes_batch on episodes (batch_id, id);

create table episode_cameras (
    episode_id  integer not null references episodes (id) on delete cascade,
    idx         integer not null,
    name        text    not null,
    frame_count integer not null,
    width       integer not null,
    height      integer not null,
    fps         real    not null,
    -- 'jpeg' (stored as recorded) or 'raw' (encoded once at ingest).
    source      text    not null,
    -- 'rgb', or 'bgr' for JPEGs written by OpenCV from RGB arrays (shown with R and B swapped back).
    color_order text    not null,
    timing      text    not null,
    primary key (episode_id, idx),
    unique (episode_id, name)
);

create table episode_streams (
    episode_id    integer not null references episodes (id) on delete cascade,
    idx           integer not null,
    name          text    not null,
    kind          text    not null,
    channel_names text    not null,
    sample_count  integer not null,
    rate_hz       real    not null,
    value_type    text    not null,
    lower_limits  text,
    upper_limits  text,
    timing        text    not null,
    primary key (episode_id, idx),
    unique (episode_id, name)
);
