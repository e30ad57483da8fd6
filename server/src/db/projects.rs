//! Projects and their members.

use super::error::ConflictExt;
use super::{BeginWrite, Store, StoreError, with_pool};
use crate::domain::{Member, Project, Role, TaskType, User};

#[derive(sqlx::FromRow)]
struct ProjectRow {
    id: i64,
    name: String,
    task_type: String,
    created_ms: i64,
}

impl TryFrom<ProjectRow> for Project {
    type Error = StoreError;
    fn try_from(r: ProjectRow) -> Result<Project, StoreError> {
        let task_type = r.task_type.parse::<TaskType>().map_err(StoreError::Corrupt)?;
        Ok(Project { id: r.id, name: r.name, task_type, created_ms: r.created_ms })
    }
}

const PROJECT_COLUMNS: &str = "p.id, p.name, p.task_type, p.created_ms";

/// A project and whether a given user is a member of it (what `authz` decides on).
#[derive(Clone, Debug)]
pub struct ProjectAccess {
    /// The project.
    pub project: Project,
    /// Whether the user is a member.
    pub member: bool,
}

impl Store {
    /// Creates a project; its creator (when given) becomes its first member, in the same
    /// transaction. `Conflict` when the name is taken.
    pub async fn create_project(
        &self,
        name: &str,
        task_type: TaskType,
        creator: Option<i64>,
        now_ms: i64,
    ) -> Result<Project, StoreError> {
        let row: ProjectRow = with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let row: ProjectRow = sqlx::query_as(
                "insert into projects (name, task_type, created_by, created_ms) values ($1, $2, $3, $4) \
                 returning id, name, task_type, created_ms",
            )
            .bind(name)
            .bind(task_type.as_str())
            .bind(creator)
            .bind(now_ms)
            .fetch_one(&mut *tx)
            .await
            .on_conflict(|| format!("a project named {name:?} already exists"))?;
            if let Some(user_id) = creator {
                sqlx::query("insert into project_members (project_id, user_id, added_ms) values ($1, $2, $3)")
                    .bind(row.id)
                    .bind(user_id)
                    .bind(now_ms)
                    .execute(&mut *tx)
                    .await?;
            }
            tx.commit().await?;
            row
        });
        self.access_changed();
        row.try_into()
    }

    /// A project by id.
    pub async fn project(&self, id: i64) -> Result<Project, StoreError> {
        let sql = format!("select {PROJECT_COLUMNS} from projects p where p.id = $1");
        let row: ProjectRow = with_pool!(self, |pool| sqlx::query_as(&sql).bind(id).fetch_one(pool).await?);
        row.try_into()
    }

    /// A project by name.
    pub async fn project_by_name(&self, name: &str) -> Result<Project, StoreError> {
        let sql = format!("select {PROJECT_COLUMNS} from projects p where p.name = $1");
        let row: ProjectRow = with_pool!(self, |pool| sqlx::query_as(&sql).bind(name).fetch_one(pool).await?);
        row.try_into()
    }

    /// The projects `user` may see: all for an admin, else those they are a member of.
    pub async fn projects_visible_to(&self, user: &User) -> Result<Vec<Project>, StoreError> {
        if user.role == Role::Admin {
            return self.list_projects().await;
        }
        let rows: Vec<ProjectRow> = {
            let sql = format!(
                "select {PROJECT_COLUMNS} from projects p join project_members m on m.project_id = p.id \
                 where m.user_id = $1 order by p.name"
            );
            with_pool!(self, |pool| sqlx::query_as(&sql).bind(user.id).fetch_all(pool).await?)
        };
        rows.into_iter().map(TryInto::try_into).collect()
    }

    /// Every project, by name.
    pub async fn list_projects(&self) -> Result<Vec<Project>, StoreError> {
        let sql = format!("select {PROJECT_COLUMNS} from projects p order by p.name");
        let rows: Vec<ProjectRow> = with_pool!(self, |pool| sqlx::query_as(&sql).fetch_all(pool).await?);
        rows.into_iter().map(TryInto::try_into).collect()
    }

    /// A project and whether `user_id` is a member of it, in one query (the authorization
    /// check on every project-scoped request).
    pub async fn project_for(&self, id: i64, user_id: i64) -> Result<ProjectAccess, StoreError> {
        let sql = format!(
            "select {PROJECT_COLUMNS}, exists(select 1 from project_members m where m.project_id = p.id and m.user_id = $2) as member \
             from projects p where p.id = $1"
        );
        #[derive(sqlx::FromRow)]
        struct Row {
            #[sqlx(flatten)]
            project: ProjectRow,
            member: bool,
        }
        let row: Row = with_pool!(self, |pool| sqlx::query_as(&sql).bind(id).bind(user_id).fetch_one(pool).await?);
        Ok(ProjectAccess { project: row.project.try_into()?, member: row.member })
    }

    /// Whether `user_id` is a member of `project_id`.
    pub async fn is_member(&self, project_id: i64, user_id: i64) -> Result<bool, StoreError> {
        let n: i64 = with_pool!(self, |pool| {
            sqlx::query_scalar("select count(*) from project_members where project_id = $1 and user_id = $2")
                .bind(project_id)
                .bind(user_id)
                .fetch_one(pool)
                .await?
        });
        Ok(n > 0)
    }

    /// Adds a member; returns false when they already were one.
    pub async fn add_member(&self, project_id: i64, user_id: i64, now_ms: i64) -> Result<bool, StoreError> {
        let n = with_pool!(self, |pool| {
            sqlx::query(
                "insert into project_members (project_id, user_id, added_ms) values ($1, $2, $3) \
                 on conflict (project_id, user_id) do nothing",
            )
            .bind(project_id)
            .bind(user_id)
            .bind(now_ms)
            .execute(pool)
            .await?
            .rows_affected()
        });
        self.access_changed();
        Ok(n > 0)
    }

    /// Removes a member; `NotFound` when they were not one.
    pub async fn remove_member(&self, project_id: i64, user_id: i64) -> Result<(), StoreError> {
        let n = with_pool!(self, |pool| {
            sqlx::query("delete from project_members where project_id = $1 and user_id = $2")
                .bind(project_id)
                .bind(user_id)
                .execute(pool)
                .await?
                .rows_affected()
        });
        self.access_changed();
        if n == 0 { Err(StoreError::NotFound) } else { Ok(()) }
    }

    /// A project's members, by name.
    pub async fn members(&self, project_id: i64) -> Result<Vec<Member>, StoreError> {
        let rows: Vec<(i64, String, String, i64)> = with_pool!(self, |pool| {
            sqlx::query_as(
                "select u.id, u.username, u.role, m.added_ms from project_members m \
                 join users u on u.id = m.user_id where m.project_id = $1 order by u.username",
            )
            .bind(project_id)
            .fetch_all(pool)
            .await?
        });
        rows.into_iter()
            .map(|(user_id, username, role, added_ms)| {
                let role = role.parse::<Role>().map_err(StoreError::Corrupt)?;
                Ok(Member { user_id, username, role, added_ms })
            })
            .collect()
    }
}
