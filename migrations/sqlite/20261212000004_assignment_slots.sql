-- Tier-2 double annotation: each episode has N slots (default 2), each taken at most once.
-- The unique slot is what makes concurrent `next` calls safe on every backend: two requests
-- that computed the same free slot cannot both insert it; the loser retries.
create unique index assignments_episode_slot on assignments (episode_id, slot);
