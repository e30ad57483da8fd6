-- Automated pre-labels (a success classifier, a VLM, a contact detector), per episode and
-- source. The quality gate compares an annotator's success label with them.
create table prelabels (
    id          integer primary key,
    project_id  integer not null references projects (id) on delete cascade,
    episode_id  integer not null references episodes (id) on delete cascade,
    source      text    not null,
    success     boolean not null,
    confidence  real    not null,
    -- JSON: optional instruction, segments, events.
    extra       text    not null,
    created_ms  integer not null,
    unique (episode_id, source)
);
