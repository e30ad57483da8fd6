-- The built-in detectors (issue 11, part 2): contact events, phases and success as
-- pre-labels. Every running server works through the episodes without a result at the
-- current detector version, like the episode checks: a row here is the claim, then the result.
create table episode_detections (
    episode_id  bigint primary key references episodes (id) on delete cascade,
    version     bigint not null,
    -- 'running' (claimed) or 'done' / 'failed'.
    state       text    not null,
    claimed_ms  bigint not null,
    finished_ms bigint,
    error       text
);
create index episode_detections_state on episode_detections (state, version);

-- The phase model of a project per lane ('' for one lane, 'left', 'right'): fitted on its
-- episodes or from its accepted and reconciled human segments (`cairn detect --fit`).
create table phase_models (
    project_id  bigint not null references projects (id) on delete cascade,
    lane        text    not null,
    -- JSON: domain::detect::hmm::PhaseModel.
    model       text    not null,
    fitted_ms   bigint not null,
    primary key (project_id, lane)
);

-- Whether a pre-label's success call is a judgement of success (the contact and phase
-- detectors' rows carry the success detector's call but do not judge it): only these count
-- for the success gate, tier 1 and the pages' "most confident pre-label".
alter table prelabels add column judges_success boolean not null default true;
