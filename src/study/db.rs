//! The study's database, `study.db` in its directory: SQLite (compiled into the binary), the
//! one place a study's answers are kept.
//!
//! | table | one row per |
//! |---|---|
//! | `settings` | the study's settings (`study`: [`Settings`] as JSON) |
//! | `participants` | participant: label, link token, when they began |
//! | `sessions` | participant × method: its position in their order, seed, run directory, start, end |
//! | `queries` | query shown: its session, id, state, what it tested, when it was ready |
//! | `answers` | entry of a session's answer log, in order: an answer, or an undo of the last one |
//! | `events` | thing that happened: a server start, a participant joining, consenting or declining, a session starting or ending, a learner failing |
//! | `catches` | catch query answered: its place in the session, the state, the answer the task's goal gives, the participant's, when it was taken back if it was |
//!
//! A participant row also holds what a recruiting platform said of them (`external_id`, unique:
//! a returning person gets the same row), when their link was first opened (a link opened is
//! never handed out by the join URL), and their consent (agree or decline, the text's version,
//! when).
//!
//! Every write is its own transaction, in WAL mode with `synchronous = FULL`: once a write
//! returns, it survives a killed process and a power cut. `UNIQUE (session, entry)` makes a
//! second copy of an answer impossible, not merely unlikely.

use crate::serve::answers::{AnswerRecord, Entry, UndoRecord};
use anyhow::{bail, Context, Result};
use gem_driver::RunSpec;
use gem_learn::oracle::Answer;
use rusqlite::{params, Connection, OpenFlags, OptionalExtension};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The database's file in a study's directory.
pub const FILE: &str = "study.db";

/// The layout this program reads and writes (`PRAGMA user_version`): the number of
/// [`MIGRATIONS`].
const SCHEMA_VERSION: i64 = MIGRATIONS.len() as i64;

/// The schema, one step per layout version: a new study runs them all; a study of an older
/// layout is brought up to date when a server opens it to write. A study of a newer layout
/// than this program knows is refused.
const MIGRATIONS: [&str; 2] = [SCHEMA_1, SCHEMA_2];

