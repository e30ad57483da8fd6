-- Every submit, accepted or rejected by the quality gates, with the gates' verdicts (JSON).
-- Rejected submissions are kept for the rejection rates; the accepted one is also the row in
-- `annotations`.
create table submissions (
    id            integer primary key,
    assignment_id integer not null references assignments (id) on delete cascade,
    record        text    not null,
    status        text    not null check (status in ('accepted', 'rejected')),
    gates         text    not null,
    created_ms    integer not null
);
create index submissions_assignment on submissions (assignment_id, id);
