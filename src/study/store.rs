//! Where a study's tables live: a SQLite file in the study's directory (the default, compiled
//! in) or a schema of a PostgreSQL database that several servers share.
//!
//! The study's SQL ([`super::db`]) is written once, in the dialect both share, with `?1`, `?2`,
//! … for parameters; this module runs it on either. Its values are the four kinds the tables
//! hold ([`Value`]); the differences it hides are the placeholders (`$1` on PostgreSQL), the
//! identity column, how the layout version is kept, and how a transaction takes its lock.

use anyhow::{bail, Context, Result};
use std::cell::RefCell;
use std::fmt;
use std::path::{Path, PathBuf};

/// A value in or out of a table.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// SQL `NULL`.
    Null,
    /// An integer (`BIGINT` on PostgreSQL); a truth value reads as 0 or 1.
    Int(i64),
    /// A floating-point number.
    Real(f64),
    /// Text.
    Text(String),
}

impl From<i64> for Value {
    fn from(v: i64) -> Value {
        Value::Int(v)
    }
}

impl From<usize> for Value {
    fn from(v: usize) -> Value {
        Value::Int(v as i64)
    }
}

impl From<&str> for Value {
    fn from(v: &str) -> Value {
        Value::Text(v.to_string())
    }
}

impl From<String> for Value {
    fn from(v: String) -> Value {
        Value::Text(v)
    }
}

impl From<&String> for Value {
    fn from(v: &String) -> Value {
        Value::Text(v.clone())
    }
}

impl<T: Into<Value>> From<Option<T>> for Value {
    fn from(v: Option<T>) -> Value {
        v.map_or(Value::Null, Into::into)
    }
}

/// The parameters of a statement, `?1` first.
macro_rules! params {
    ($($value:expr),* $(,)?) => {
        &[$($crate::study::store::Value::from($value)),*][..]
    };
}
pub(crate) use params;

/// One row of a query's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Row(Vec<Value>);

impl Row {
    /// Column `i`'s integer.
    pub fn int(&self, i: usize) -> Result<i64> {
        match self.0.get(i) {
            Some(Value::Int(v)) => Ok(*v),
            other => bail!("column {i}: expected an integer, found {other:?}"),
        }
    }

    /// Column `i`'s text.
    pub fn text(&self, i: usize) -> Result<String> {
        self.text_or_null(i)?
            .with_context(|| format!("column {i}: expected text, found NULL"))
    }

    /// Column `i`'s text, or `None` for `NULL`.
    pub fn text_or_null(&self, i: usize) -> Result<Option<String>> {
        match self.0.get(i) {
            Some(Value::Text(v)) => Ok(Some(v.clone())),
            Some(Value::Null) => Ok(None),
            other => bail!("column {i}: expected text, found {other:?}"),
        }
    }
}

/// Which database a study is kept in.
#[derive(Clone, PartialEq, Eq)]
pub enum Location {
    /// `study.db` in the study's directory.
    Sqlite(PathBuf),
    /// The study named `name` in the PostgreSQL database at `url`.
    Postgres {
        /// `postgres://user:password@host:port/database`.
        url: String,
        /// The study's name: its tables are in the schema `gem_<name>`.
        name: String,
    },
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Sqlite(path) => write!(f, "{}", path.display()),
            Location::Postgres { url, name } => {
                write!(f, "study `{name}` in {}", without_password(url))
            }
        }
    }
}

impl Location {
    /// The schema that holds a PostgreSQL study's tables.
    fn schema(name: &str) -> String {
        format!("gem_{name}")
    }
}

/// `url` with its password, if any, replaced by `***` (for messages and logs).
pub fn without_password(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let (authority, path) = rest.split_once('/').unwrap_or((rest, ""));
    match authority.rsplit_once('@') {
        Some((user_info, host)) if user_info.contains(':') => {
            let user = user_info.split(':').next().unwrap_or("");
            format!("{scheme}://{user}:***@{host}/{path}")
        }
        _ => url.to_string(),
    }
}