const SCHEMA_1: &str = "
CREATE TABLE settings (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE participants (
    id INTEGER PRIMARY KEY,
    label TEXT NOT NULL UNIQUE,
    token TEXT NOT NULL UNIQUE,
    began_at TEXT
);
CREATE TABLE sessions (
    id INTEGER PRIMARY KEY,
    participant INTEGER NOT NULL REFERENCES participants(id),
    position INTEGER NOT NULL,
    method TEXT NOT NULL,
    seed INTEGER NOT NULL,
    run_dir TEXT NOT NULL,
    started_at TEXT,
    finished_at TEXT,
    UNIQUE (participant, position)
);
CREATE TABLE queries (
    id INTEGER PRIMARY KEY,
    session INTEGER NOT NULL REFERENCES sessions(id),
    query_id INTEGER NOT NULL,
    state TEXT NOT NULL,
    proposal TEXT NOT NULL,
    ready_at TEXT NOT NULL
);
CREATE TABLE answers (
    id INTEGER PRIMARY KEY,
    session INTEGER NOT NULL REFERENCES sessions(id),
    entry INTEGER NOT NULL,
    kind TEXT NOT NULL CHECK (kind IN ('answer', 'undo')),
    query_id INTEGER NOT NULL,
    answer TEXT CHECK (answer IN ('accept', 'reject', 'skip')),
    state TEXT,
    proposal TEXT,
    ready_at TEXT,
    shown_at TEXT,
    at TEXT NOT NULL,
    annotator TEXT NOT NULL,
    UNIQUE (session, entry)
);
CREATE TABLE events (
    id INTEGER PRIMARY KEY,
    at TEXT NOT NULL,
    participant INTEGER REFERENCES participants(id),
    session INTEGER REFERENCES sessions(id),
    kind TEXT NOT NULL,
    detail TEXT
);
";

/// Recruitment, consent and catch queries.
const SCHEMA_2: &str = "
ALTER TABLE participants ADD COLUMN external_id TEXT;
ALTER TABLE participants ADD COLUMN platform TEXT;
ALTER TABLE participants ADD COLUMN platform_study TEXT;
ALTER TABLE participants ADD COLUMN platform_session TEXT;
ALTER TABLE participants ADD COLUMN joined_at TEXT;
ALTER TABLE participants ADD COLUMN consent TEXT CHECK (consent IN ('agree', 'decline'));
ALTER TABLE participants ADD COLUMN consent_version TEXT;
ALTER TABLE participants ADD COLUMN consent_at TEXT;
ALTER TABLE participants ADD COLUMN opened_at TEXT;
CREATE UNIQUE INDEX participants_external_id ON participants (external_id);
CREATE TABLE catches (
    id INTEGER PRIMARY KEY,
    session INTEGER NOT NULL REFERENCES sessions(id),
    slot INTEGER NOT NULL,
    item TEXT NOT NULL,
    state TEXT NOT NULL,
    expected TEXT NOT NULL CHECK (expected IN ('accept', 'reject')),
    answer TEXT NOT NULL CHECK (answer IN ('accept', 'reject', 'skip')),
    shown_at TEXT NOT NULL,
    at TEXT NOT NULL,
    undone_at TEXT
);
CREATE UNIQUE INDEX catches_in_effect ON catches (session, slot) WHERE undone_at IS NULL;
";

/// What a study was created with; stored once, read by every command after.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// The version of `gem` that created the study.
    pub program_version: String,
    /// When (RFC 3339 UTC).
    pub created_at: String,
    /// Every session's run: the task and the tuning; each session sets the method, the seed,
    /// the budget and the run directories' root (the study's `runs/`).
    pub run: RunSpec,
    /// The methods, in the order `--methods` gave them.
    pub methods: Vec<String>,
    /// Queries per session.
    pub queries: usize,
    /// The first session's seed: session `k` of the study (counted from 0, participant by
    /// participant, in each one's order) has seed `seed + k`.
    pub seed: u64,
    /// The task as its file reads (`task.toml`), to check at every start that it is the same.
    pub task_toml: String,
    /// The intro shown before the first query (Markdown).
    pub intro: String,
    /// The admin page's token (`/admin/<token>/`).
    pub admin_token: String,
    /// Recruitment, consent, completion and quality control (a study made before they existed
    /// has the defaults: no join URL, no catch queries).
    #[serde(default)]
    pub protocol: Protocol,
}

/// How a study meets its participants: how they join, what they consent to, where they go
/// when done, and how their answers are checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Protocol {
    /// The join URL's secret (`/join/<token>`); empty: no join URL.
    pub join_token: String,
    /// The consent form (Markdown), shown after the intro with Agree and Decline.
    pub consent: String,
    /// The consent form's version, stored with every participant's choice.
    pub consent_version: String,
    /// The completion codes.
    pub codes: CompletionCodes,
    /// Where a participant is sent at the end (`{code}` replaced by their code), if anywhere.
    pub completion_url: Option<String>,
    /// The share of the queries shown that are catch queries, in [0, 1).
    pub catch_rate: f64,
    /// An answer given sooner than this many seconds after its query was shown is flagged.
    pub min_answer_s: f64,
    /// The time a participant has from consenting to the last answer, in minutes.
    pub time_limit_min: Option<f64>,
    /// How long the study takes, in minutes, as the intro announces it.
    pub duration_min: f64,
}

impl Default for Protocol {
    fn default() -> Self {
        Protocol {
            join_token: String::new(),
            consent: String::new(),
            consent_version: String::new(),
            codes: CompletionCodes::default(),
            completion_url: None,
            catch_rate: 0.0,
            min_answer_s: 0.0,
            time_limit_min: None,
            duration_min: 0.0,
        }
    }
}

/// The codes a participant is shown (and redirected with) at the end, one per way of ending.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CompletionCodes {
    /// Every session done.
    pub completed: String,
    /// Consent declined.
    pub declined: String,
    /// The server could not go on with them (their learner failed).
    pub failed: String,
    /// The time limit passed before the last answer.
    pub timed_out: String,
}

