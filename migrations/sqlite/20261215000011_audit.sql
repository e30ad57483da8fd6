-- The audit log (issue 15): who did what to accounts, memberships, protocols, batches,
-- pre-labels and exports. Append-only; readable by admins (GET /api/v1/audit, /admin/audit).
create table audit_log (
    id         integer primary key,
    at_ms      integer not null,
    -- The acting user; null for the operator at the command line (actor says so).
    actor_id   integer references users (id) on delete set null,
    actor      text    not null,
    action     text    not null,
    project_id integer references projects (id) on delete set null,
    -- What was acted on, in words ("user ann", "batch day-3").
    subject    text    not null,
    -- JSON object with the particulars (the new role, the protocol version, the export id).
    detail     text    not null default '{}'
);
create index audit_log_at on audit_log (at_ms);
