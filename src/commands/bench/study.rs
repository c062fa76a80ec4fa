//! A study's server under load: `gem study create` and `gem study serve` of this very binary as
//! subprocesses, and scripted participants, one thread each, answering over plain HTTP as the
//! exact oracle after a human-like think time. Measures how long a participant waits from an
//! answer to the next query, what the server costs, and that every answer taken is stored.
//!
//! The study is built-in task 5 with methods `gem,request` and the default budgets, but
//! `--eval-layouts 0`: no extra evaluation of the learned goal in 20 random layouts at each
//! session's end, which keeps the driver's evaluation light (its evaluation in the task's test
//! layouts after every answer stays, as in any study). The server runs with its defaults (one
//! learner worker per core, rayon's default pool), as it would be deployed.

use super::http::{Client, Response};
use super::report::{progress, Report};
use super::runs::ScratchDir;
use super::timing::{median, percentile};
use super::workload::BENCH_SEED;
use anyhow::{anyhow, bail, ensure, Context, Result};
use gem_learn::seed::Seeds;
use rand::Rng;
use serde_json::Value;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering as AtomicOrdering};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use watchmove::demo::pose_from_slice;
use watchmove::{Goal, State};

/// The study's task: a built-in one, so that the scripted oracle can read its goal.
const TASK: &str = "task5";
/// The methods every participant does once each, in the study's balanced order.
const METHODS: &str = "gem,request";
/// How often a participant's page asks for its state (the real page polls about as often).
const POLL_EVERY: Duration = Duration::from_millis(20);
/// The shortest and the longest think time of a scripted participant, seconds.
const THINK_S: (f64, f64) = (1.0, 3.0);
/// How long a participant waits for the next query before the bench gives up (a learner
/// that failed leaves its page thinking forever).
const STALL_LIMIT: Duration = Duration::from_secs(900);
/// How long the server may take to print its address.
const STARTUP_LIMIT: Duration = Duration::from_secs(120);
/// Clock ticks per second of `/proc/<pid>/stat`'s times (`USER_HZ`, 100 on Linux).
const CLOCK_TICKS_PER_S: f64 = 100.0;

/// A participant of the study as `gem study create` lists them.
struct Link {
    label: String,
    /// Their link's path, `/p/<token>/`.
    link: String,
}

/// The study's size: the full bench, or `--quick`.
struct Load {
    participants: usize,
    queries: usize,
}