impl CompletionCodes {
    /// The code of an ending, by its name (`completed`, `declined`, `failed`, `timed_out`).
    pub fn get_mut(&mut self, kind: &str) -> Option<&mut String> {
        match kind {
            "completed" => Some(&mut self.completed),
            "declined" => Some(&mut self.declined),
            "failed" => Some(&mut self.failed),
            "timed_out" => Some(&mut self.timed_out),
            _ => None,
        }
    }
}

/// Who a recruiting platform says a participant is, from the join URL's parameters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExternalId {
    /// The person's ID on the platform (`PROLIFIC_PID`, `workerId`, `participant`).
    pub id: String,
    /// `prolific`, `mturk` or `url`.
    pub platform: &'static str,
    /// The platform's study (`STUDY_ID`, `hitId`).
    pub study: Option<String>,
    /// The platform's attempt (`SESSION_ID`, `assignmentId`).
    pub session: Option<String>,
}

/// What a join came to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Joined {
    /// A person seen before: their own link's token again.
    Returning(String),
    /// A new person: the token of the free link they now hold.
    New(String),
    /// No link is free.
    Full,
}

/// A participant's answer to the consent form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Consent {
    /// They agreed.
    Agree,
    /// They declined.
    Decline,
}

impl Consent {
    fn name(self) -> &'static str {
        match self {
            Consent::Agree => "agree",
            Consent::Decline => "decline",
        }
    }

    fn parse(name: &str) -> Option<Consent> {
        match name {
            "agree" => Some(Consent::Agree),
            "decline" => Some(Consent::Decline),
            _ => None,
        }
    }
}

/// A catch query's answer, as stored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CatchAnswer {
    /// The session's row id.
    pub session: i64,
    /// Its place among the queries the session shows, from 0.
    pub slot: usize,
    /// Which state of the catch pool it showed (`test layout 2`, `demonstration end`, …).
    pub item: String,
    /// The state, as JSON.
    pub state: serde_json::Value,
    /// What the task's goal says of the state.
    pub expected: Answer,
    /// The participant's answer.
    pub answer: Answer,
    /// When it was shown (RFC 3339 UTC).
    pub shown_at: String,
    /// When it was answered.
    pub answered_at: String,
}

/// A participant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Participant {
    /// The row id.
    pub id: i64,
    /// `p01`, `p02`, …: the name their answers are recorded under.
    pub label: String,
    /// Their link's secret: the link is `/p/<token>/`.
    pub token: String,
    /// When they began (agreed to the consent form); `None` before.
    pub began_at: Option<String>,
    /// Their ID on the recruiting platform they joined from, if they joined.
    pub external_id: Option<String>,
    /// That platform (`prolific`, `mturk`, `url`).
    pub platform: Option<String>,
    /// The platform's study and attempt IDs, as the join URL gave them.
    pub platform_study: Option<String>,
    /// The platform's attempt (Prolific's `SESSION_ID`, MTurk's `assignmentId`).
    pub platform_session: Option<String>,
    /// When they joined through the join URL.
    pub joined_at: Option<String>,
    /// When their link was first opened.
    pub opened_at: Option<String>,
    /// Their answer to the consent form, the form's version and when.
    pub consent: Option<(Consent, String, String)>,
}

/// A session: one participant with one method.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Session {
    /// The row id.
    pub id: i64,
    /// The participant's row id.
    pub participant: i64,
    /// Its place in the participant's order, from 0.
    pub position: usize,
    /// The method.
    pub method: String,
    /// The run seed.
    pub seed: u64,
    /// The run directory, relative to the study's directory.
    pub run_dir: PathBuf,
    /// When its learner first started (RFC 3339 UTC).
    pub started_at: Option<String>,
    /// When its last answer's effect and the final goal were saved.
    pub finished_at: Option<String>,
}

/// A participant and their sessions, as `create` writes them.
pub struct NewParticipant {
    /// Their label.
    pub label: String,
    /// Their link's token.
    pub token: String,
    /// Their sessions in order: (method, seed, run directory relative to the study's).
    pub sessions: Vec<(String, u64, PathBuf)>,
}

