//! Users and API tokens.

use super::error::ConflictExt;
use super::{BeginWrite, Store, StoreError, with_pool, write_tx};
use crate::domain::{ApiToken, Role, User};

#[derive(sqlx::FromRow)]
pub(crate) struct UserRow {
    pub id: i64,
    pub username: String,
    pub role: String,
    pub disabled: bool,
    pub created_ms: i64,
}

impl TryFrom<UserRow> for User {
    type Error = StoreError;
    fn try_from(r: UserRow) -> Result<User, StoreError> {
        let role = r.role.parse::<Role>().map_err(StoreError::Corrupt)?;
        Ok(User { id: r.id, username: r.username, role, disabled: r.disabled, created_ms: r.created_ms })
    }
}

#[derive(sqlx::FromRow)]
struct TokenRow {
    id: i64,
    user_id: i64,
    label: String,
    created_ms: i64,
    last_used_ms: Option<i64>,
}

impl From<TokenRow> for ApiToken {
    fn from(r: TokenRow) -> ApiToken {
        ApiToken {
            id: r.id,
            user_id: r.user_id,
            label: r.label,
            created_ms: r.created_ms,
            last_used_ms: r.last_used_ms,
        }
    }
}

pub(crate) const USER_COLUMNS: &str = "u.id, u.username, u.role, u.disabled, u.created_ms";

/// A user with their stored password hash (for checking a login).
#[derive(Clone, Debug)]
pub struct Credentials {
    /// The user.
    pub user: User,
    /// Their Argon2id PHC string.
    pub password_hash: String,
}

/// The user an API token belongs to, and the token.
#[derive(Clone, Debug)]
pub struct TokenOwner {
    /// Whose token it is.
    pub user: User,
    /// The token's metadata.
    pub token: ApiToken,
}

impl Store {
    /// Creates a user; `Conflict` when the name is taken.
    pub async fn create_user(
        &self,
        username: &str,
        password_hash: &str,
        role: Role,
        now_ms: i64,
    ) -> Result<User, StoreError> {
        let row: UserRow = with_pool!(self, |pool| {
            sqlx::query_as(
                "insert into users (username, password_hash, role, disabled, created_ms) \
                 values ($1, $2, $3, $4, $5) returning id, username, role, disabled, created_ms",
            )
            .bind(username)
            .bind(password_hash)
            .bind(role.as_str())
            .bind(false)
            .bind(now_ms)
            .fetch_one(pool)
            .await
            .on_conflict(|| format!("user {username:?} already exists"))?
        });
        row.try_into()
    }

    /// A user by name, with the stored password hash.
    pub async fn user_with_hash(&self, username: &str) -> Result<Option<Credentials>, StoreError> {
        let sql = format!("select {USER_COLUMNS}, u.password_hash from users u where u.username = $1");
        let row: Option<(i64, String, String, bool, i64, String)> =
            with_pool!(self, |pool| { sqlx::query_as(&sql).bind(username).fetch_optional(pool).await? });
        row.map(|(id, username, role, disabled, created_ms, hash)| {
            let user = UserRow { id, username, role, disabled, created_ms }.try_into()?;
            Ok(Credentials { user, password_hash: hash })
        })
        .transpose()
    }

    /// A user by name.
    pub async fn user_by_name(&self, username: &str) -> Result<User, StoreError> {
        let sql = format!("select {USER_COLUMNS} from users u where u.username = $1");
        let row: UserRow = with_pool!(self, |pool| sqlx::query_as(&sql).bind(username).fetch_one(pool).await?);
        row.try_into()
    }

    /// A user by id.
    pub async fn user_by_id(&self, id: i64) -> Result<User, StoreError> {
        let sql = format!("select {USER_COLUMNS} from users u where u.id = $1");
        let row: UserRow = with_pool!(self, |pool| sqlx::query_as(&sql).bind(id).fetch_one(pool).await?);
        row.try_into()
    }

