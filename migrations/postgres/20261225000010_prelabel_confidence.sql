-- Uncertainty-ordered queues (issue 11, part 3): the lowest confidence among an episode's
-- pre-labels, kept beside the episode by every write of its pre-labels (db/prelabels.rs,
-- db/detect.rs), so that `next` orders by a column of the rows it already reads instead of
-- looking up the pre-labels of every candidate episode inside its write transaction.
-- Null: the episode has no pre-label.
alter table episodes add column prelabel_confidence double precision;
update episodes set prelabel_confidence = (select min(p.confidence) from prelabels p where p.episode_id = episodes.id);
-- The queue's order within a project: least confident first.
create index episodes_prelabel_confidence on episodes (project_id, prelabel_confidence, id);
