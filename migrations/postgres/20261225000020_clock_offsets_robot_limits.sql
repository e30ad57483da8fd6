-- Issue 11, part 1: a lead's applied clock offset per camera and per stream (ns, the amount the
-- stamps are late: corrected time = recorded time - offset), used by the alignment Cairn
-- computes when the media are opened; the audit log records who set it, when, old and new.
-- timing_rev counts the changes so that every process's episode cache sees one within a second.
alter table episode_cameras add column clock_offset_ns bigint  not null default 0;
alter table episode_streams add column clock_offset_ns bigint  not null default 0;
alter table episodes add column timing_rev bigint  not null default 0;

-- Joint limits a project configures per robot (the episode's `robot`, or '*' for any robot
-- without an entry of its own): the joint_limit check reads them for joint streams whose file
-- carries no limits. `joints` is JSON: [{"name", "lower", "upper"}], radians.
create table robot_limits (
    project_id bigint  not null references projects (id) on delete cascade,
    robot      text    not null,
    joints     text    not null,
    updated_by bigint  references users (id) on delete set null,
    updated_ms bigint  not null,
    primary key (project_id, robot)
);
