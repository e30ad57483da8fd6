-- Batch review (issue 13): a lead excludes episodes with a reason (a bulk action). An excluded
-- episode is handed to nobody and never exported; including it again deletes the row (the
-- audit log keeps both actions).
create table episode_exclusions (
    episode_id  bigint  primary key references episodes (id) on delete cascade,
    project_id  bigint  not null references projects (id) on delete cascade,
    reason      text    not null,
    excluded_by bigint  references users (id) on delete set null,
    created_ms  bigint  not null
);
create index episode_exclusions_project on episode_exclusions (project_id);

-- Which episodes a finished export included: the episode browser's "exported" status.
create table export_episodes (
    export_id  bigint  not null references exports (id) on delete cascade,
    episode_id bigint  not null references episodes (id) on delete cascade,
    primary key (export_id, episode_id)
);
create index export_episodes_episode on export_episodes (episode_id);
