-- Versioned protocols (JSON bodies; version 1 comes from the task type's defaults), the edge-case
-- notes reviewers attach to a version, and the version each annotation was made under.
create table protocols (
    id         integer primary key,
    project_id integer not null references projects (id) on delete cascade,
    version    integer not null,
    body       text    not null,
    created_by integer references users (id) on delete set null,
    created_ms integer not null,
    unique (project_id, version)
);

create table protocol_notes (
    id         integer primary key,
    project_id integer not null references projects (id) on delete cascade,
    version    integer not null,
    text       text    not null,
    created_by integer references users (id) on delete set null,
    created_ms integer not null
);
create index protocol_notes_project on protocol_notes (project_id, version);

alter table annotations add column protocol_version integer;
alter table submissions add column protocol_version integer;
