-- The audit log (issue 15): who did what to accounts, memberships, protocols, batches,
-- pre-labels and exports. Append-only; readable by admins (GET /api/v1/audit, /admin/audit).
create table audit_log (
    id         bigint  generated always as identity primary key,
    at_ms      bigint  not null,
    -- The acting user; null for the operator at the command line (actor says so).
    actor_id   bigint  references users (id) on delete set null,
    actor      text    not null,
    action     text    not null,
    project_id bigint  references projects (id) on delete set null,
    -- What was acted on, in words ("user ann", "batch day-3").
    subject    text    not null,
    -- JSON object with the particulars (the new role, the protocol version, the export id).
    detail     text    not null default '{}'
);
create index audit_log_at on audit_log (at_ms);
