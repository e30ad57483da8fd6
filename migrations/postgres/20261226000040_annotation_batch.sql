-- Export planning and the dashboard (issue 10, issue 14 target 4): each batch's fingerprint
-- (`db/annotations.rs`) read by one ordered range scan of an index, instead of one index seek
-- per annotation through its episode. An annotation's batch is its episode's, which never
-- changes (episodes do not move between batches), so the copy cannot go stale; every insert
-- sets it from the episode (`db/assignments.rs`, `db/bench_seed.rs`); the fingerprints' test
-- (`tests/agreement_cache.rs`) reads them after every kind of change.
alter table annotations add column batch_id bigint references batches (id) on delete cascade;
update annotations n set batch_id = e.batch_id from episodes e where e.id = n.episode_id;
alter table annotations alter column batch_id set not null;
create index annotations_batch on annotations (batch_id, id, created_ms);
drop index annotations_fingerprint;
