-- Send-back (issue 13): a reviewer returns an annotation to its annotator with a comment. The
-- annotation is withdrawn (it no longer counts), the assignment is in progress again with the
-- record as its draft, and the reconciliation item closes; a new one opens after the
-- resubmission if the two still disagree. This table keeps who sent what back and why.
create table send_backs (
    id            integer primary key,
    assignment_id integer not null references assignments (id) on delete cascade,
    project_id    integer not null references projects (id) on delete cascade,
    episode_id    integer not null references episodes (id) on delete cascade,
    reviewer_id   integer references users (id) on delete set null,
    comment       text    not null,
    created_ms    integer not null
);
create index send_backs_assignment on send_backs (assignment_id);