/// Runs the study bench and adds its figures to `report`.
pub(super) fn bench(quick: bool, report: &mut Report) -> Result<()> {
    let load = if quick {
        Load {
            participants: 4,
            queries: 5,
        }
    } else {
        Load {
            participants: 20,
            queries: 30,
        }
    };
    let goal = watchmove::task::load_builtin(TASK)
        .with_context(|| format!("built-in task `{TASK}`"))?
        .task
        .goal()
        .clone();
    let exe = std::env::current_exe().context("cannot find the gem binary")?;
    let scratch = ScratchDir::new()?;
    let dir = scratch.0.join("study");
    let links = create_study(&exe, &dir, &load, &[])?;
    progress(&format!(
        "  study of {} participants × {METHODS} ({} queries each) in {}",
        links.len(),
        load.queries,
        dir.display()
    ));

    // Declared after the scratch directory, so dropped (killed) before it is removed.
    let mut server = Server::start(&exe, &dir, &[], &scratch.0.join("serve.stderr"))?;
    let cpu_before = server.cpu_seconds()?;
    let learners_before = server.threads_cpu_seconds("learner-")?;
    let scorers_before = server.threads_cpu_seconds("scorer-")?;
    let started = Instant::now();
    let runs: Vec<Result<Participant>> = std::thread::scope(|scope| {
        let handles: Vec<_> = links
            .iter()
            .enumerate()
            .map(|(index, Link { label, link })| {
                let (goal, addrs) = (&goal, [server.addr]);
                scope.spawn(move || {
                    let script = Script {
                        servers: &addrs,
                        home: 0,
                        erring: false,
                        answered: None,
                    };
                    let run = participate(&script, link, index, goal)
                        .with_context(|| format!("participant {label}"));
                    if let Ok(run) = &run {
                        progress(&format!(
                            "  {label} finished: {} answers after {:.0} s",
                            run.answers_ok,
                            started.elapsed().as_secs_f64()
                        ));
                    }
                    run
                })
            })
            .collect();
        join_all(handles)
    });
    let wall_s = started.elapsed().as_secs_f64();
    let cpu_s = server.cpu_seconds()? - cpu_before;
    let learners_cpu_s = server
        .threads_cpu_seconds("learner-")?
        .zip(learners_before)
        .map(|(after, before)| after - before);
    let scorers_cpu_s = server
        .threads_cpu_seconds("scorer-")?
        .zip(scorers_before)
        .map(|(after, before)| after - before);
    let peak_rss_mb = server.peak_rss_mb();
    let runs = runs.into_iter().collect::<Result<Vec<_>>>()?;
    server.stop();

    let answers_ok: usize = runs.iter().map(|r| r.answers_ok).sum();
    let stored = answers_stored(&exe, &dir)?;
    if stored != answers_ok as u64 {
        bail!(
            "the server took {answers_ok} answers (200) but the study stores {stored}: answers \
             were lost or counted twice"
        );
    }
    let mut latencies: Vec<f64> = runs.iter().flat_map(|r| r.latencies.clone()).collect();
    let mut switches: Vec<f64> = runs.iter().flat_map(|r| r.switches.clone()).collect();
    let mut in_session: Vec<f64> = runs.iter().flat_map(|r| r.in_session.clone()).collect();
    let mut first: Vec<f64> = runs.iter().map(|r| r.first_query_s).collect();
    let cores = std::thread::available_parallelism().map_or(1, usize::from);

    report.add(
        "study_answer_to_query_median_s",
        median(&mut latencies),
        None,
        "study under load: from an answer to the next query on screen, median",
    );
    report.add(
        "study_answer_to_query_p95_s",
        percentile(&mut latencies, 0.95),
        None,
        "the same, 95th percentile",
    );
    report.add(
        "study_answer_to_query_max_s",
        percentile(&mut latencies, 1.0),
        None,
        "the same, the longest",
    );
    report.add(
        "study_in_session_p95_s",
        percentile(&mut in_session, 0.95),
        None,
        "the same within a session (the answers that end one left out), 95th percentile",
    );
    report.add(
        "study_session_switch_median_s",
        median(&mut switches),
        None,
        "a session's last answer to the next session's first query (or `finished`), median",
    );
    report.add(
        "study_first_query_max_s",
        percentile(&mut first, 1.0),
        None,
        "from consenting (everyone at once) to the first query, the longest wait",
    );
    report.add(
        "study_server_cpu_s",
        cpu_s,
        None,
        "the server's CPU time (user + system) while the participants ran",
    );
    if let Some(learners_cpu_s) = learners_cpu_s {
        report.add(
            "study_server_learners_cpu_s",
            learners_cpu_s,
            None,
            "of which its learner worker threads (the rest: HTTP, answers' commits, polls)",
        );
        report.add(
            "study_learner_cpu_per_answer_s",
            learners_cpu_s / answers_ok.max(1) as f64,
            None,
            "the learner workers' CPU time per answer (sessions' opening and end included)",
        );
    } else {
        let why = "the server has no thread named learner-<k>";
        report.skip("study_server_learners_cpu_s", why);
        report.skip("study_learner_cpu_per_answer_s", why);
    }
    match scorers_cpu_s {
        Some(scorers_cpu_s) => report.add(
            "study_server_scorers_cpu_s",
            scorers_cpu_s,
            None,
            "of which its scorers (answers' R_eval and sessions' summaries, at the lowest priority)",
        ),
        None => report.skip(
            "study_server_scorers_cpu_s",
            "the server has no thread named scorer-<k>",
        ),
    }
    report.add(
        "study_server_wall_s",
        wall_s,
        None,
        if quick {
            "wall time of the study (quick: 4 participants × 2 sessions × 5 queries)"
        } else {
            "wall time of the study (20 participants × 2 sessions × 30 queries)"
        },
    );
    report.add(
        "study_server_cpu_share",
        cpu_s / (wall_s * cores as f64),
        None,
        "the server's CPU time as a share of wall time × cores",
    );
    match peak_rss_mb {
        Some(mb) => report.add(
            "study_server_peak_rss_mb",
            mb,
            None,
            "the server's peak resident memory, MB",
        ),
        None => report.skip("study_server_peak_rss_mb", "no VmHWM in /proc/<pid>/status"),
    }
    report.add(
        "study_answers_sent",
        answers_ok as f64,
        None,
        "answers the server took (200)",
    );
    report.add(
        "study_answers_stored",
        stored as f64,
        None,
        "answers_stored of `gem study report`: equal to those sent",
    );
    drop(scratch);
    bench_shared(&exe, quick, &goal, report)
}

