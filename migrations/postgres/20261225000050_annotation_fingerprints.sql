-- Export planning (issue 10): every batch's fingerprint (count, sum and maximum of the
-- annotation ids, sum of their creation times; `db/annotations.rs`) is read from this index
-- alone. Without it the read walked the annotation rows, records and all: 0.09–0.15 s for
-- 100 000 annotations on the 2-core VM, most of a warm export plan.
create index annotations_fingerprint on annotations (episode_id, id, created_ms);
