-- Every submit, accepted or rejected by the quality gates, with the gates' verdicts (JSON).
-- Rejected submissions are kept for the rejection rates; the accepted one is also the row in
-- `annotations`.
create table submissions (
    id            bigint generated always as identity primary key,
    assignment_id bigint  not null references assignments (id) on delete cascade,
    record        text    not null,
    status        text    not null check (status in ('accepted', 'rejected')),
    gates         text    not null,
    created_ms    bigint  not null
);
create index submissions_assignment on submissions (assignment_id, id);