/// A study's name in a PostgreSQL database, as given or as its directory is named: lower-case
/// letters, digits and `_`, 1–40 of them, starting with a letter.
pub fn study_name(name: &str) -> Result<String> {
    let ok = !name.is_empty()
        && name.len() <= 40
        && name.starts_with(|c: char| c.is_ascii_lowercase())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !ok {
        return Err(crate::error::bad_input(format!(
            "`{name}` cannot name a study in a database: use 1–40 lower-case letters, digits \
             and `_`, starting with a letter (`--name`)"
        )));
    }
    Ok(name.to_string())
}

/// An open connection to a study's tables.
pub struct Conn {
    inner: Inner,
    location: Location,
}

enum Inner {
    Sqlite(rusqlite::Connection),
    // `postgres::Client` takes `&mut self` for every statement; the study's handle is shared
    // behind a mutex and read through `&self`, so the client sits in a `RefCell`.
    Postgres(Box<RefCell<postgres::Client>>),
}

/// How a connection is opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// To create the study: its tables must not exist yet.
    Create,
    /// To read and write.
    ReadWrite,
    /// To read only (`status`, `report`, while a server may be writing).
    ReadOnly,
}

impl Conn {
    /// Connects to `location`.
    pub fn open(location: &Location, access: Access) -> Result<Conn> {
        let inner = match location {
            Location::Sqlite(path) => Inner::Sqlite(open_sqlite(path, access)?),
            Location::Postgres { url, name } => {
                Inner::Postgres(Box::new(RefCell::new(open_postgres(url, name, access)?)))
            }
        };
        Ok(Conn {
            inner,
            location: location.clone(),
        })
    }

    /// Where the study is.
    pub fn location(&self) -> &Location {
        &self.location
    }

    /// Whether this is a PostgreSQL database, which several servers may share.
    pub fn is_shared(&self) -> bool {
        matches!(self.inner, Inner::Postgres(_))
    }

    /// Runs `sql` (one statement); returns the number of rows it changed.
    pub fn execute(&self, sql: &str, params: &[Value]) -> Result<u64> {
        match &self.inner {
            Inner::Sqlite(c) => {
                Ok(c.execute(sql, rusqlite::params_from_iter(params.iter()))? as u64)
            }
            Inner::Postgres(c) => {
                let sql = dollar_placeholders(sql);
                let refs = pg_params(params);
                Ok(c.borrow_mut().execute(sql.as_str(), &refs)?)
            }
        }
    }

    /// Runs the query `sql`; returns its rows.
    pub fn query(&self, sql: &str, params: &[Value]) -> Result<Vec<Row>> {
        match &self.inner {
            Inner::Sqlite(c) => {
                let mut statement = c.prepare_cached(sql)?;
                let width = statement.column_count();
                let mut rows = statement.query(rusqlite::params_from_iter(params.iter()))?;
                let mut out = Vec::new();
                while let Some(row) = rows.next()? {
                    let mut values = Vec::with_capacity(width);
                    for i in 0..width {
                        values.push(sqlite_value(row.get_ref(i)?)?);
                    }
                    out.push(Row(values));
                }
                Ok(out)
            }
            Inner::Postgres(c) => {
                let sql = dollar_placeholders(sql);
                let refs = pg_params(params);
                let rows = c.borrow_mut().query(sql.as_str(), &refs)?;
                rows.iter().map(pg_row).collect()
            }
        }
    }

    /// The first row of `sql`'s result, if any.
    pub fn query_first(&self, sql: &str, params: &[Value]) -> Result<Option<Row>> {
        Ok(self.query(sql, params)?.into_iter().next())
    }

    /// Runs several statements (no parameters), as a migration's text is.
    pub fn batch(&self, sql: &str) -> Result<()> {
        match &self.inner {
            Inner::Sqlite(c) => c.execute_batch(sql)?,
            Inner::Postgres(c) => c.borrow_mut().batch_execute(&postgres_ddl(sql))?,
        }
        Ok(())
    }

