-- Tier 1: an episode whose pre-label is confident enough (and whose protocol enables tier 1)
-- is accepted automatically, or, for a random share per batch (10%), sent to one human as a
-- spot-check. A spot-check that disagrees with the pre-label escalates the episode to full
-- tier-2 annotation. Episodes without a row here are ordinary tier-2 episodes.
create table episode_routes (
    episode_id       integer primary key references episodes (id) on delete cascade,
    project_id       integer not null references projects (id) on delete cascade,
    -- 'auto_accepted' (no human), 'spot_check' (one human), 'escalated' (the protocol's overlap).
    route            text    not null,
    -- The pre-label the decision was made on.
    source           text    not null,
    success          boolean not null,
    confidence       real    not null,
    protocol_version integer not null,
    decided_ms       integer not null,
    -- Spot-checks: null while pending, then 'agreed' or 'disagreed'.
    outcome          text,
    outcome_ms       integer
);
create index episode_routes_project on episode_routes (project_id, route);

-- Batches halted by low agreement: no new assignments until a lead re-opens the batch with a
-- protocol revision. Rows are kept after the re-open (the dashboard's history).
create table batch_holds (
    id               integer primary key,
    batch_id         integer not null references batches (id) on delete cascade,
    halted_ms        integer not null,
    -- The protocol version in force when the batch halted; a re-open needs a later one.
    halted_version   integer not null,
    reason           text    not null,
    reopened_ms      integer,
    reopened_by      integer references users (id) on delete set null,
    reopened_version integer,
    reopen_note      text
);
-- At most one open hold per batch: two concurrent submits cannot halt a batch twice.
create unique index batch_holds_open on batch_holds (batch_id) where reopened_ms is null;
