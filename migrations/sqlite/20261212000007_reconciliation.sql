-- The reconciliation queue: one item per episode whose annotators disagree (or whose batch
-- must be reconciled), and the reviewer's final record with who decided and why.
create table reconciliations (
    id           integer primary key,
    project_id   integer not null references projects (id) on delete cascade,
    episode_id   integer not null unique references episodes (id) on delete cascade,
    -- JSON list of reasons: {"code", "detail"}.
    reasons      text    not null,
    status       text    not null default 'open' check (status in ('open', 'resolved')),
    final_record text,
    rationale    text,
    resolved_by  integer references users (id) on delete set null,
    resolved_ms  integer,
    created_ms   integer not null
);
create index reconciliations_project on reconciliations (project_id, status);