    /// Runs `work` in one transaction: committed if it returns `Ok`, rolled back otherwise. It
    /// holds the write lock from its start (SQLite's `BEGIN IMMEDIATE`; on PostgreSQL the rows
    /// it reads `FOR UPDATE` are locked, see [`Conn::for_update`]).
    pub fn transaction<T>(&self, work: impl FnOnce(&Conn) -> Result<T>) -> Result<T> {
        self.batch_plain(match self.inner {
            Inner::Sqlite(_) => "BEGIN IMMEDIATE",
            Inner::Postgres(_) => "BEGIN",
        })?;
        match work(self) {
            Ok(value) => {
                self.batch_plain("COMMIT")?;
                Ok(value)
            }
            Err(e) => {
                // The error that stopped the work is the one to report.
                let _ = self.batch_plain("ROLLBACK");
                Err(e)
            }
        }
    }

    fn batch_plain(&self, sql: &str) -> Result<()> {
        match &self.inner {
            Inner::Sqlite(c) => c.execute_batch(sql)?,
            Inner::Postgres(c) => c.borrow_mut().batch_execute(sql)?,
        }
        Ok(())
    }

    /// What a `SELECT` inside a transaction ends with to take the rows it reads for this
    /// transaction alone, passing over rows another server's transaction holds. SQLite's
    /// transaction locks the whole database already.
    pub fn for_update(&self) -> &'static str {
        match self.inner {
            Inner::Sqlite(_) => "",
            Inner::Postgres(_) => " FOR UPDATE SKIP LOCKED",
        }
    }

    /// The layout version the tables are at (0: no tables).
    pub fn layout(&self) -> Result<i64> {
        match &self.inner {
            Inner::Sqlite(c) => Ok(c.pragma_query_value(None, "user_version", |r| r.get(0))?),
            Inner::Postgres(_) => {
                let row = self.query_first("SELECT version FROM layout", &[])?;
                row.map_or(Ok(0), |r| r.int(0))
            }
        }
    }

    /// Records the layout version (inside the transaction that brought the tables to it).
    pub fn set_layout(&self, version: i64) -> Result<()> {
        match &self.inner {
            Inner::Sqlite(c) => c.pragma_update(None, "user_version", version)?,
            Inner::Postgres(_) => {
                self.batch("CREATE TABLE IF NOT EXISTS layout (version INTEGER NOT NULL)")?;
                self.execute("DELETE FROM layout", &[])?;
                self.execute("INSERT INTO layout (version) VALUES (?1)", params![version])?;
            }
        }
        Ok(())
    }

    /// Makes sure no other connection migrates the same study at once (on PostgreSQL, a lock
    /// held to the end of the transaction; SQLite's transaction excludes others already).
    pub fn lock_for_migration(&self) -> Result<()> {
        if let Location::Postgres { name, .. } = &self.location {
            // It returns `void`: run, not read.
            self.execute(
                "SELECT pg_advisory_xact_lock(?1)",
                params![study_key(name) << 32],
            )?;
        }
        Ok(())
    }

    /// Takes participant `participant` for this connection's server, if no other server has
    /// them: whether it did. Held until the connection closes (a killed server's are freed
    /// when the database sees its connection drop). SQLite's study has one server: always.
    pub fn claim(&self, participant: i64) -> Result<bool> {
        let Location::Postgres { name, .. } = &self.location else {
            return Ok(true);
        };
        let key = (study_key(name) << 32) | (participant & 0xffff_ffff);
        let row = self.query_first("SELECT pg_try_advisory_lock(?1)", params![key])?;
        Ok(row.context("no answer to a lock")?.int(0)? == 1)
    }

    /// Takes back a PostgreSQL study's schema if it holds no table (a `create` that failed
    /// after making it).
    pub fn drop_if_empty(&self) -> Result<()> {
        if let Location::Postgres { name, .. } = &self.location {
            self.batch_plain(&format!("DROP SCHEMA \"{}\"", Location::schema(name)))?;
        }
        Ok(())
    }

    /// Whether `error` is the database refusing a second row of a unique key.
    pub fn is_unique_violation(error: &anyhow::Error) -> bool {
        if let Some(e) = error.downcast_ref::<postgres::Error>() {
            return e.code() == Some(&postgres::error::SqlState::UNIQUE_VIOLATION);
        }
        if let Some(rusqlite::Error::SqliteFailure(e, _)) = error.downcast_ref::<rusqlite::Error>()
        {
            return e.extended_code == rusqlite::ffi::SQLITE_CONSTRAINT_UNIQUE
                || e.extended_code == rusqlite::ffi::SQLITE_CONSTRAINT_PRIMARYKEY;
        }
        false
    }
}