    /// A user's stored password hash.
    pub async fn password_hash(&self, user_id: i64) -> Result<String, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_scalar("select password_hash from users where id = $1").bind(user_id).fetch_one(pool).await?
        }))
    }

    /// Every user, by name.
    pub async fn list_users(&self) -> Result<Vec<User>, StoreError> {
        let sql = format!("select {USER_COLUMNS} from users u order by u.username");
        let rows: Vec<UserRow> = with_pool!(self, |pool| sqlx::query_as(&sql).fetch_all(pool).await?);
        rows.into_iter().map(TryInto::try_into).collect()
    }

    /// Changes a user's role.
    pub async fn set_role(&self, username: &str, role: Role) -> Result<User, StoreError> {
        let row: UserRow = with_pool!(self, |pool| {
            sqlx::query_as(
                "update users set role = $1 where username = $2 returning id, username, role, disabled, created_ms",
            )
            .bind(role.as_str())
            .bind(username)
            .fetch_one(pool)
            .await?
        });
        self.access_changed();
        row.try_into()
    }

    /// Enables a disabled user again (they log in with their password as it was).
    pub async fn enable_user(&self, username: &str) -> Result<User, StoreError> {
        let row: UserRow = with_pool!(self, |pool| {
            sqlx::query_as(
                "update users set disabled = $1 where username = $2 returning id, username, role, disabled, created_ms",
            )
            .bind(false)
            .bind(username)
            .fetch_one(pool)
            .await?
        });
        self.access_changed();
        row.try_into()
    }

    /// Disables a user and, in the same transaction, ends all of its sessions.
    pub async fn disable_user(&self, username: &str) -> Result<User, StoreError> {
        let row: UserRow = with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let row: UserRow = sqlx::query_as(
                "update users set disabled = $1 where username = $2 returning id, username, role, disabled, created_ms",
            )
            .bind(true)
            .bind(username)
            .fetch_one(&mut *tx)
            .await?;
            sqlx::query("delete from sessions where user_id = $1").bind(row.id).execute(&mut *tx).await?;
            tx.commit().await?;
            row
        });
        self.access_changed();
        row.try_into()
    }

    /// Replaces a user's password hash and ends every session of the user except `keep`
    /// (the hash of the session that made the change, if any).
    pub async fn set_password_hash(&self, user_id: i64, hash: &str, keep: Option<&str>) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            let done = sqlx::query("update users set password_hash = $1 where id = $2")
                .bind(hash)
                .bind(user_id)
                .execute(&mut *tx)
                .await?;
            if done.rows_affected() == 0 {
                return Err(StoreError::NotFound);
            }
            sqlx::query("delete from sessions where user_id = $1 and id_hash <> $2")
                .bind(user_id)
                .bind(keep.unwrap_or(""))
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
        });
        self.access_changed();
        Ok(())
    }

    /// Stores a new API token (its hash) for a user.
    pub async fn create_token(
        &self,
        user_id: i64,
        token_hash: &str,
        label: &str,
        now_ms: i64,
    ) -> Result<ApiToken, StoreError> {
        let row: TokenRow = with_pool!(self, |pool| {
            sqlx::query_as(
                "insert into api_tokens (user_id, token_hash, label, created_ms) values ($1, $2, $3, $4) \
                 returning id, user_id, label, created_ms, last_used_ms",
            )
            .bind(user_id)
            .bind(token_hash)
            .bind(label)
            .bind(now_ms)
            .fetch_one(pool)
            .await?
        });
        Ok(row.into())
    }

    /// The user a token hash belongs to, with the token's id and last use.
    pub async fn token_user(&self, token_hash: &str) -> Result<Option<TokenOwner>, StoreError> {
        let sql = format!(
            "select {USER_COLUMNS}, t.id as token_id, t.label, t.created_ms as token_created_ms, t.last_used_ms \
             from api_tokens t join users u on u.id = t.user_id where t.token_hash = $1"
        );
        #[derive(sqlx::FromRow)]
        struct Row {
            #[sqlx(flatten)]
            user: UserRow,
            token_id: i64,
            label: String,
            token_created_ms: i64,
            last_used_ms: Option<i64>,
        }
        let row: Option<Row> =
            with_pool!(self, |pool| sqlx::query_as(&sql).bind(token_hash).fetch_optional(pool).await?);
        row.map(|r| {
            let token = ApiToken {
                id: r.token_id,
                user_id: r.user.id,
                label: r.label,
                created_ms: r.token_created_ms,
                last_used_ms: r.last_used_ms,
            };
            Ok(TokenOwner { user: r.user.try_into()?, token })
        })
        .transpose()
    }

    /// Records that a token was used.
    pub async fn touch_token(&self, token_id: i64, now_ms: i64) -> Result<(), StoreError> {
        // Through the group commit on SQLite, as `touch_session`.
        write_tx!(self, |conn| {
            sqlx::query("update api_tokens set last_used_ms = $1 where id = $2")
                .bind(now_ms)
                .bind(token_id)
                .execute(&mut *conn)
                .await?;
            Ok(())
        })
    }

    /// A user's tokens, newest first.
    pub async fn list_tokens(&self, user_id: i64) -> Result<Vec<ApiToken>, StoreError> {
        let rows: Vec<TokenRow> = with_pool!(self, |pool| {
            sqlx::query_as(
                "select id, user_id, label, created_ms, last_used_ms from api_tokens where user_id = $1 order by id desc",
            )
            .bind(user_id)
            .fetch_all(pool)
            .await?
        });
        Ok(rows.into_iter().map(Into::into).collect())
    }

    /// Revokes one of a user's tokens; `NotFound` when it is not theirs.
    pub async fn delete_token(&self, user_id: i64, token_id: i64) -> Result<(), StoreError> {
        let done = with_pool!(self, |pool| {
            sqlx::query("delete from api_tokens where id = $1 and user_id = $2")
                .bind(token_id)
                .bind(user_id)
                .execute(pool)
                .await?
                .rows_affected()
        });
        self.access_changed();
        if done == 0 { Err(StoreError::NotFound) } else { Ok(()) }
    }
}