/// The participants, servers and share of the answers before one is killed, of the shared
/// study's run.
const SHARED_PARTICIPANTS: (usize, usize) = (50, 6);
const SHARED_SERVERS: usize = 2;
const KILL_AT: f64 = 0.5;

/// 50 scripted participants on two servers of one PostgreSQL study, one of them erring; the
/// first server is killed (SIGKILL) once half the answers are in, and its participants move
/// to the other. Counts, from the database, that every answer taken is stored once.
fn bench_shared(exe: &Path, quick: bool, goal: &Goal, report: &mut Report) -> Result<()> {
    const KEYS: [&str; 7] = [
        "participants",
        "servers",
        "answers_sent",
        "answers_stored",
        "duplicates",
        "p95_s",
        "killed",
    ];
    let (database, _throwaway) = match std::env::var("GEM_BENCH_DATABASE") {
        Ok(url) => (url, None),
        Err(_) => match ThrowawayPostgres::start()? {
            Some(pg) => (pg.url.clone(), Some(pg)),
            None => {
                for key in KEYS {
                    report.skip(
                        key,
                        "no PostgreSQL: set GEM_BENCH_DATABASE=postgres://… or install Debian's \
                         postgresql (pg_virtualenv)",
                    );
                }
                return Ok(());
            }
        },
    };
    let load = Load {
        participants: if quick {
            SHARED_PARTICIPANTS.1
        } else {
            SHARED_PARTICIPANTS.0
        },
        queries: if quick { 5 } else { 30 },
    };
    let scratch = ScratchDir::new()?;
    let dir = scratch.0.join("shared");
    let name = format!("bench_{}", std::process::id());
    let store = ["--database", database.as_str(), "--name", name.as_str()];
    let links = create_study(exe, &dir, &load, &store)?;
    progress(&format!(
        "  shared study: {} participants on {SHARED_SERVERS} servers, one PostgreSQL; the \
         first server killed after {:.0} % of the answers",
        links.len(),
        KILL_AT * 100.0
    ));
    let mut servers = (0..SHARED_SERVERS)
        .map(|k| {
            Server::start(
                exe,
                &dir,
                &store[..2],
                &scratch.0.join(format!("serve{k}.stderr")),
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let addrs: Vec<SocketAddr> = servers.iter().map(|s| s.addr).collect();
    let expected = links.len() * 2 * load.queries;
    let answered = AtomicUsize::new(0);
    let started = Instant::now();
    let mut killed = 0usize;
    let mut killed_at = None;
    let runs: Vec<Result<Participant>> = std::thread::scope(|scope| {
        let handles: Vec<_> = links
            .iter()
            .enumerate()
            .map(|(index, Link { label, link })| {
                let script = Script {
                    servers: &addrs,
                    home: index % SHARED_SERVERS,
                    erring: index == 0,
                    answered: Some(&answered),
                };
                scope.spawn(move || {
                    participate(&script, link, index, goal)
                        .with_context(|| format!("participant {label}"))
                })
            })
            .collect();
        // Halfway, the first server dies without a word.
        while !handles.iter().all(|h| h.is_finished()) {
            if killed == 0
                && answered.load(AtomicOrdering::SeqCst) as f64 >= KILL_AT * expected as f64
            {
                servers[0].stop();
                killed = 1;
                killed_at = Some(Instant::now());
                progress(&format!(
                    "  killed the first server (SIGKILL) after {} answers, {:.0} s in",
                    answered.load(AtomicOrdering::SeqCst),
                    started.elapsed().as_secs_f64()
                ));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        join_all(handles)
    });
    let wall_s = started.elapsed().as_secs_f64();
    for server in &mut servers {
        server.stop();
    }
    let runs = runs.into_iter().collect::<Result<Vec<_>>>()?;

    // What the database holds, against what the participants were told was taken.
    let location = crate::study::db::location(&dir, Some(&database))?;
    let db = crate::study::db::Db::open_read_only(&location)?;
    let sessions = db.sessions()?;
    let people = db.participants()?;
    let entries = db.all_entries(None)?;
    let mut stored: std::collections::BTreeMap<(String, u64, u64), usize> = Default::default();
    for entry in &entries {
        let session = sessions
            .iter()
            .find(|s| s.id == entry.session)
            .context("an answer of no session")?;
        let label = people
            .iter()
            .find(|p| p.id == session.participant)
            .map(|p| p.label.clone())
            .unwrap_or_default();
        if let crate::serve::answers::Entry::Answer(a) = &entry.value {
            *stored
                .entry((label, session.position as u64 + 1, a.query_id as u64))
                .or_default() += 1;
        }
    }
    let duplicates: usize = stored.values().map(|n| n - 1).sum();
    let mut lost = 0;
    for (run, Link { label, .. }) in runs.iter().zip(&links) {
        for (session, query) in &run.acknowledged {
            if !stored.contains_key(&(label.clone(), *session, *query)) {
                lost += 1;
            }
        }
    }
    let answers_sent: usize = runs.iter().map(|r| r.answers_ok).sum();
    let answers_stored = entries.len();
    let in_doubt: usize = runs.iter().map(|r| r.in_doubt).sum();
    let repeats: usize = runs.iter().map(|r| r.repeats).sum();
    drop(db);
    drop_study(&database, &name);
    if lost > 0 || duplicates > 0 {
        bail!(
            "the shared study lost {lost} answers it took and stored {duplicates} twice \
             ({answers_sent} taken, {answers_stored} stored)"
        );
    }
    let mut latencies: Vec<f64> = runs.iter().flat_map(|r| r.latencies.clone()).collect();
    let mut in_session: Vec<f64> = runs.iter().flat_map(|r| r.in_session.clone()).collect();
    report.add(
        "participants",
        links.len() as f64,
        None,
        "shared study: scripted participants (one erring)",
    );
    report.add(
        "servers",
        SHARED_SERVERS as f64,
        None,
        "shared study: servers on one PostgreSQL",
    );
    report.add(
        "killed",
        killed as f64,
        None,
        "shared study: servers killed (SIGKILL) halfway",
    );
    report.add(
        "answers_sent",
        answers_sent as f64,
        None,
        "shared study: answers the servers took (200)",
    );
    report.add(
        "answers_stored",
        answers_stored as f64,
        None,
        "shared study: answers in the database (each taken one among them; none lost)",
    );
    report.add(
        "duplicates",
        duplicates as f64,
        None,
        "shared study: answers stored twice (double clicks sent included)",
    );
    report.add(
        "answers_in_doubt",
        in_doubt as f64,
        None,
        "shared study: answers whose server died under them",
    );
    report.add(
        "double_clicks_sent",
        repeats as f64,
        None,
        "shared study: answers the erring participant sent twice",
    );
    report.add(
        "p95_s",
        percentile(&mut latencies, 0.95),
        Some(1.0),
        "shared study: from an answer to the next query on screen, 95th percentile",
    );
    report.add(
        "shared_in_session_p95_s",
        percentile(&mut in_session, 0.95),
        None,
        "the same within a session (the answers that end one left out)",
    );
    report.add(
        "shared_answer_to_query_max_s",
        percentile(&mut latencies, 1.0),
        None,
        "the same, the longest (the failover included)",
    );
    let mut median_all = latencies.clone();
    report.add(
        "shared_answer_to_query_median_s",
        median(&mut median_all),
        None,
        "the same, median",
    );
    if let Some(at) = killed_at {
        // Before the kill, and from the kill on (the takeover of its participants included).
        let (mut before, mut after): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
        for run in &runs {
            for (latency, sent) in run.latencies.iter().zip(&run.sent_at) {
                if *sent < at {
                    before.push(*latency);
                } else {
                    after.push(*latency);
                }
            }
        }
        report.add(
            "shared_p95_before_kill_s",
            percentile(&mut before, 0.95),
            None,
            "the same, 95th percentile, answers sent before the kill",
        );
        report.add(
            "shared_p95_after_kill_s",
            percentile(&mut after, 0.95),
            None,
            "the same, answers sent after it (the takeover included)",
        );
    }
    report.add("shared_wall_s", wall_s, None, "shared study: wall time");
    Ok(())
}

/// Drops the bench's study from the database.
fn drop_study(url: &str, name: &str) {
    if let Ok(mut client) = postgres::Client::connect(url, postgres::NoTls) {
        let _ = client.batch_execute(&format!("DROP SCHEMA IF EXISTS \"gem_{name}\" CASCADE"));
    }
}

/// A PostgreSQL server for the length of the bench, from Debian's `pg_virtualenv` (which
/// removes it when the command it runs ends: here, when the bench closes its input).
struct ThrowawayPostgres {
    child: Child,
    url: String,
}

impl ThrowawayPostgres {
    /// `None` if `pg_virtualenv` is not installed.
    fn start() -> Result<Option<Self>> {
        let spawned = Command::new("pg_virtualenv")
            .args([
                "sh",
                "-c",
                "echo \"postgres://$PGUSER:$PGPASSWORD@$PGHOST:$PGPORT/$PGDATABASE\"; read _",
            ])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn();
        let mut child = match spawned {
            Ok(child) => child,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e).context("cannot start pg_virtualenv"),
        };
        // pg_virtualenv prints its own lines first; a thread reads them all (so that no write
        // of the server's finds its pipe closed) and hands over the URL.
        let stdout = child.stdout.take().context("pg_virtualenv's stdout")?;
        let (url_tx, url_rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { return };
                if line.starts_with("postgres://") {
                    let _ = url_tx.send(line.trim().to_string());
                }
            }
        });
        let Ok(url) = url_rx.recv_timeout(STARTUP_LIMIT) else {
            drop(child.stdin.take());
            let mut why = String::new();
            if let Some(mut stderr) = child.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut stderr, &mut why);
            }
            let _ = child.wait();
            bail!(
                "pg_virtualenv started no server ({}); or set GEM_BENCH_DATABASE=postgres://…",
                why.trim()
            );
        };
        progress("  a throwaway PostgreSQL server (pg_virtualenv)");
        Ok(Some(ThrowawayPostgres { child, url }))
    }
}

