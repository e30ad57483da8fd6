-- Assignments (one annotator, one episode), their autosaved drafts and view analytics, and
-- the submitted annotations. One annotation per (episode, annotator): the unique keys make a
-- second submit or a second assignment of the same pair impossible, whatever the caller does.

create table assignments (
    id           bigint generated always as identity primary key,
    project_id   bigint  not null references projects (id) on delete cascade,
    episode_id   bigint  not null references episodes (id) on delete cascade,
    user_id      bigint  not null references users (id) on delete cascade,
    -- 'in_progress' or 'submitted' (quality gates add 'rejected').
    status       text    not null default 'in_progress',
    -- Which of the episode's N overlap slots this is (tier-2 double annotation).
    slot         bigint  not null default 0,
    -- Lower runs first (tier-2 priorities).
    priority     bigint  not null default 0,
    created_ms   bigint  not null,
    updated_ms   bigint  not null,
    draft        text,
    draft_ms     bigint,
    submitted_ms bigint,
    unique (episode_id, user_id)
);
create index assignments_user on assignments (user_id, status);
create index assignments_episode on assignments (episode_id);

-- What the annotate page displayed, merged over all heartbeats of an assignment.
create table assignment_views (
    assignment_id  bigint primary key references assignments (id) on delete cascade,
    -- JSON: {"<camera>": [[first, last], ...]} inclusive, merged and sorted.
    displayed      text    not null,
    active_ms      bigint  not null,
    -- JSON: playback speeds used.
    speeds         text    not null,
    seeks          bigint  not null,
    first_input_ms bigint,
    heartbeats     bigint  not null,
    updated_ms     bigint  not null
);

create table annotations (
    id            bigint generated always as identity primary key,
    assignment_id bigint  not null unique references assignments (id) on delete cascade,
    episode_id    bigint  not null references episodes (id) on delete cascade,
    user_id       bigint  not null references users (id) on delete cascade,
    record        text    not null,
    created_ms    bigint  not null,
    unique (episode_id, user_id)
);