/// A stable 31-bit number for a study's name: the high half of its participants' lock keys.
fn study_key(name: &str) -> i64 {
    // FNV-1a: the same on every machine and every build, unlike std's hasher.
    let mut hash: u32 = 0x811c_9dc5;
    for byte in name.bytes() {
        hash ^= u32::from(byte);
        hash = hash.wrapping_mul(0x0100_0193);
    }
    i64::from(hash & 0x7fff_ffff)
}

fn open_sqlite(path: &Path, access: Access) -> Result<rusqlite::Connection> {
    use rusqlite::OpenFlags;
    let flags = match access {
        Access::Create => OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_CREATE,
        Access::ReadWrite => OpenFlags::SQLITE_OPEN_READ_WRITE,
        Access::ReadOnly => OpenFlags::SQLITE_OPEN_READ_ONLY,
    } | OpenFlags::SQLITE_OPEN_NO_MUTEX;
    let conn = rusqlite::Connection::open_with_flags(path, flags)
        .with_context(|| format!("cannot open {}", path.display()))?;
    // A writer waits for another (a `status` reading, the other server refused by its lock)
    // rather than failing at once.
    conn.busy_timeout(std::time::Duration::from_secs(10))?;
    if access != Access::ReadOnly {
        // Every write is its own transaction and survives a killed process and a power cut.
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "FULL")?;
    }
    conn.pragma_update(None, "foreign_keys", true)?;
    Ok(conn)
}

fn open_postgres(url: &str, name: &str, access: Access) -> Result<postgres::Client> {
    let shown = without_password(url);
    let mut config: postgres::Config = url.parse().map_err(|e| {
        crate::error::bad_input(format!("--database {shown}: not a database URL: {e}"))
    })?;
    if config.get_connect_timeout().is_none() {
        config.connect_timeout(std::time::Duration::from_secs(10));
    }
    config.application_name("gem study");
    let mut client = config.connect(postgres::NoTls).map_err(|e| {
        crate::error::bad_input(format!(
            "cannot reach the database at {shown}: {:#}",
            anyhow::Error::from(e)
        ))
    })?;
    let schema = Location::schema(name);
    let exists = !client
        .query(
            "SELECT 1 FROM information_schema.schemata WHERE schema_name = $1",
            &[&schema],
        )?
        .is_empty();
    match (access, exists) {
        (Access::Create, true) => {
            return Err(crate::error::bad_input(format!(
                "{shown} holds a study named `{name}` already: choose another name (--name)"
            )))
        }
        (Access::Create, false) => client.batch_execute(&format!("CREATE SCHEMA \"{schema}\""))?,
        (_, false) => {
            return Err(crate::error::bad_input(format!(
                "{shown} holds no study named `{name}` (make one with `gem study create … \
                 --database`, or name it with --name)"
            )))
        }
        (_, true) => {}
    }
    client.batch_execute(&format!("SET search_path TO \"{schema}\""))?;
    if access == Access::ReadOnly {
        client.batch_execute("SET default_transaction_read_only = on")?;
    }
    Ok(client)
}

/// `sql` with SQLite's `?N` placeholders as PostgreSQL's `$N`.
fn dollar_placeholders(sql: &str) -> String {
    sql.replace('?', "$")
}

/// The study's schema text as PostgreSQL takes it: 64-bit integers, and identity columns where
/// SQLite has its row ids.
fn postgres_ddl(sql: &str) -> String {
    sql.replace(
        "INTEGER PRIMARY KEY",
        "BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY",
    )
    .replace("INTEGER", "BIGINT")
    .replace(" REAL", " DOUBLE PRECISION")
}

fn pg_params(params: &[Value]) -> Vec<&(dyn postgres::types::ToSql + Sync)> {
    params
        .iter()
        .map(|p| p as &(dyn postgres::types::ToSql + Sync))
        .collect()
}

