-- The built-in detectors' pre-labels of every detector version (issue 11, part 3): a re-run
-- replaces the rows in `prelabels` (what the gate, tier 1 and the pages read), so the
-- correction rates of an earlier version would be lost with them. A version's rows are kept
-- here, written in the same transaction as `prelabels`, and the correction rates are
-- reported per detector and version from this table. Imported sources have no version and
-- are read from `prelabels` alone.
create table prelabel_versions (
    project_id     bigint  not null references projects (id) on delete cascade,
    episode_id     bigint  not null references episodes (id) on delete cascade,
    source         text    not null,
    -- domain::detect::DETECT_VERSION of the run that wrote the row.
    version        bigint  not null,
    success        boolean not null,
    confidence     double precision not null,
    judges_success boolean not null,
    -- JSON: segments, events and their confidences, as in `prelabels`.
    extra          text    not null,
    created_ms     bigint  not null,
    primary key (episode_id, source, version)
);
create index prelabel_versions_project on prelabel_versions (project_id);

-- The rows stored before this table existed belong to the version their episode's detection
-- finished at.
insert into prelabel_versions (project_id, episode_id, source, version, success, confidence, judges_success, extra, created_ms)
select p.project_id, p.episode_id, p.source, d.version, p.success, p.confidence, p.judges_success, p.extra, p.created_ms
from prelabels p join episode_detections d on d.episode_id = p.episode_id
where p.source in ('cairn.contact', 'cairn.phases', 'cairn.success') and d.state = 'done';