impl Drop for ThrowawayPostgres {
    fn drop(&mut self) {
        // Its input closed, the shell ends and pg_virtualenv removes the server.
        drop(self.child.stdin.take());
        let _ = self.child.wait();
    }
}

/// Every participant's thread's result, in order (a panic as an error).
fn join_all(
    handles: Vec<std::thread::ScopedJoinHandle<'_, Result<Participant>>>,
) -> Vec<Result<Participant>> {
    handles
        .into_iter()
        .map(|handle| {
            handle
                .join()
                .unwrap_or_else(|_| Err(anyhow!("a participant's thread panicked")))
        })
        .collect()
}

/// `gem study create` into `dir`; every participant's label and link.
fn create_study(exe: &Path, dir: &Path, load: &Load, extra: &[&str]) -> Result<Vec<Link>> {
    let output = Command::new(exe)
        .args(["study", "create", TASK, "--methods", METHODS])
        .args(extra)
        .args(["--queries", &load.queries.to_string()])
        .args(["--participants", &load.participants.to_string()])
        .arg("--out")
        .arg(dir)
        // The learners' load alone: catch queries would take answers off it.
        .args(["--eval-layouts", "0", "--catch-rate", "0", "--json"])
        .output()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    if !output.status.success() {
        bail!(
            "`gem study create` failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    let listing: Value =
        serde_json::from_slice(&output.stdout).context("`gem study create --json`: not JSON")?;
    let participants = listing["participants"]
        .as_array()
        .context("`gem study create --json` lists no participants")?;
    participants
        .iter()
        .map(|p| {
            let label = p["label"]
                .as_str()
                .context("a participant without a label")?;
            let link = p["link"].as_str().context("a participant without a link")?;
            Ok(Link {
                label: label.to_string(),
                link: link.to_string(),
            })
        })
        .collect()
}

/// `answers_stored` of `gem study report DIR --json`.
fn answers_stored(exe: &Path, dir: &Path) -> Result<u64> {
    let output = Command::new(exe)
        .args(["study", "report"])
        .arg(dir)
        .arg("--json")
        .output()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    if !output.status.success() {
        bail!(
            "`gem study report` failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    let counts: Value =
        serde_json::from_slice(&output.stdout).context("`gem study report --json`: not JSON")?;
    counts["answers_stored"]
        .as_u64()
        .context("`gem study report --json` has no answers_stored")
}

/// The `gem study serve` child; killed when dropped, so that no error path leaves it running.
struct Server {
    child: Child,
    addr: SocketAddr,
}

impl Server {
    /// Starts the server on a free port and waits for the line that says where it listens.
    fn start(exe: &Path, dir: &Path, extra: &[&str], stderr: &Path) -> Result<Self> {
        let log =
            File::create(stderr).with_context(|| format!("cannot create {}", stderr.display()))?;
        let mut child = Command::new(exe)
            .args(["study", "serve"])
            .arg(dir)
            .args(["--port", "0"])
            .args(extra)
            // The bench pins rayon's pool for its own figures; the server gets its default.
            .env_remove("RAYON_NUM_THREADS")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .with_context(|| format!("cannot start {}", exe.display()))?;
        let stdout = child.stdout.take().context("the server's stdout")?;
        // A thread reads the server's stdout to its end, so that the pipe never fills and
        // blocks the server; the lines reach this thread through a channel, with a timeout.
        let (lines_tx, lines_rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).split(b'\n') {
                let Ok(line) = line else { return };
                // Once the address is read nobody listens: the lines are drained all the same.
                let _ = lines_tx.send(String::from_utf8_lossy(&line).trim_end().to_string());
            }
        });
        let mut server = Server {
            child,
            addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        };
        let deadline = Instant::now() + STARTUP_LIMIT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = match lines_rx.recv_timeout(left) {
                Ok(line) => line,
                Err(_) => {
                    server.stop();
                    bail!(
                        "`gem study serve` printed no address within {} s (or stopped): {}",
                        STARTUP_LIMIT.as_secs(),
                        std::fs::read_to_string(stderr).unwrap_or_default().trim()
                    );
                }
            };
            // The last startup line: `open http://127.0.0.1:PORT/admin/<token>/`.
            if let Some(rest) = line.strip_prefix("open http://") {
                let authority = rest.split('/').next().unwrap_or(rest);
                server.addr = authority
                    .parse()
                    .with_context(|| format!("no address in the server's line {line:?}"))?;
                return Ok(server);
            }
        }
    }

    /// The server's CPU time so far (all its threads, user and system), from
    /// `/proc/<pid>/stat`.
    fn cpu_seconds(&self) -> Result<f64> {
        let path = format!("/proc/{}/stat", self.child.id());
        let stat = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {path} (is the server still running?)"))?;
        cpu_ticks(&stat)
            .map(|ticks| ticks as f64 / CLOCK_TICKS_PER_S)
            .with_context(|| format!("{path}: no utime and stime"))
    }

    /// The CPU time so far of the server's threads named `<prefix><k>` (`learner-`, the
    /// learner workers; `scorer-`, the scorers), from `/proc/<pid>/task/*/stat`: they live as
    /// long as the server, so none is missed. `None` if no thread has that name (the server's
    /// threads were renamed).
    fn threads_cpu_seconds(&self, prefix: &str) -> Result<Option<f64>> {
        let tasks = format!("/proc/{}/task", self.child.id());
        let (mut ticks, mut learners) = (0, 0);
        for entry in std::fs::read_dir(&tasks).with_context(|| format!("cannot list {tasks}"))? {
            let path = entry
                .with_context(|| format!("cannot list {tasks}"))?
                .path();
            // A thread may end between the listing and the reading: it is no learner then.
            let Ok(stat) = std::fs::read_to_string(path.join("stat")) else {
                continue;
            };
            if thread_name(&stat).is_some_and(|name| name.starts_with(prefix)) {
                ticks += cpu_ticks(&stat)
                    .with_context(|| format!("{}: no utime and stime", path.display()))?;
                learners += 1;
            }
        }
        Ok((learners > 0).then(|| ticks as f64 / CLOCK_TICKS_PER_S))
    }

    /// The server's peak resident memory (`VmHWM`), MB.
    fn peak_rss_mb(&self) -> Option<f64> {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).ok()?;
        let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
        let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb / 1024.0)
    }

    /// Kills the server (its answers are committed already) and reaps it.
    fn stop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The command (a thread's name) of a `/proc/<pid>/task/<tid>/stat` line: field 2, in
/// parentheses.
fn thread_name(stat: &str) -> Option<&str> {
    let open = stat.find('(')?;
    let close = stat.rfind(')')?;
    stat.get(open + 1..close)
}

/// utime + stime, in clock ticks, of a `/proc/<pid>/stat` line. The command name, field 2,
/// is in parentheses and may hold spaces: the fields are counted after its closing one.
fn cpu_ticks(stat: &str) -> Option<u64> {
    let after_name = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = after_name.split_whitespace().collect();
    // Fields 14 and 15 of the line; field 3 is the first after the name.
    let utime: u64 = fields.get(14 - 3)?.parse().ok()?;
    let stime: u64 = fields.get(15 - 3)?.parse().ok()?;
    Some(utime + stime)
}

/// What one scripted participant saw.
struct Participant {
    /// Answers the server took (200).
    answers_ok: usize,
    /// Which: (session number from 1, query id), in order.
    acknowledged: Vec<QueryKey>,
    /// Answers sent again at once (the erring participant's double clicks); none may be
    /// stored.
    repeats: usize,
    /// Answers whose request failed with the server (killed): stored or not, the page then
    /// shows which.
    in_doubt: usize,
    /// Seconds from each answer to the next query (or to `finished`).
    latencies: Vec<f64>,
    /// When each of those answers was sent.
    sent_at: Vec<Instant>,
    /// The latencies of the answers that ended a session, to the next session's first query
    /// (or to `finished`).
    switches: Vec<f64>,
    /// The latencies of the other answers, to the session's next query.
    in_session: Vec<f64>,
    /// Seconds from consenting to the first query.
    first_query_s: f64,
}

/// How a scripted participant behaves, and which servers they may reach.
struct Script<'a> {
    /// The study's servers; the participant starts on `home` and moves to the next one when
    /// theirs stops answering.
    servers: &'a [SocketAddr],
    home: usize,
    /// Answers one query in five against the goal, and sends every seventh answer twice.
    erring: bool,
    /// Every participant's answers taken so far (the bench kills a server halfway).
    answered: Option<&'a AtomicUsize>,
}

