-- Export planning and the dashboard (issue 10, issue 14 target 4): each batch's fingerprint
-- (`db/annotations.rs`) read by one ordered range scan of an index, instead of one index seek
-- per annotation through its episode (100 000 seeks for 100 000 annotations, and a sort of
-- all of them for the GROUP BY). An annotation's batch is its episode's, which never changes
-- (episodes do not move between batches), so the copy cannot go stale; every insert sets it
-- from the episode (`db/assignments.rs`, `db/bench_seed.rs`); the fingerprints' test
-- (`tests/agreement_cache.rs`) reads them after every kind of change.
-- SQLite cannot add a NOT NULL column without a default; the inserts never leave it null.
alter table annotations add column batch_id integer references batches (id) on delete cascade;
update annotations set batch_id = (select e.batch_id from episodes e where e.id = annotations.episode_id);
create index annotations_batch on annotations (batch_id, id, created_ms);
drop index annotations_fingerprint;
