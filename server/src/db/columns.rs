//! Text columns decoded into typed values as the row is read: JSON documents and the
//! vocabulary enums of [`crate::domain::status`].
//!
//! Records, gate verdicts, reconciliation reasons and export options are stored as JSON text
//! (the same `text` column type on both databases, so one schema serves both). [`Json`] decodes
//! such a column once, in the store, straight from the borrowed column bytes: code above `db/`
//! sees `Record`s and `Gate` verdicts, never a string it has to parse again, and a row the code
//! cannot read is a decode error of the column that names it.
//!
//! The status enums decode the same way (nullable columns as `Option<_>`), so a status the
//! code does not know is a decode error too, and a misspelled status a compile error.

use crate::domain::status;
use serde::de::DeserializeOwned;
use sqlx::error::BoxDynError;
use sqlx::{Database, Decode, Type};
use std::ops::{Deref, DerefMut};

/// A JSON text column holding a `T`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Json<T>(pub T);

/// Serialises as the value itself, so a row with a JSON column can be an API body.
impl<T: serde::Serialize> serde::Serialize for Json<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(s)
    }
}

impl<T> Json<T> {
    /// The decoded value.
    pub fn into_inner(self) -> T {
        self.0
    }
}

impl<T> Deref for Json<T> {
    type Target = T;

    fn deref(&self) -> &T {
        &self.0
    }
}

impl<T> DerefMut for Json<T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.0
    }
}

/// The SQL type of a value kept in a text column: the database's text type.
macro_rules! text_type {
    (impl<$($g:ident),*> for $t:ty) => {
        impl<DB: Database $(, $g)*> Type<DB> for $t
        where
            String: Type<DB>,
        {
            fn type_info() -> DB::TypeInfo {
                <String as Type<DB>>::type_info()
            }

            fn compatible(ty: &DB::TypeInfo) -> bool {
                <String as Type<DB>>::compatible(ty)
            }
        }
    };
}

text_type!(impl<T> for Json<T>);

impl<'r, DB: Database, T: DeserializeOwned> Decode<'r, DB> for Json<T>
where
    &'r str: Decode<'r, DB>,
{
    fn decode(value: DB::ValueRef<'r>) -> Result<Self, BoxDynError> {
        let text = <&'r str as Decode<'r, DB>>::decode(value)?;
        Ok(Json(serde_json::from_str(text)?))
    }
}

/// Decodes the listed text enums (`TryFrom<String>`, from `text_enum!`) from text columns.
macro_rules! text_columns {
    ($($t:ty),+ $(,)?) => {$(
        text_type!(impl<> for $t);

        impl<'r, DB: Database> Decode<'r, DB> for $t
        where
            &'r str: Decode<'r, DB>,
        {
            fn decode(value: DB::ValueRef<'r>) -> Result<Self, BoxDynError> {
                let text = <&'r str as Decode<'r, DB>>::decode(value)?;
                Ok(<$t>::try_from(text.to_owned())?)
            }
        }
    )+};
}

text_columns!(
    status::AuditAction,
    status::AssignmentStatus,
    status::SubmitStatus,
    status::AgreementStatus,
    status::AgreementKind,
    status::GateCode,
    status::ItemStatus,
    status::ExportState,
    status::SpotCheckOutcome,
    crate::domain::tier1::Route,
);

#[cfg(test)]
mod tests {
    use super::Json;
    use crate::domain::annotation::Record;

    /// A record column decodes on both backends' text types; a corrupt one is an error that
    /// says what is wrong, not a default value.
    #[tokio::test]
    async fn decodes_text_columns_and_refuses_corrupt_ones() {
        let pool = sqlx::SqlitePool::connect("sqlite::memory:").await.expect("sqlite");
        let text = r#"{"success":true,"score":90,"confidence":0.8,"difficulty":0.2,"instruction":"pick the cube"}"#;
        let (Json(r),): (Json<Record>,) = sqlx::query_as("select $1").bind(text).fetch_one(&pool).await.expect("query");
        assert!(r.success);
        assert_eq!((r.score, r.instruction.as_str()), (90, "pick the cube"));

        let none: (Option<Json<Record>>,) = sqlx::query_as("select null").fetch_one(&pool).await.expect("query");
        assert!(none.0.is_none());

        let err = sqlx::query_as::<_, (Json<Record>,)>("select '{\"success\": 3}'")
            .fetch_one(&pool)
            .await
            .expect_err("must fail");
        assert!(err.to_string().contains("invalid type"), "{err}");
    }

    #[tokio::test]
    async fn decodes_status_columns_and_refuses_unknown_text() {
        use crate::domain::status::SpotCheckOutcome;
        let pool = sqlx::SqlitePool::connect("sqlite::memory:").await.expect("sqlite");
        let (s,): (Option<SpotCheckOutcome>,) =
            sqlx::query_as("select 'agreed'").fetch_one(&pool).await.expect("query");
        assert_eq!(s, Some(SpotCheckOutcome::Agreed));
        let (s,): (Option<SpotCheckOutcome>,) = sqlx::query_as("select null").fetch_one(&pool).await.expect("query");
        assert_eq!(s, None);
        let err =
            sqlx::query_as::<_, (SpotCheckOutcome,)>("select 'agred'").fetch_one(&pool).await.expect_err("must fail");
        assert!(err.to_string().contains("agred"), "{err}");
    }
}