/// A query as the participant tells queries apart: the session's number and the query's id.
type QueryKey = (u64, u64);

/// The participant's connection to one of the study's servers, moved to the next server when
/// a request fails (their server was killed), and retried while the next one says that
/// another server still holds them (503: the killed one's database connection not yet seen
/// closed).
struct Reach<'a> {
    servers: &'a [SocketAddr],
    at: usize,
    client: Client,
}

impl<'a> Reach<'a> {
    fn new(servers: &'a [SocketAddr], home: usize) -> Self {
        Reach {
            servers,
            at: home,
            client: Client::new(servers[home]),
        }
    }

    fn move_on(&mut self) {
        self.at = (self.at + 1) % self.servers.len();
        self.client = Client::new(self.servers[self.at]);
    }

    /// `GET path`, on another server if this one is gone.
    fn get(&mut self, path: &str) -> Result<Response> {
        let deadline = Instant::now() + STALL_LIMIT;
        loop {
            match self.client.get(path) {
                Ok(r) if r.status == 503 => std::thread::sleep(Duration::from_millis(50)),
                Ok(r) => return Ok(r),
                Err(e) if self.servers.len() > 1 => {
                    let _ = e;
                    self.move_on();
                }
                Err(e) => return Err(e),
            }
            ensure!(Instant::now() < deadline, "no server answers {path}");
        }
    }

