//! `gem study create`: a study's database, with a personal link per participant, every
//! participant's sessions in a balanced order, and each session's seed.

use super::db::{self, CompletionCodes, Db, NewParticipant, Protocol, Settings};
use super::order;
use super::store::{self, Location};
use crate::error::bad_input;
use crate::serve::clock::rfc3339;
use anyhow::{Context, Result};
use gem_driver::{resolve, MethodName, RunSpec};
use rand::rngs::OsRng;
use rand::RngCore;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::SystemTime;
use watchmove::Task;

/// The intro shown when `--intro` names no file.
pub const DEFAULT_INTRO: &str = include_str!("intro.md");

/// The consent form shown when `--consent` names no file.
pub const DEFAULT_CONSENT: &str = include_str!("consent.md");

/// The ways a participant's study ends, each with its completion code.
pub const ENDINGS: [&str; 4] = ["completed", "declined", "failed", "timed_out"];

/// Seconds a person takes per query, for the expected duration `create` announces when not
/// told: a measured pace of the developers' own walks (2–5 s) with room for thought.
const SECONDS_PER_QUERY: f64 = 8.0;

/// The study's run directories, under its directory.
pub const RUNS: &str = "runs";

/// The most participants a study takes (each is a row and a link; more is a typo).
pub const MAX_PARTICIPANTS: usize = 10_000;

/// What `gem study create` was asked for.
pub struct Plan {
    /// Every session's run: the task and the tuning (method, seed, budget and runs dir are
    /// set per session).
    pub run: RunSpec,
    /// The methods every participant does once each.
    pub methods: Vec<MethodName>,
    /// Queries per session.
    pub queries: usize,
    /// How many participants.
    pub participants: usize,
    /// The first session's seed.
    pub seed: u64,
    /// The intro, Markdown.
    pub intro: String,
    /// Recruitment, consent, completion and quality control, as asked for; `join_token` and
    /// codes not given are made here, and a zero `duration_min` is estimated.
    pub protocol: Protocol,
    /// Completion codes asked for (`KIND=CODE`); the others are drawn at random.
    pub codes: Vec<(String, String)>,
    /// The study's directory.
    pub out: PathBuf,
    /// A PostgreSQL database to keep the study in (`postgres://…`), rather than `study.db` in
    /// its directory.
    pub database: Option<String>,
    /// The study's name in that database (default: its directory's name).
    pub name: Option<String>,
}

