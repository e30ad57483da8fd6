-- `next` in O(log n) (issue 14, target 2): the pick walks an index in queue order instead of
-- counting every episode's assignments inside its write transaction. Two columns of the episode
-- row carry what the pick used to compute per candidate:
--   live_assignments  its assignments that are not skipped (the queue's "fewest first" key);
--   pick_blocked      1 while no annotator may be handed it whatever the overlap: excluded by a
--                     lead or by an `exclude` flag without an override (db/bulk.rs EXCLUDED_SQL),
--                     its batch halted (HELD_SQL), an open skip, a tier-1 route of
--                     `auto_accepted`, or a `spot_check` that has its one annotator.
-- Triggers keep both in step with every write of the tables they summarise, so that no write
-- path (bulk actions, restores, cascades, future code) can forget them; `next` still checks the
-- original conditions on the rows it visits (db/assignments.rs), the columns only order and skip.

alter table episodes add column live_assignments bigint not null default 0;
alter table episodes add column pick_blocked integer not null default 0;
update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped');
update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end);
-- The queue's order: fewest live assignments, then ingest order; uncertainty first within a
-- level of live assignments (db/assignments.rs walks the levels).
create index episodes_pick on episodes (project_id, pick_blocked, live_assignments, id);
create index episodes_pick_uncertain on episodes (project_id, pick_blocked, live_assignments, (prelabel_confidence is null), prelabel_confidence, id);
-- Concurrency: the episode row is locked first and the columns are recomputed by later
-- statements, each of which (PL/pgSQL, read committed) takes a fresh snapshot: a concurrent
-- change of the same episode commits before this recount reads, or recounts after it. A plain
-- `update ... set x = (select ...)` would read a snapshot from before the lock wait and could
-- overwrite a newer count. The lock is `for no key update` (what an update of these columns
-- takes anyway): it does not conflict with the key-share locks that the foreign keys of the
-- triggering rows hold on the episode, so two submits of one episode queue, not deadlock.
create function cairn_pick_refresh(ep bigint) returns void language plpgsql as $$
begin
    perform 1 from episodes where id = ep for no key update;
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id = ep;
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id = ep;
end $$;
create function cairn_pick_refresh_batch(b bigint) returns void language plpgsql as $$
begin
    perform 1 from episodes where batch_id = b order by id for no key update;
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where batch_id = b;
end $$;
create function cairn_pick_episode_row() returns trigger language plpgsql as $$
begin
    if tg_op in ('UPDATE', 'DELETE') then perform cairn_pick_refresh(old.episode_id); end if;
    if tg_op in ('INSERT', 'UPDATE') then perform cairn_pick_refresh(new.episode_id); end if;
    return null;
end $$;
create function cairn_pick_hold_row() returns trigger language plpgsql as $$
begin
    if tg_op in ('UPDATE', 'DELETE') then perform cairn_pick_refresh_batch(old.batch_id); end if;
    if tg_op in ('INSERT', 'UPDATE') then perform cairn_pick_refresh_batch(new.batch_id); end if;
    return null;
end $$;
create function cairn_pick_new_episode() returns trigger language plpgsql as $$
begin
    perform cairn_pick_refresh(new.id);
    return null;
end $$;
create trigger assignments_pick after insert or update of status, episode_id or delete on assignments for each row execute function cairn_pick_episode_row();
create trigger episode_exclusions_pick after insert or update of episode_id or delete on episode_exclusions for each row execute function cairn_pick_episode_row();
create trigger episode_flags_pick after insert or update of severity, episode_id or delete on episode_flags for each row execute function cairn_pick_episode_row();
create trigger check_overrides_pick after insert or update of episode_id or delete on check_overrides for each row execute function cairn_pick_episode_row();
create trigger episode_routes_pick after insert or update of route, episode_id or delete on episode_routes for each row execute function cairn_pick_episode_row();
create trigger episode_skips_pick after insert or update of returned_ms, episode_id or delete on episode_skips for each row execute function cairn_pick_episode_row();
create trigger batch_holds_pick after insert or update of batch_id, reopened_ms or delete on batch_holds for each row execute function cairn_pick_hold_row();
create trigger episodes_pick after insert or update of batch_id on episodes for each row execute function cairn_pick_new_episode();
