-- Episode checks (issue 11, tier 0): every running server works through the episodes that have
-- no result at the current check version (a CLI ingest next to a running server included);
-- a row here is the claim, then the result. A claim older than a few minutes whose worker died
-- is taken over.
create table episode_checks (
    episode_id  bigint primary key references episodes (id) on delete cascade,
    version     bigint not null,
    -- 'running' (claimed) or 'done' / 'failed'.
    state       text    not null,
    claimed_ms  bigint not null,
    finished_ms bigint,
    error       text
);
create index episode_checks_state on episode_checks (state, version);

-- The findings: frames on the reference camera's timeline.
create table episode_flags (
    id          bigint generated always as identity primary key,
    episode_id  bigint not null references episodes (id) on delete cascade,
    code        text    not null,
    severity    text    not null check (severity in ('info', 'warn', 'exclude')),
    camera      text,
    stream      text,
    channel     text,
    start_frame bigint not null,
    end_frame   bigint not null,
    value       double precision    not null,
    threshold   double precision    not null,
    detail      text    not null
);
create index episode_flags_episode on episode_flags (episode_id);
