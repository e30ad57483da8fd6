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

alter table episodes add column live_assignments integer not null default 0;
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
create trigger assignments_pick_insert after insert on assignments for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (new.episode_id);
end;
create trigger assignments_pick_update after update of status, episode_id on assignments for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id, new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id, new.episode_id);
end;
create trigger assignments_pick_delete after delete on assignments for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id);
end;
create trigger episode_exclusions_pick_insert after insert on episode_exclusions for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (new.episode_id);
end;
create trigger episode_exclusions_pick_update after update of episode_id on episode_exclusions for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id, new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id, new.episode_id);
end;
create trigger episode_exclusions_pick_delete after delete on episode_exclusions for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id);
end;
create trigger episode_flags_pick_insert after insert on episode_flags for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (new.episode_id);
end;
create trigger episode_flags_pick_update after update of severity, episode_id on episode_flags for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id, new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id, new.episode_id);
end;
create trigger episode_flags_pick_delete after delete on episode_flags for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id);
end;
create trigger check_overrides_pick_insert after insert on check_overrides for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (new.episode_id);
end;
create trigger check_overrides_pick_update after update of episode_id on check_overrides for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id, new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id, new.episode_id);
end;
create trigger check_overrides_pick_delete after delete on check_overrides for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id);
end;
create trigger episode_routes_pick_insert after insert on episode_routes for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (new.episode_id);
end;
create trigger episode_routes_pick_update after update of route, episode_id on episode_routes for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id, new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id, new.episode_id);
end;
create trigger episode_routes_pick_delete after delete on episode_routes for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id);
end;
create trigger episode_skips_pick_insert after insert on episode_skips for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (new.episode_id);
end;
create trigger episode_skips_pick_update after update of returned_ms, episode_id on episode_skips for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id, new.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id, new.episode_id);
end;
create trigger episode_skips_pick_delete after delete on episode_skips for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (old.episode_id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (old.episode_id);
end;
create trigger batch_holds_pick_insert after insert on batch_holds for each row begin
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where batch_id = new.batch_id;
end;
create trigger batch_holds_pick_update after update of batch_id, reopened_ms on batch_holds for each row begin
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where batch_id = old.batch_id;
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where batch_id = new.batch_id;
end;
create trigger batch_holds_pick_delete after delete on batch_holds for each row begin
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where batch_id = old.batch_id;
end;
create trigger episodes_pick_insert after insert on episodes for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (new.id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (new.id);
end;
create trigger episodes_pick_move after update of batch_id on episodes for each row begin
    update episodes set live_assignments = (select count(*) from assignments a where a.episode_id = episodes.id and a.status <> 'skipped') where id in (new.id);
    update episodes set pick_blocked = (case when exists (select 1 from episode_exclusions x where x.episode_id = episodes.id)
     or (exists (select 1 from episode_flags xf where xf.episode_id = episodes.id and xf.severity = 'exclude')
         and not exists (select 1 from check_overrides xo where xo.episode_id = episodes.id))
     or exists (select 1 from batch_holds h where h.batch_id = episodes.batch_id and h.reopened_ms is null)
     or exists (select 1 from episode_skips s where s.episode_id = episodes.id and s.returned_ms is null)
     or exists (select 1 from episode_routes r where r.episode_id = episodes.id
                and (r.route = 'auto_accepted' or (r.route = 'spot_check' and episodes.live_assignments >= 1)))
     then 1 else 0 end) where id in (new.id);
end;
