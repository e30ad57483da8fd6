-- Flag and skip (issue 13): an annotator who cannot label an episode (camera dead, wrong task)
-- releases the assignment with a reason; the episode is handed to nobody until a lead returns
-- it to the pool. The assignment stays, with status 'skipped', so its history is kept.
create table episode_skips (
    id            integer primary key,
    assignment_id integer not null unique references assignments (id) on delete cascade,
    project_id    integer not null references projects (id) on delete cascade,
    episode_id    integer not null references episodes (id) on delete cascade,
    user_id       integer not null references users (id) on delete cascade,
    reason        text    not null,
    created_ms    integer not null,
    -- Set when a lead returns the episode to the pool.
    returned_ms   integer,
    returned_by   integer references users (id) on delete set null
);
create index episode_skips_open on episode_skips (episode_id) where returned_ms is null;
create index episode_skips_project on episode_skips (project_id, returned_ms);
