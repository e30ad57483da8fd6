//! Browser sessions and the failed-login records that rate limiting counts.

use super::accounts::{USER_COLUMNS, UserRow};
use super::{Backend, BeginWrite, Store, StoreError, with_pool, write_tx};
use crate::domain::User;

/// A live session with its user.
#[derive(Clone, Debug)]
pub struct SessionRecord {
    /// The session's owner.
    pub user: User,
    /// Login time, unix ms.
    pub created_ms: i64,
    /// Last request seen, unix ms (updated at most once a minute).
    pub last_seen_ms: i64,
}

/// Failed logins within a window.
#[derive(Clone, Copy, Debug, PartialEq, Eq, sqlx::FromRow)]
pub struct LoginFailures {
    /// For the account.
    pub by_account: i64,
    /// From the client address.
    pub by_address: i64,
}

/// Failed logins of an account (`$1`) and of a client address (`$2`) since `$3`.
const COUNT_FAILURES: &str = "select \
       (select count(*) from login_failures where username = $1 and at_ms >= $3) as by_account, \
       (select count(*) from login_failures where client_addr = $2 and at_ms >= $3) as by_address";

impl Store {
    /// Stores a new session under the hash of its id.
    pub async fn create_session(&self, id_hash: &str, user_id: i64, now_ms: i64) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            sqlx::query("insert into sessions (id_hash, user_id, created_ms, last_seen_ms) values ($1, $2, $3, $3)")
                .bind(id_hash)
                .bind(user_id)
                .bind(now_ms)
                .execute(pool)
                .await?;
        });
        Ok(())
    }

    /// The session stored under `id_hash`, if any (expiry is the caller's decision).
    pub async fn session(&self, id_hash: &str) -> Result<Option<SessionRecord>, StoreError> {
        let sql = format!(
            "select {USER_COLUMNS}, s.created_ms as session_created_ms, s.last_seen_ms \
             from sessions s join users u on u.id = s.user_id where s.id_hash = $1"
        );
        #[derive(sqlx::FromRow)]
        struct Row {
            #[sqlx(flatten)]
            user: UserRow,
            session_created_ms: i64,
            last_seen_ms: i64,
        }
        let row: Option<Row> = with_pool!(self, |pool| sqlx::query_as(&sql).bind(id_hash).fetch_optional(pool).await?);
        row.map(|r| {
            Ok(SessionRecord {
                user: r.user.try_into()?,
                created_ms: r.session_created_ms,
                last_seen_ms: r.last_seen_ms,
            })
        })
        .transpose()
    }

    /// Marks a session as used now.
    pub async fn touch_session(&self, id_hash: &str, now_ms: i64) -> Result<(), StoreError> {
        // Through the group commit on SQLite: a write of its own would take the write lock
        // (and an fsync) beside the writer task's groups.
        let id_hash = id_hash.to_owned();
        write_tx!(self, |conn| {
            sqlx::query("update sessions set last_seen_ms = $1 where id_hash = $2")
                .bind(now_ms)
                .bind(&id_hash)
                .execute(&mut *conn)
                .await?;
            Ok(())
        })
    }

    /// Deletes one session (logout, expiry).
    pub async fn delete_session(&self, id_hash: &str) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            sqlx::query("delete from sessions where id_hash = $1").bind(id_hash).execute(pool).await?;
        });
        self.access_changed();
        Ok(())
    }

    /// Deletes sessions idle since `idle_before` or created before `created_before`; returns
    /// how many went.
    pub async fn purge_sessions(&self, idle_before: i64, created_before: i64) -> Result<u64, StoreError> {
        let n = with_pool!(self, |pool| {
            sqlx::query("delete from sessions where last_seen_ms < $1 or created_ms < $2")
                .bind(idle_before)
                .bind(created_before)
                .execute(pool)
                .await?
                .rows_affected()
        });
        if n > 0 {
            self.access_changed();
        }
        Ok(n)
    }

    /// Records a failed login for `username` from `client_addr`.
    pub async fn record_login_failure(&self, username: &str, client_addr: &str, now_ms: i64) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            sqlx::query("insert into login_failures (username, client_addr, at_ms) values ($1, $2, $3)")
                .bind(username)
                .bind(client_addr)
                .bind(now_ms)
                .execute(pool)
                .await?;
        });
        Ok(())
    }

    /// Failed logins since `since_ms`: (for this account, from this address).
    pub async fn login_failures(
        &self,
        username: &str,
        client_addr: &str,
        since_ms: i64,
    ) -> Result<LoginFailures, StoreError> {
        Ok(with_pool!(self, |pool| {
            sqlx::query_as(COUNT_FAILURES).bind(username).bind(client_addr).bind(since_ms).fetch_one(pool).await?
        }))
    }

    /// Checks the login limits and, when under both, records this attempt as a failure, in one
    /// step: concurrent attempts are serialised per account and per address, so however many
    /// arrive at once, at most the limit get past. The row is written before the password is
    /// checked, because a count taken first and written after the slow hash lets a burst of
    /// attempts all read the same low count.
    ///
    /// SQLite serialises the transaction with `BEGIN IMMEDIATE`. PostgreSQL takes two
    /// transaction-scoped advisory locks, the account's then the address's (always in that
    /// order, so two attempts cannot deadlock); a hash collision only serialises two unrelated
    /// keys.
    ///
    /// `per_account` and `per_address` are the attempts allowed since `since_ms`. Returns
    /// `None` when the attempt was recorded (the row stays if the password is wrong; a success
    /// clears it with the account's other failures), or the counts that reached a limit, in
    /// which case nothing was written.
    pub async fn reserve_login_attempt(
        &self,
        username: &str,
        client_addr: &str,
        now_ms: i64,
        since_ms: i64,
        per_account: i64,
        per_address: i64,
    ) -> Result<Option<LoginFailures>, StoreError> {
        // Two lock spaces (class ids), one for accounts and one for addresses; two statements so
        // the order is certain.
        let locks: Vec<(&str, &str)> = match self.backend {
            Backend::Sqlite(_) => Vec::new(),
            Backend::Postgres(_) => vec![
                ("select pg_advisory_xact_lock(1819242353, hashtext($1))", username),
                ("select pg_advisory_xact_lock(1819242354, hashtext($1))", client_addr),
            ],
        };
        with_pool!(self, |pool| {
            let mut tx = pool.begin_write().await?;
            for &(lock, key) in &locks {
                sqlx::query(lock).bind(key).execute(&mut *tx).await?;
            }
            let counts: LoginFailures = sqlx::query_as(COUNT_FAILURES)
                .bind(username)
                .bind(client_addr)
                .bind(since_ms)
                .fetch_one(&mut *tx)
                .await?;
            if counts.by_account >= per_account || counts.by_address >= per_address {
                tx.rollback().await?;
                return Ok(Some(counts));
            }
            sqlx::query("insert into login_failures (username, client_addr, at_ms) values ($1, $2, $3)")
                .bind(username)
                .bind(client_addr)
                .bind(now_ms)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
        });
        Ok(None)
    }

    /// Forgets an account's failures after a successful login, and every record older than
    /// `before_ms`.
    pub async fn clear_login_failures(&self, username: &str, before_ms: i64) -> Result<(), StoreError> {
        with_pool!(self, |pool| {
            sqlx::query("delete from login_failures where username = $1 or at_ms < $2")
                .bind(username)
                .bind(before_ms)
                .execute(pool)
                .await?;
        });
        Ok(())
    }
}