/// An unguessable token: 128 bits from the operating system, as 32 hexadecimal digits.
pub fn token() -> String {
    let mut bytes = [0u8; 16];
    OsRng.fill_bytes(&mut bytes);
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// A completion code: eight characters from the operating system's random source, capitals
/// and digits without the look-alikes 0, O, 1 and I (people type them into a platform).
fn completion_code() -> String {
    const ALPHABET: &[u8] = b"23456789ABCDEFGHJKLMNPQRSTUVWXYZ";
    let mut bytes = [0u8; 8];
    OsRng.fill_bytes(&mut bytes);
    bytes
        .iter()
        .map(|b| ALPHABET[usize::from(*b) % ALPHABET.len()] as char)
        .collect()
}

/// Checks a completion URL: `http://` or `https://`, a host, nothing that is not a URL.
pub fn check_completion_url(url: &str) -> Result<()> {
    let rest = url
        .strip_prefix("https://")
        .or_else(|| url.strip_prefix("http://"))
        .ok_or_else(|| {
            bad_input(format!(
                "--completion-url {url:?} is not an http(s) URL (for Prolific: \
                 https://app.prolific.com/submissions/complete?cc={{code}})"
            ))
        })?;
    let host = rest.split(['/', '?', '#']).next().unwrap_or("");
    if host.is_empty() || host.starts_with(':') {
        return Err(bad_input(format!("--completion-url {url:?} names no host")));
    }
    if url
        .chars()
        .any(|c| c.is_whitespace() || c.is_control() || matches!(c, '"' | '<' | '>' | '\\'))
    {
        return Err(bad_input(format!(
            "--completion-url {url:?} has a character a URL cannot hold (a space, a quote, \
             an angle bracket)"
        )));
    }
    Ok(())
}

/// Where a participant with `code` is sent: `url` with `{code}` replaced, or with `cc=CODE`
/// added to its query when it has no `{code}` (Prolific's parameter).
pub fn completion_redirect(url: &str, code: &str) -> String {
    if url.contains("{code}") {
        url.replace("{code}", code)
    } else {
        let joiner = if url.contains('?') { '&' } else { '?' };
        format!("{url}{joiner}cc={code}")
    }
}

/// The protocol as asked for, checked, with what was not given made: the join token, the
/// codes, the expected duration.
fn complete_protocol(
    mut protocol: Protocol,
    codes: &[(String, String)],
    sessions: usize,
    queries: usize,
) -> Result<Protocol> {
    let rate = protocol.catch_rate;
    if !(0.0..1.0).contains(&rate) {
        return Err(bad_input(format!(
            "--catch-rate must be at least 0 and below 1 (the share of queries that are \
             catch queries), not {rate}"
        )));
    }
    if !(protocol.min_answer_s.is_finite() && protocol.min_answer_s >= 0.0) {
        return Err(bad_input(
            "--min-answer-seconds must be a non-negative number",
        ));
    }
    if let Some(limit) = protocol.time_limit_min {
        if !(limit.is_finite() && limit > 0.0) {
            return Err(bad_input(
                "--time-limit must be a positive number of minutes",
            ));
        }
    }
    if !(protocol.duration_min.is_finite() && protocol.duration_min >= 0.0) {
        return Err(bad_input("--duration must be a positive number of minutes"));
    }
    if let Some(url) = &protocol.completion_url {
        check_completion_url(url)?;
    }
    if protocol.consent_version.trim().is_empty() {
        return Err(bad_input("--consent-version must not be empty"));
    }
    let mut made = CompletionCodes::default();
    for (kind, code) in codes {
        let Some(slot) = made.get_mut(kind) else {
            return Err(bad_input(format!(
                "--completion-code {kind}=…: the endings are {}",
                ENDINGS.join(", ")
            )));
        };
        if code.is_empty()
            || code.len() > 64
            || !code
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(bad_input(format!(
                "--completion-code {kind}={code:?}: a code is 1 to 64 letters, digits, - or _"
            )));
        }
        *slot = code.clone();
    }
    for kind in ENDINGS {
        let slot = made.get_mut(kind).expect("every ending has a code");
        if slot.is_empty() {
            *slot = completion_code();
        }
    }
    let all = [
        &made.completed,
        &made.declined,
        &made.failed,
        &made.timed_out,
    ];
    if (1..all.len()).any(|i| all[..i].contains(&all[i])) {
        return Err(bad_input(
            "two endings have the same completion code: each needs its own",
        ));
    }
    protocol.codes = made;
    protocol.join_token = token();
    if protocol.duration_min == 0.0 {
        let shown = queries as f64 / (1.0 - rate);
        let minutes = 1.0 + sessions as f64 * (1.0 + shown * SECONDS_PER_QUERY / 60.0);
        protocol.duration_min = minutes.ceil();
    }
    Ok(protocol)
}

/// The run of one session: `template` with the session's method, seed and budget, its run
/// directories under `dir/runs`.
pub fn session_spec(
    template: &RunSpec,
    dir: &Path,
    method: MethodName,
    seed: u64,
    queries: usize,
) -> RunSpec {
    RunSpec {
        method,
        seed,
        queries: Some(queries),
        runs_dir: dir.join(RUNS),
        ..template.clone()
    }
}