fn pg_row(row: &postgres::Row) -> Result<Row> {
    use postgres::types::Type;
    let mut values = Vec::with_capacity(row.len());
    for (i, column) in row.columns().iter().enumerate() {
        let ty = column.type_();
        let value = if *ty == Type::INT8 {
            row.try_get::<_, Option<i64>>(i)?.map(Value::Int)
        } else if *ty == Type::INT4 {
            row.try_get::<_, Option<i32>>(i)?
                .map(|v| Value::Int(v.into()))
        } else if *ty == Type::BOOL {
            row.try_get::<_, Option<bool>>(i)?
                .map(|v| Value::Int(v.into()))
        } else if *ty == Type::FLOAT8 {
            row.try_get::<_, Option<f64>>(i)?.map(Value::Real)
        } else if *ty == Type::TEXT || *ty == Type::VARCHAR || *ty == Type::NAME {
            row.try_get::<_, Option<String>>(i)?.map(Value::Text)
        } else {
            bail!(
                "column {}: a type the study does not use ({ty})",
                column.name()
            );
        };
        values.push(value.unwrap_or(Value::Null));
    }
    Ok(Row(values))
}

fn sqlite_value(value: rusqlite::types::ValueRef<'_>) -> Result<Value> {
    use rusqlite::types::ValueRef;
    Ok(match value {
        ValueRef::Null => Value::Null,
        ValueRef::Integer(v) => Value::Int(v),
        ValueRef::Real(v) => Value::Real(v),
        ValueRef::Text(t) => Value::Text(String::from_utf8(t.to_vec()).context("text not UTF-8")?),
        ValueRef::Blob(_) => bail!("a blob, which the study does not use"),
    })
}

impl rusqlite::ToSql for Value {
    fn to_sql(&self) -> rusqlite::Result<rusqlite::types::ToSqlOutput<'_>> {
        use rusqlite::types::{ToSqlOutput, ValueRef};
        Ok(ToSqlOutput::Borrowed(match self {
            Value::Null => ValueRef::Null,
            Value::Int(v) => ValueRef::Integer(*v),
            Value::Real(v) => ValueRef::Real(*v),
            Value::Text(v) => ValueRef::Text(v.as_bytes()),
        }))
    }
}

impl postgres::types::ToSql for Value {
    fn to_sql(
        &self,
        ty: &postgres::types::Type,
        out: &mut bytes::BytesMut,
    ) -> std::result::Result<postgres::types::IsNull, Box<dyn std::error::Error + Sync + Send>>
    {
        use postgres::types::{IsNull, Type};
        match self {
            Value::Null => Ok(IsNull::Yes),
            Value::Int(v) if *ty == Type::INT4 => i32::try_from(*v)?.to_sql(ty, out),
            Value::Int(v) => v.to_sql(ty, out),
            Value::Real(v) => v.to_sql(ty, out),
            Value::Text(v) => v.to_sql(ty, out),
        }
    }

    fn accepts(_: &postgres::types::Type) -> bool {
        // Each value checks the column's type as it is written (above).
        true
    }

    postgres::types::to_sql_checked!();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_password_is_never_shown() {
        assert_eq!(
            without_password("postgres://gem:secret@db.example:5432/studies"),
            "postgres://gem:***@db.example:5432/studies"
        );
        assert_eq!(
            without_password("postgres://gem@localhost/x"),
            "postgres://gem@localhost/x"
        );
    }

    #[test]
    fn names_are_checked() {
        assert!(study_name("pilot_2").is_ok());
        for bad in ["", "2pilot", "Pilot", "a-b", "a;drop", &"x".repeat(41)] {
            assert!(study_name(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_schema_reads_as_postgresql_takes_it() {
        let ddl = postgres_ddl("id INTEGER PRIMARY KEY, n INTEGER NOT NULL, x REAL");
        assert_eq!(
            ddl,
            "id BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY, n BIGINT NOT NULL, x DOUBLE PRECISION"
        );
        assert_eq!(
            dollar_placeholders("a = ?1 AND b = ?2"),
            "a = $1 AND b = $2"
        );
    }

    #[test]
    fn study_keys_are_stable() {
        assert_eq!(study_key("pilot"), study_key("pilot"));
        assert_ne!(study_key("pilot"), study_key("pilot2"));
        assert!(study_key("x") < 1 << 31);
    }
}