    /// `POST path` once: `None` if the server failed under it (the answer may or may not be
    /// stored; the next poll, on another server, tells).
    fn post(&mut self, path: &str, body: &str) -> Result<Option<Response>> {
        match self.client.post(path, body) {
            Ok(r) if r.status == 503 => Ok(None),
            Ok(r) => Ok(Some(r)),
            Err(_) if self.servers.len() > 1 => {
                self.move_on();
                Ok(None)
            }
            Err(e) => Err(e),
        }
    }
}

/// Plays participant `index` through all their sessions: begins, polls, thinks, answers as
/// the exact oracle (or an erring one), until the server says `finished`.
fn participate(script: &Script, link: &str, index: usize, goal: &Goal) -> Result<Participant> {
    let mut reach = Reach::new(script.servers, script.home);
    // Each participant's own think times, the same at every run of the bench.
    let mut thinking = Seeds::new(BENCH_SEED).substream("bench.study.think", index as u64);
    let state_path = format!("{link}api/state");
    let answer_path = format!("{link}api/answer");

    let began = Instant::now();
    loop {
        if let Some(response) = reach.post(&format!("{link}api/consent"), r#"{"agree": true}"#)? {
            expect_ok(&response, "consent")?;
            break;
        }
    }
    let mut run = Participant {
        answers_ok: 0,
        acknowledged: Vec::new(),
        repeats: 0,
        in_doubt: 0,
        latencies: Vec::new(),
        sent_at: Vec::new(),
        switches: Vec::new(),
        in_session: Vec::new(),
        first_query_s: f64::NAN,
    };
    // The answer in flight: when it was sent, and to which query.
    let mut pending: Option<(Instant, QueryKey)> = None;
    let mut last_change = Instant::now();
    loop {
        let polled = Instant::now();
        let response = reach.get(&state_path)?;
        expect_ok(&response, "api/state")?;
        let state: Value = serde_json::from_str(&response.body).context("api/state: not JSON")?;
        let status = state["status"]
            .as_str()
            .context("api/state has no status")?;
        let seen = Instant::now();
        match status {
            "finished" => {
                if let Some((sent, _)) = pending {
                    let waited = (seen - sent).as_secs_f64();
                    run.latencies.push(waited);
                    run.sent_at.push(sent);
                    run.switches.push(waited);
                }
                return Ok(run);
            }
            "waiting" => {
                let key = (
                    state["session"]["number"]
                        .as_u64()
                        .context("api/state: no session number")?,
                    state["query_id"]
                        .as_u64()
                        .context("api/state: waiting without query_id")?,
                );
                match pending {
                    // The query just answered is no new one (the server shows it again only
                    // after an undo, which this script never sends, or when the answer was
                    // lost with a killed server: it is then answered again below).
                    Some((_, answered)) if answered == key => {}
                    Some((sent, answered)) => {
                        let waited = (seen - sent).as_secs_f64();
                        run.latencies.push(waited);
                        run.sent_at.push(sent);
                        if answered.0 != key.0 {
                            run.switches.push(waited);
                        } else {
                            run.in_session.push(waited);
                        }
                        pending = None;
                    }
                    None if run.first_query_s.is_nan() => {
                        run.first_query_s = (seen - began).as_secs_f64();
                    }
                    None => {}
                }
                let unanswered = match pending {
                    None => true,
                    // An answer in doubt that the page shows again was not stored.
                    Some((_, answered)) => answered == key && run.acknowledged.last() != Some(&key),
                };
                if unanswered {
                    let think = thinking.gen_range(THINK_S.0..THINK_S.1);
                    std::thread::sleep(Duration::from_secs_f64(think));
                    let mut right = goal.holds(&state_of(&state["state"])?);
                    if script.erring && thinking.gen_bool(0.2) {
                        right = !right;
                    }
                    let verdict = if right { "accept" } else { "reject" };
                    let body = format!(r#"{{"query_id": {}, "answer": "{verdict}"}}"#, key.1);
                    let sent = Instant::now();
                    match reach.post(&answer_path, &body)? {
                        Some(response) => {
                            expect_ok(&response, "api/answer")?;
                            run.answers_ok += 1;
                            run.acknowledged.push(key);
                            if let Some(count) = script.answered {
                                count.fetch_add(1, AtomicOrdering::SeqCst);
                            }
                            if script.erring && run.answers_ok.is_multiple_of(7) {
                                // A double click: refused, and never stored twice.
                                if let Some(again) = reach.post(&answer_path, &body)? {
                                    ensure!(
                                        again.status != 200 || again.body.contains("already"),
                                        "an answer sent twice was taken twice: {}",
                                        again.body
                                    );
                                    run.repeats += 1;
                                }
                            }
                        }
                        None => run.in_doubt += 1,
                    }
                    pending = Some((sent, key));
                    last_change = Instant::now();
                    // Poll at once: the wait is measured from the answer.
                    continue;
                }
            }
            "consent" | "thinking" | "done" => {}
            other => bail!("api/state: unknown status {other:?}"),
        }
        if last_change.elapsed() > STALL_LIMIT {
            bail!(
                "no new query for {} s: {}",
                STALL_LIMIT.as_secs(),
                state["message"].as_str().unwrap_or("")
            );
        }
        std::thread::sleep(POLL_EVERY.saturating_sub(polled.elapsed()));
    }
}

/// A 200, or an error with the server's message.
fn expect_ok(response: &Response, what: &str) -> Result<()> {
    ensure!(
        response.status == 200,
        "{what}: HTTP {} {}",
        response.status,
        response.body.trim()
    );
    Ok(())
}

/// The state of `api/state`'s `state`: `[[x, y, angle], ...]`.
fn state_of(value: &Value) -> Result<State> {
    let poses = value
        .as_array()
        .context("api/state: `state` is not a list")?
        .iter()
        .map(|pose| {
            let numbers = pose
                .as_array()
                .and_then(|n| n.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
                .context("api/state: a pose is not a list of numbers")?;
            pose_from_slice(&numbers).context("api/state: a pose is not [x, y, angle]")
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(State::new(poses))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_ticks_count_after_the_command_name() {
        let stat = "4242 (gem study) S 1 4242 4242 0 -1 4194560 900 0 0 0 \
                    250 37 0 0 20 0 9 0 12345 1000000 2000 18446744073709551615";
        assert_eq!(cpu_ticks(stat), Some(287));
        assert_eq!(thread_name(stat), Some("gem study"));
        assert_eq!(cpu_ticks("4242 (gem) S 1"), None);
    }

    #[test]
    fn states_are_read_from_the_apis_json() {
        let state =
            state_of(&serde_json::json!([[1.0, 2.0, 0.5], [3.0, 4.0, 0.0]])).expect("a state");
        assert_eq!(
            state,
            State::new(vec![
                watchmove::Pose::new(1.0, 2.0, 0.5),
                watchmove::Pose::new(3.0, 4.0, 0.0)
            ])
        );
        assert!(state_of(&serde_json::json!([[1.0]])).is_err());
        assert!(state_of(&serde_json::json!(null)).is_err());
    }
}
