-- A lead's decision to keep an episode whose checks said "exclude" (issue 11): with it, the
-- episode is handed out and exported as any other. The audit log records who and when.
create table check_overrides (
    episode_id bigint primary key references episodes (id) on delete cascade,
    project_id bigint not null references projects (id) on delete cascade,
    decided_by bigint references users (id) on delete set null,
    created_ms bigint not null
);
