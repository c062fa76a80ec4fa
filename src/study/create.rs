//! `gem study create`: a study's database, with a personal link per participant, every
//! participant's sessions in a balanced order, and each session's seed.

use super::db::{Db, NewParticipant, Settings};
use super::order;
use crate::error::bad_input;
use crate::serve::clock::rfc3339;
use anyhow::Result;
use gem_driver::{resolve, MethodName, RunSpec};
use rand::rngs::OsRng;
use rand::RngCore;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::SystemTime;
use watchmove::Task;

/// The intro shown when `--intro` names no file.
pub const DEFAULT_INTRO: &str = include_str!("intro.md");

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
    /// The study's directory.
    pub out: PathBuf,
}

/// An unguessable token: 128 bits from the operating system, as 32 hexadecimal digits.
pub fn token() -> String {
    let mut bytes = [0u8; 16];
    OsRng.fill_bytes(&mut bytes);
    bytes.iter().map(|b| format!("{b:02x}")).collect()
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
        out,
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
    };
    let db = Db::create(&out, &settings, &rows)?;
    listing(&out, &db)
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
        "database": db.path(),
        "task": settings.run.task.clone().or_else(|| settings.run.task_file.as_ref().map(|f| f.display().to_string())),
        "methods": settings.methods,
        "queries": settings.queries,
        "seed": settings.seed,
        "balanced_round": order::round(settings.methods.len()),
        "admin": format!("/admin/{}/", settings.admin_token),
        "participants": participants,
    }))
}
