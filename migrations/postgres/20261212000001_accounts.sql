-- Accounts, projects, memberships, sessions, API tokens and login-failure records.
-- Every time is a bigint of unix milliseconds so that SQLite and PostgreSQL agree exactly.

create table users (
    id            bigint generated always as identity primary key,
    username      text    not null unique,
    -- PHC string of an Argon2id hash.
    password_hash text    not null,
    role          text    not null check (role in ('annotator', 'reviewer', 'lead', 'admin')),
    disabled      boolean not null default false,
    created_ms    bigint  not null
);

create table projects (
    id         bigint generated always as identity primary key,
    name       text    not null unique,
    task_type  text    not null check (task_type in
                   ('pick-place', 'assembly', 'insertion', 'drawer', 'cloth', 'bimanual')),
    created_by bigint  references users (id) on delete set null,
    created_ms bigint  not null
);

create table project_members (
    project_id bigint  not null references projects (id) on delete cascade,
    user_id    bigint  not null references users (id) on delete cascade,
    added_ms   bigint  not null,
    primary key (project_id, user_id)
);
create index project_members_user on project_members (user_id);

-- The session id itself is never stored: only its SHA-256, so a leaked database does not
-- hand out live sessions.
create table sessions (
    id_hash      text    primary key,
    user_id      bigint  not null references users (id) on delete cascade,
    created_ms   bigint  not null,
    last_seen_ms bigint  not null
);
create index sessions_user on sessions (user_id);

create table api_tokens (
    id           bigint generated always as identity primary key,
    user_id      bigint  not null references users (id) on delete cascade,
    token_hash   text    not null unique,
    label        text    not null,
    created_ms   bigint  not null,
    last_used_ms bigint
);
create index api_tokens_user on api_tokens (user_id);

-- Failed logins, kept for the rate-limit window. In the database (not in memory) so that
-- several server processes behind one load balancer share the count.
create table login_failures (
    id          bigint generated always as identity primary key,
    username    text    not null,
    client_addr text    not null,
    at_ms       bigint  not null
);
create index login_failures_user on login_failures (username, at_ms);
create index login_failures_addr on login_failures (client_addr, at_ms);
