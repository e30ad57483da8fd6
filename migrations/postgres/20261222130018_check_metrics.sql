-- Episode checks (issue 11): what each episode's check measured for the batch comparison
-- (outliers in duration, joint-space path length and idle time). Null until checked at a
-- version that measures them, and without a joint stream.
alter table episode_checks add column duration_s double precision;
alter table episode_checks add column path_length double precision;
alter table episode_checks add column idle_s double precision;