/// One row of `answers`, with its session's place in the study, for status and report.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredEntry {
    /// The session's row id.
    pub session: i64,
    /// Its number in the session's log, from 0.
    pub entry: usize,
    /// The entry.
    pub value: Entry,
}

/// An open study database.
pub struct Db {
    conn: Connection,
    path: PathBuf,
}

impl Db {
    /// Creates `study.db` in `dir` with `settings` and `participants`, all in one transaction:
    /// the study exists whole or not at all. Refused if `dir` holds one already.
    pub fn create(dir: &Path, settings: &Settings, participants: &[NewParticipant]) -> Result<Db> {
        let path = dir.join(FILE);
        if path.exists() {
            return Err(crate::error::bad_input(format!(
                "{} holds a study already: choose another --out",
                dir.display()
            )));
        }
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let created = Db::connect(&path, OpenFlags::default())
            .and_then(|mut db| db.fill(settings, participants).map(|()| db));
        if created.is_err() {
            // Nothing half-made stays behind to refuse the next attempt.
            for suffix in ["", "-wal", "-shm"] {
                let _ = std::fs::remove_file(dir.join(format!("{FILE}{suffix}")));
            }
        }
        created
    }

    /// Writes the schema, `settings` and `participants` into a new database, in one
    /// transaction.
    fn fill(&mut self, settings: &Settings, participants: &[NewParticipant]) -> Result<()> {
        let tx = self.conn.transaction()?;
        for step in MIGRATIONS {
            tx.execute_batch(step)?;
        }
        tx.pragma_update(None, "user_version", SCHEMA_VERSION)?;
        tx.execute(
            "INSERT INTO settings (key, value) VALUES ('study', ?1)",
            [serde_json::to_string(settings)?],
        )?;
        for p in participants {
            tx.execute(
                "INSERT INTO participants (label, token) VALUES (?1, ?2)",
                params![p.label, p.token],
            )?;
            let id = tx.last_insert_rowid();
            for (position, (method, seed, run_dir)) in p.sessions.iter().enumerate() {
                tx.execute(
                    "INSERT INTO sessions (participant, position, method, seed, run_dir) \
                     VALUES (?1, ?2, ?3, ?4, ?5)",
                    params![
                        id,
                        position as i64,
                        method,
                        *seed as i64,
                        run_dir.to_string_lossy()
                    ],
                )?;
            }
        }
        tx.commit()?;
        Ok(())
    }

    /// Opens the study in `dir` to read and write.
    pub fn open(dir: &Path) -> Result<Db> {
        Db::open_with(dir, OpenFlags::SQLITE_OPEN_READ_WRITE)
    }

    /// Opens the study in `dir` to read only (`status`, `report`): a running server may go on
    /// writing meanwhile.
    pub fn open_read_only(dir: &Path) -> Result<Db> {
        Db::open_with(dir, OpenFlags::SQLITE_OPEN_READ_ONLY)
    }

    fn open_with(dir: &Path, flags: OpenFlags) -> Result<Db> {
        let path = dir.join(FILE);
        if !path.is_file() {
            return Err(crate::error::bad_input(format!(
                "{} is not a study: it has no {FILE} (make one with `gem study create`)",
                dir.display()
            )));
        }
        let db = Db::connect(&path, flags | OpenFlags::SQLITE_OPEN_NO_MUTEX)?;
        let version = db.layout()?;
        if version > SCHEMA_VERSION {
            bail!(
                "{}: a study database of layout {version}, newer than this gem's \
                 ({SCHEMA_VERSION}): use the gem that created it, or a newer one",
                path.display()
            );
        }
        if version < SCHEMA_VERSION {
            if flags.contains(OpenFlags::SQLITE_OPEN_READ_ONLY) {
                bail!(
                    "{}: a study database of layout {version}, older than this gem's \
                     ({SCHEMA_VERSION}): `gem study serve` updates it (or read it with the gem \
                     that created it)",
                    path.display()
                );
            }
            drop(db);
            Db::connect(&path, OpenFlags::SQLITE_OPEN_READ_WRITE)?.migrate(version)?;
            return Db::connect(&path, flags | OpenFlags::SQLITE_OPEN_NO_MUTEX);
        }
        Ok(db)
    }

