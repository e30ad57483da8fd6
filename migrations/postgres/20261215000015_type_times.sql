-- Time per annotation type (issue 13): the annotate page attributes its active time to the part
-- of the record it led to; JSON {"success", "partial_credit", "segments", "events", "language",
-- "other", "review"} in ms, together at most active_ms.
alter table assignment_views add column type_ms text not null default '{}';
