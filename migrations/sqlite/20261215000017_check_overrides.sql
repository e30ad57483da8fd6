-- A lead's decision to keep an episode whose checks said "exclude" (issue 11): with it, the
-- episode is handed out and exported as any other. The audit log records who and when.
create table check_overrides (
    episode_id integer primary key references episodes (id) on delete cascade,
    project_id integer not null references projects (id) on delete cascade,
    decided_by integer references users (id) on delete set null,
    created_ms integer not null
);