/// Creates the study; returns its participants and links as `--json` prints them.
pub fn create(plan: Plan) -> Result<Value> {
    let Plan {
        mut run,
        methods,
        queries,
        participants,
        seed,
        intro,
        protocol,
        codes,
        out,
        database,
        name,
    } = plan;
    if methods.is_empty() {
        return Err(bad_input("--methods names no method"));
    }
    for (k, method) in methods.iter().enumerate() {
        if !method.asks_queries() {
            return Err(bad_input(format!(
                "method `{method}` asks no query: a study compares methods that learn from answers"
            )));
        }
        if methods[..k].contains(method) {
            return Err(bad_input(format!("--methods names `{method}` twice")));
        }
    }
    if queries == 0 {
        return Err(bad_input("--queries must be at least 1"));
    }
    if participants == 0 || participants > MAX_PARTICIPANTS {
        return Err(bad_input(format!(
            "--participants must be between 1 and {MAX_PARTICIPANTS}"
        )));
    }
    let protocol = complete_protocol(protocol, &codes, methods.len(), queries)?;
    // A task file is read again at every start of the server: name it so that it is found
    // from any working directory (and the study checks it is unchanged).
    if let Some(file) = &run.task_file {
        run.task_file = Some(
            std::fs::canonicalize(file)
                .map_err(|e| bad_input(format!("cannot read {}: {e}", file.display())))?,
        );
    }
    let width = participants.to_string().len().max(2);
    let mut rows = Vec::with_capacity(participants);
    let mut task_toml = None;
    let mut session_number = 0u64;
    for i in 0..participants {
        let label = format!("p{:0width$}", i + 1);
        let mut sessions = Vec::new();
        for k in order::order_of(i, methods.len()) {
            let session_seed = seed
                .checked_add(session_number)
                .ok_or_else(|| bad_input("--seed is too large for this many sessions"))?;
            session_number += 1;
            let spec = session_spec(&run, &out, methods[k], session_seed, queries);
            let resolved = resolve(&spec)?.for_annotator(&label)?;
            if task_toml.is_none() {
                let task = Task::new(resolved.scenario.clone(), resolved.goal.clone());
                task_toml = Some(task.to_toml());
            }
            let relative = resolved
                .dir
                .path()
                .strip_prefix(&out)
                .map(Path::to_path_buf)
                .unwrap_or_else(|_| resolved.dir.path().to_path_buf());
            sessions.push((methods[k].name().to_string(), session_seed, relative));
        }
        rows.push(NewParticipant {
            label,
            token: token(),
            sessions,
        });
    }
    let settings = Settings {
        program_version: env!("CARGO_PKG_VERSION").to_string(),
        created_at: rfc3339(SystemTime::now()),
        run,
        methods: methods.iter().map(|m| m.name().to_string()).collect(),
        queries,
        seed,
        task_toml: task_toml.unwrap_or_default(),
        intro,
        admin_token: token(),
        protocol,
    };
    let location = match (&database, name) {
        (None, None) => db::location(&out, None)?,
        (None, Some(_)) => return Err(bad_input("--name names a study in a --database")),
        (Some(url), name) => {
            for file in [db::FILE, db::NAME_FILE] {
                if out.join(file).exists() {
                    return Err(bad_input(format!(
                        "{} holds a study already: choose another --out",
                        out.display()
                    )));
                }
            }
            let name = match name {
                Some(name) => name,
                None => out
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            };
            Location::Postgres {
                url: url.clone(),
                name: store::study_name(&name)?,
            }
        }
    };
    let db = Db::create(&location, &settings, &rows)?;
    if let Location::Postgres { name, .. } = &location {
        // Its directory names the study: `serve`, `status` and `report` find it from there.
        let file = out.join(db::NAME_FILE);
        std::fs::create_dir_all(&out)
            .with_context(|| format!("cannot create {}", out.display()))?;
        std::fs::write(&file, format!("{name}\n"))
            .with_context(|| format!("cannot write {}", file.display()))?;
    }
    listing(&out, &db)
}

/// The join URL's path, `/join/<token>`, if the study has one.
pub fn join_path(settings: &Settings) -> Option<String> {
    let token = &settings.protocol.join_token;
    (!token.is_empty()).then(|| format!("/join/{token}"))
}

/// The study in `dir` as `create --json` prints it: its settings, the admin page's path, and
/// every participant with their link and sessions.
pub fn listing(dir: &Path, db: &Db) -> Result<Value> {
    let settings = db.settings()?;
    let sessions = db.sessions()?;
    let participants: Vec<Value> = db
        .participants()?
        .into_iter()
        .map(|p| {
            let own: Vec<Value> = sessions
                .iter()
                .filter(|s| s.participant == p.id)
                .map(|s| {
                    json!({
                        "number": s.position + 1,
                        "method": s.method,
                        "seed": s.seed,
                        "run_dir": dir.join(&s.run_dir),
                    })
                })
                .collect();
            json!({
                "label": p.label,
                "token": p.token,
                "link": format!("/p/{}/", p.token),
                "sessions": own,
            })
        })
        .collect();
    Ok(json!({
        "study": dir,
        "database": db.location().to_string(),
        "task": settings.run.task.clone().or_else(|| settings.run.task_file.as_ref().map(|f| f.display().to_string())),
        "methods": settings.methods,
        "queries": settings.queries,
        "seed": settings.seed,
        "balanced_round": order::round(settings.methods.len()),
        "admin": format!("/admin/{}/", settings.admin_token),
        "join": join_path(&settings),
        "completion_codes": settings.protocol.codes,
        "completion_url": settings.protocol.completion_url,
        "catch_rate": settings.protocol.catch_rate,
        "time_limit_min": settings.protocol.time_limit_min,
        "duration_min": settings.protocol.duration_min,
        "participants": participants,
    }))
}
