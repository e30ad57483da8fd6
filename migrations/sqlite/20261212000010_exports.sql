-- Exports (issue 10): one row per export job. The files live under <data-dir>/exports/<id>/
-- (written under a staging name and renamed when complete); the manifest is manifest.json
-- there. A server start marks rows still 'running' as failed (their process died) and removes
-- their folders, so nothing half-written is ever offered for download.
create table exports (
    id             integer primary key,
    project_id     integer not null references projects (id) on delete cascade,
    created_by     integer references users (id) on delete set null,
    created_ms     integer not null,
    format         text    not null check (format in ('lerobot', 'hdf5', 'jsonl')),
    -- JSON: batches, include_unready, min_weight, images.
    options        text    not null,
    state          text    not null default 'running' check (state in ('running', 'done', 'failed')),
    done_episodes  integer not null default 0,
    total_episodes integer not null default 0,
    exported       integer not null default 0,
    -- JSON: {"<reason code>": count} of excluded episodes.
    excluded       text    not null default '{}',
    error          text,
    bytes          integer,
    finished_ms    integer
);
create index exports_project on exports (project_id, id);