    fn layout(&self) -> Result<i64> {
        Ok(self
            .conn
            .pragma_query_value(None, "user_version", |row| row.get(0))?)
    }

    /// Brings a study of layout `from` up to this program's, in one transaction.
    fn migrate(&mut self, from: i64) -> Result<()> {
        let tx = self.conn.transaction()?;
        for step in MIGRATIONS.iter().skip(from.max(0) as usize) {
            tx.execute_batch(step).with_context(|| {
                format!(
                    "cannot update {} to layout {SCHEMA_VERSION}",
                    self.path.display()
                )
            })?;
        }
        tx.pragma_update(None, "user_version", SCHEMA_VERSION)?;
        tx.commit()?;
        Ok(())
    }

    fn connect(path: &Path, flags: OpenFlags) -> Result<Db> {
        let conn = Connection::open_with_flags(path, flags)
            .with_context(|| format!("cannot open {}", path.display()))?;
        // A writer waits for another (a `status` reading, the other server refused by its lock)
        // rather than failing at once.
        conn.busy_timeout(std::time::Duration::from_secs(10))?;
        if !flags.contains(OpenFlags::SQLITE_OPEN_READ_ONLY) {
            conn.pragma_update(None, "journal_mode", "WAL")?;
            conn.pragma_update(None, "synchronous", "FULL")?;
        }
        conn.pragma_update(None, "foreign_keys", true)?;
        Ok(Db {
            conn,
            path: path.to_path_buf(),
        })
    }

    /// The database's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The study's settings.
    pub fn settings(&self) -> Result<Settings> {
        let text: String = self
            .conn
            .query_row("SELECT value FROM settings WHERE key = 'study'", [], |r| {
                r.get(0)
            })
            .context("the study has no settings")?;
        serde_json::from_str(&text).context("the study's settings are damaged")
    }

    /// Every participant, in order.
    pub fn participants(&self) -> Result<Vec<Participant>> {
        let mut statement = self.conn.prepare(
            "SELECT id, label, token, began_at, external_id, platform, platform_study, \
             platform_session, joined_at, consent, consent_version, consent_at, opened_at \
             FROM participants ORDER BY id",
        )?;
        let rows = statement.query_map([], |r| {
            let consent: Option<String> = r.get(9)?;
            Ok(Participant {
                id: r.get(0)?,
                label: r.get(1)?,
                token: r.get(2)?,
                began_at: r.get(3)?,
                external_id: r.get(4)?,
                platform: r.get(5)?,
                platform_study: r.get(6)?,
                platform_session: r.get(7)?,
                joined_at: r.get(8)?,
                opened_at: r.get(12)?,
                consent: consent.as_deref().and_then(Consent::parse).map(|c| {
                    (
                        c,
                        r.get::<_, Option<String>>(10)
                            .ok()
                            .flatten()
                            .unwrap_or_default(),
                        r.get::<_, Option<String>>(11)
                            .ok()
                            .flatten()
                            .unwrap_or_default(),
                    )
                }),
            })
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// Every session, participant by participant, each in their order.
    pub fn sessions(&self) -> Result<Vec<Session>> {
        let mut statement = self.conn.prepare(
            "SELECT id, participant, position, method, seed, run_dir, started_at, finished_at \
             FROM sessions ORDER BY participant, position",
        )?;
        let rows = statement.query_map([], |r| {
            Ok(Session {
                id: r.get(0)?,
                participant: r.get(1)?,
                position: r.get::<_, i64>(2)? as usize,
                method: r.get(3)?,
                seed: r.get::<_, i64>(4)? as u64,
                run_dir: PathBuf::from(r.get::<_, String>(5)?),
                started_at: r.get(6)?,
                finished_at: r.get(7)?,
            })
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// The answer log of session `session`, in order.
    pub fn entries(&self, session: i64) -> Result<Vec<Entry>> {
        Ok(self
            .all_entries(Some(session))?
            .into_iter()
            .map(|e| e.value)
            .collect())
    }

    /// Every session's answer log (or one session's), session by session, each in order.
    pub fn all_entries(&self, session: Option<i64>) -> Result<Vec<StoredEntry>> {
        let mut statement = self.conn.prepare(
            "SELECT session, entry, kind, query_id, answer, state, proposal, ready_at, shown_at, \
             at, annotator FROM answers WHERE ?1 IS NULL OR session = ?1 ORDER BY session, entry",
        )?;
        let rows = statement.query_map([session], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, i64>(1)?,
                r.get::<_, String>(2)?,
                r.get::<_, i64>(3)?,
                r.get::<_, Option<String>>(4)?,
                r.get::<_, Option<String>>(5)?,
                r.get::<_, Option<String>>(6)?,
                r.get::<_, Option<String>>(7)?,
                r.get::<_, Option<String>>(8)?,
                r.get::<_, String>(9)?,
                r.get::<_, String>(10)?,
            ))
        })?;
        let mut out = Vec::new();
        for row in rows {
            let (session, entry, kind, query_id, answer, state, proposal, ready, shown, at, who) =
                row?;
            let damaged = || {
                format!(
                    "{}: answer entry {entry} of session {session} is damaged",
                    self.path.display()
                )
            };
            let query_id = query_id as usize;
            let value = if kind == "undo" {
                Entry::Undo(UndoRecord {
                    undo: query_id,
                    undone_at: at,
                    annotator: who,
                })
            } else {
                let json = |text: Option<String>| -> Result<serde_json::Value> {
                    serde_json::from_str(text.as_deref().unwrap_or("null")).with_context(damaged)
                };
                Entry::Answer(AnswerRecord {
                    query_id,
                    iteration: query_id,
                    state: json(state)?,
                    proposal: json(proposal)?,
                    ready_at: ready,
                    shown_at: shown.with_context(damaged)?,
                    answered_at: at,
                    answer: parse_answer(answer.as_deref()).with_context(damaged)?,
                    annotator: who,
                })
            };
            out.push(StoredEntry {
                session,
                entry: entry as usize,
                value,
            });
        }
        Ok(out)
    }

    /// Stores `entry` as number `number` of session `session`'s log, committed when this
    /// returns. A second entry of the same number is refused by the database itself.
    pub fn append_entry(&self, session: i64, number: usize, entry: &Entry) -> Result<()> {
        let number = number as i64;
        match entry {
            Entry::Answer(a) => self.conn.execute(
                "INSERT INTO answers (session, entry, kind, query_id, answer, state, proposal, \
                 ready_at, shown_at, at, annotator) \
                 VALUES (?1, ?2, 'answer', ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
                params![
                    session,
                    number,
                    a.query_id as i64,
                    a.answer.name(),
                    a.state.to_string(),
                    a.proposal.to_string(),
                    a.ready_at,
                    a.shown_at,
                    a.answered_at,
                    a.annotator
                ],
            ),
            Entry::Undo(u) => self.conn.execute(
                "INSERT INTO answers (session, entry, kind, query_id, at, annotator) \
                 VALUES (?1, ?2, 'undo', ?3, ?4, ?5)",
                params![session, number, u.undo as i64, u.undone_at, u.annotator],
            ),
        }
        .with_context(|| format!("cannot store answer entry {number} of session {session}"))?;
        Ok(())
    }

    /// Records that query `query_id` of `session` was shown.
    pub fn record_query(
        &self,
        session: i64,
        query_id: usize,
        state: &serde_json::Value,
        proposal: &serde_json::Value,
        ready_at: &str,
    ) -> Result<()> {
        self.conn.execute(
            "INSERT INTO queries (session, query_id, state, proposal, ready_at) \
             VALUES (?1, ?2, ?3, ?4, ?5)",
            params![
                session,
                query_id as i64,
                state.to_string(),
                proposal.to_string(),
                ready_at
            ],
        )?;
        Ok(())
    }

    /// Queries shown per session (a query asked again after an undo or a restart counts again).
    pub fn queries_shown(&self) -> Result<Vec<(i64, usize)>> {
        let mut statement = self
            .conn
            .prepare("SELECT session, COUNT(*) FROM queries GROUP BY session ORDER BY session")?;
        let rows = statement.query_map([], |r| Ok((r.get(0)?, r.get::<_, i64>(1)? as usize)))?;
        Ok(rows.collect::<Result<_, _>>()?)
    }

    /// Records `participant`'s answer to version `version` of the consent form, the first
    /// time only (agreeing is beginning): whether this was the first time. The answer stored
    /// stays what it was.
    pub fn consent(
        &self,
        participant: i64,
        consent: Consent,
        version: &str,
        at: &str,
    ) -> Result<bool> {
        let began = (consent == Consent::Agree).then_some(at);
        let changed = self.conn.execute(
            "UPDATE participants SET consent = ?2, consent_version = ?3, consent_at = ?4, \
             began_at = ?5 WHERE id = ?1 AND consent IS NULL AND began_at IS NULL",
            params![participant, consent.name(), version, at, began],
        )?;
        Ok(changed == 1)
    }

    /// Records that `participant`'s link was opened (the first time only): the join URL never
    /// hands it to anyone after that.
    pub fn open_link(&self, participant: i64, at: &str) -> Result<()> {
        self.conn.execute(
            "UPDATE participants SET opened_at = ?2 WHERE id = ?1 AND opened_at IS NULL",
            params![participant, at],
        )?;
        Ok(())
    }

    /// Takes back the catch answer at `slot` of `session` (it stays stored, marked taken back
    /// at `at`), committed when this returns.
    pub fn undo_catch(&self, session: i64, slot: usize, at: &str) -> Result<()> {
        let changed = self.conn.execute(
            "UPDATE catches SET undone_at = ?3 WHERE session = ?1 AND slot = ?2 \
             AND undone_at IS NULL",
            params![session, slot as i64, at],
        )?;
        if changed != 1 {
            bail!("session {session} has no catch answer {slot} in effect to take back");
        }
        Ok(())
    }

    /// A person arriving through the join URL: their own link if their ID has one, else the
    /// first link nobody holds, opened or used yet, now theirs; in one transaction, so that two people
    /// never get the same link and one person never gets two.
    pub fn join(&mut self, person: &ExternalId, at: &str) -> Result<Joined> {
        let tx = self.conn.transaction()?;
        let held: Option<String> = tx
            .query_row(
                "SELECT token FROM participants WHERE external_id = ?1",
                [&person.id],
                |r| r.get(0),
            )
            .optional()?;
        if let Some(token) = held {
            return Ok(Joined::Returning(token));
        }
        let free: Option<(i64, String)> = tx
            .query_row(
                "SELECT id, token FROM participants WHERE external_id IS NULL \
                 AND opened_at IS NULL AND began_at IS NULL AND consent IS NULL \
                 ORDER BY id LIMIT 1",
                [],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?;
        let Some((id, token)) = free else {
            return Ok(Joined::Full);
        };
        tx.execute(
            "UPDATE participants SET external_id = ?2, platform = ?3, platform_study = ?4, \
             platform_session = ?5, joined_at = ?6 WHERE id = ?1",
            params![
                id,
                person.id,
                person.platform,
                person.study,
                person.session,
                at
            ],
        )?;
        tx.execute(
            "INSERT INTO events (at, participant, kind, detail) VALUES (?1, ?2, 'joined', ?3)",
            params![at, id, format!("{} {}", person.platform, person.id)],
        )?;
        tx.commit()?;
        Ok(Joined::New(token))
    }

    /// Stores a catch query's answer, committed when this returns (once per slot while it is
    /// in effect: a second is refused by the database).
    pub fn store_catch(&self, answer: &CatchAnswer) -> Result<()> {
        self.conn
            .execute(
                "INSERT INTO catches (session, slot, item, state, expected, answer, shown_at, at) \
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
                params![
                    answer.session,
                    answer.slot as i64,
                    answer.item,
                    answer.state.to_string(),
                    answer.expected.name(),
                    answer.answer.name(),
                    answer.shown_at,
                    answer.answered_at
                ],
            )
            .with_context(|| {
                format!(
                    "cannot store the catch answer {} of session {}",
                    answer.slot, answer.session
                )
            })?;
        Ok(())
    }

    /// Every catch answer in effect (not taken back), or one session's, session by session,
    /// each in order.
    pub fn catches(&self, session: Option<i64>) -> Result<Vec<CatchAnswer>> {
        let mut statement = self.conn.prepare(
            "SELECT session, slot, item, state, expected, answer, shown_at, at FROM catches \
             WHERE (?1 IS NULL OR session = ?1) AND undone_at IS NULL ORDER BY session, slot",
        )?;
        let rows = statement.query_map([session], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, i64>(1)?,
                r.get::<_, String>(2)?,
                r.get::<_, String>(3)?,
                r.get::<_, String>(4)?,
                r.get::<_, String>(5)?,
                r.get::<_, String>(6)?,
                r.get::<_, String>(7)?,
            ))
        })?;
        let mut out = Vec::new();
        for row in rows {
            let (session, slot, item, state, expected, answer, shown_at, answered_at) = row?;
            let damaged = || {
                format!(
                    "{}: catch answer {slot} of session {session} is damaged",
                    self.path.display()
                )
            };
            out.push(CatchAnswer {
                session,
                slot: slot as usize,
                item,
                state: serde_json::from_str(&state).with_context(damaged)?,
                expected: parse_answer(Some(&expected)).with_context(damaged)?,
                answer: parse_answer(Some(&answer)).with_context(damaged)?,
                shown_at,
                answered_at,
            });
        }
        Ok(out)
    }

    /// Records that `session`'s learner started (the first time only).
    pub fn start_session(&self, session: i64, at: &str) -> Result<()> {
        self.conn.execute(
            "UPDATE sessions SET started_at = ?2 WHERE id = ?1 AND started_at IS NULL",
            params![session, at],
        )?;
        Ok(())
    }

    /// Records that `session` is over.
    pub fn finish_session(&self, session: i64, at: &str) -> Result<()> {
        self.conn.execute(
            "UPDATE sessions SET finished_at = ?2 WHERE id = ?1 AND finished_at IS NULL",
            params![session, at],
        )?;
        Ok(())
    }

    /// Records an event.
    pub fn event(
        &self,
        at: &str,
        participant: Option<i64>,
        session: Option<i64>,
        kind: &str,
        detail: &str,
    ) -> Result<()> {
        self.conn.execute(
            "INSERT INTO events (at, participant, session, kind, detail) \
             VALUES (?1, ?2, ?3, ?4, ?5)",
            params![at, participant, session, kind, detail],
        )?;
        Ok(())
    }

    /// The latest event of `kind` for `session`, if any: (when, detail).
    pub fn last_event(&self, session: i64, kind: &str) -> Result<Option<(String, String)>> {
        Ok(self
            .conn
            .query_row(
                "SELECT at, COALESCE(detail, '') FROM events WHERE session = ?1 AND kind = ?2 \
                 ORDER BY id DESC LIMIT 1",
                params![session, kind],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?)
    }

    // Read-only queries of the status and the report.

    /// The latest event of `kind` about `participant` (of theirs or of one of their
    /// sessions), if any: (when, detail).
    pub fn last_participant_event(
        &self,
        participant: i64,
        kind: &str,
    ) -> Result<Option<(String, String)>> {
        Ok(self
            .conn
            .query_row(
                "SELECT at, COALESCE(detail, '') FROM events WHERE participant = ?1 \
                 AND kind = ?2 ORDER BY id DESC LIMIT 1",
                params![participant, kind],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()?)
    }
}

fn parse_answer(name: Option<&str>) -> Result<Answer> {
    match name {
        Some("accept") => Ok(Answer::Accept),
        Some("reject") => Ok(Answer::Reject),
        Some("skip") => Ok(Answer::Skip),
        other => bail!("not an answer: {other:?}"),
    }
}
