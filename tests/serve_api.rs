//! `gem serve`'s JSON API with a scripted oracle that answers from task 9's true goal: the
//! happy path, refused submissions that change nothing, and a restart that resumes exactly.

mod serve_support;

use serde_json::Value;
use serve_support::{oracle_answer, read_answers, request, request_with_headers, Server};
use std::process::Command;

/// Answers every query of the session from the true goal, checking each step; returns the
/// answers given.
fn answer_all(server: &Server, from: u64) -> Vec<&'static str> {
    let mut given = Vec::new();
    for query_id in from..3 {
        let state = server.wait_for_query(query_id);
        let answer = oracle_answer(&state);
        let (status, body) = server.answer(query_id, answer);
        assert_eq!(status, 200, "{body}");
        assert_eq!(body["answer"], answer);
        given.push(answer);
    }
    given
}

/// What a refused submission must leave unchanged: the session's state and the log.
fn snapshot(server: &Server) -> (Value, usize) {
    (server.state(), server.answers().len())
}

#[test]
fn a_session_answered_by_a_script() {
    let runs = tempfile::tempdir().expect("temp dir");
    let server = Server::start(runs.path(), "script");
    let first = server.wait_for_query(0);
    assert_eq!(first["iteration"], 0);
    assert_eq!(first["queries_total"], 3);
    assert_eq!(first["accepted"], 0);
    assert_eq!(first["state"].as_array().expect("poses").len(), 3);

    let (status, headers, svg) = request_with_headers(server.addr, "GET", "/api/query/0.svg", None);
    assert_eq!(status, 200);
    assert!(headers.iter().any(|h| h == "content-type: image/svg+xml"));
    assert!(
        svg.contains("<svg") && svg.contains("class=\"object"),
        "{svg}"
    );
    assert_eq!(request(server.addr, "GET", "/api/query/1.svg", None).0, 404);
    let (status, page) = request(server.addr, "GET", "/", None);
    assert_eq!(status, 200);
    assert!(page.contains("<script src=\"/app.js\">"));
    for path in [
        "/app.js",
        "/style.css",
        "/api/demo/first.svg",
        "/api/demo/last.svg",
    ] {
        assert_eq!(request(server.addr, "GET", path, None).0, 200, "{path}");
    }

    // The first answer is taken once: a double submit is refused and logs nothing.
    let answer = oracle_answer(&first);
    assert_eq!(server.answer(0, answer).0, 200);
    let after_first = snapshot(&server);
    let (status, body) = server.answer(0, answer);
    assert_eq!(status, 409);
    assert!(body["error"]
        .as_str()
        .expect("message")
        .contains("already answered"));
    assert_eq!(snapshot(&server).1, 1);
    assert_eq!(snapshot(&server).0["iteration"], after_first.0["iteration"]);

    let mut given = vec![answer];
    given.extend(answer_all(&server, 1));
    let done = server.wait_until("the end", |s| s["status"] == "done");
    assert_eq!(done["iteration"], 3);
    assert_eq!(done["query_id"], Value::Null);
    let accepted = given.iter().filter(|a| **a == "accept").count();
    assert_eq!(done["accepted"], accepted);
    assert_eq!(done["result"]["tests"], 1);
    let (status, goal) = request(server.addr, "GET", "/api/result/test0.svg", None);
    assert_eq!(status, 200);
    assert!(
        goal.contains("class=\"ghost"),
        "the test layout is drawn as ghosts"
    );
    assert_eq!(
        request(server.addr, "GET", "/api/result/graph.svg", None).0,
        200
    );
    // After the end nothing more is taken.
    assert_eq!(server.answer(3, "accept").0, 409);

    let log = server.answers();
    assert_eq!(log.len(), 3);
    for (i, (line, answer)) in log.iter().zip(&given).enumerate() {
        assert_eq!(line["query_id"], i);
        assert_eq!(line["iteration"], i);
        assert_eq!(line["answer"], *answer);
        assert_eq!(line["annotator"], "script");
        assert_eq!(
            oracle_answer(line),
            *answer,
            "the logged state is the one judged"
        );
        assert!(line["proposal"]["proposed"]["edges"].is_array(), "{line}");
        let (shown, answered) = (
            line["shown_at"].as_str().expect("shown_at"),
            line["answered_at"].as_str().expect("answered_at"),
        );
        assert!(
            shown.ends_with('Z') && shown <= answered,
            "{shown} {answered}"
        );
    }
    // The picture of an answered query stays available, framed by its verdict.
    assert_eq!(request(server.addr, "GET", "/api/query/0.svg", None).0, 200);
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(server.run_dir.join("summary.json")).expect("summary.json"),
    )
    .expect("summary is JSON");
    assert_eq!(summary["queries"], 3);
    assert_eq!(summary["annotator"], "script");
    assert!(summary["r_eval"].is_number());
    assert!(server.run_dir.ends_with("task9/gem/human-script/seed0"));

    // Answered as the simulated oracle would, the session learns exactly what `gem run` does.
    let runs_arg = runs.path().to_string_lossy().into_owned();
    let output = Command::new(env!("CARGO_BIN_EXE_gem"))
        .args(["run", "task9", "--runs-dir", &runs_arg, "--json"])
        .args(serve_support::QUICK)
        .output()
        .expect("gem run runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let run: Value = serde_json::from_slice(&output.stdout).expect("gem run's summary");
    let r_evals = |curve: &Value| -> Vec<Value> {
        curve
            .as_array()
            .expect("a curve")
            .iter()
            .map(|p| p["r_eval"].clone())
            .collect()
    };
    assert_eq!(r_evals(&summary["curve"]), r_evals(&run["curve"]));
    // The same run driver: the session's logs are `gem run`'s, point for point.
    let metrics = std::fs::read_to_string(server.run_dir.join("metrics.csv")).expect("metrics");
    assert_eq!(metrics.lines().count(), 4, "a header and a line per answer");
    let simulated = runs.path().join("task9/gem/seed0/metrics.csv");
    assert_eq!(
        without_wall_times(&metrics),
        without_wall_times(&std::fs::read_to_string(simulated).expect("gem run's metrics"))
    );
}

#[test]
fn bad_submissions_are_refused_and_change_nothing() {
    let runs = tempfile::tempdir().expect("temp dir");
    let server = Server::start(runs.path(), "careless");
    server.wait_for_query(0);
    let before = snapshot(&server);
    for (body, status, fragment) in [
        ("{not json", 400, "not JSON"),
        ("", 400, "not JSON"),
        (
            r#"{"query_id": 0, "answer": "maybe"}"#,
            400,
            "unknown answer",
        ),
        (r#"{"query_id": 0}"#, 400, "answer"),
        (
            r#"{"query_id": "zero", "answer": "accept"}"#,
            400,
            "query_id",
        ),
        (
            r#"{"query_id": 5, "answer": "accept"}"#,
            409,
            "not the one waiting",
        ),
    ] {
        let (got, response) = server.post_answer(body);
        assert_eq!(got, status, "{body}: {response}");
        let message = response["error"].as_str().expect("an error message");
        assert!(message.contains(fragment), "{body}: {message}");
        assert_eq!(snapshot(&server), before, "{body} changed something");
    }
    // Another site's page open in the annotator's browser cannot answer; the server's own can.
    let body = r#"{"query_id": 0, "answer": "accept"}"#;
    for foreign in ["http://evil.example", "http://evil.example:8080", "null"] {
        let (got, _, response) = serve_support::request_sending(
            server.addr,
            "POST",
            "/api/answer",
            Some(body),
            &[("Origin", foreign)],
        );
        assert_eq!(got, 403, "{foreign}: {response}");
        assert_eq!(snapshot(&server), before, "{foreign} changed something");
    }
    let own = format!("http://{}", server.addr);
    let (got, _, _) = serve_support::request_sending(
        server.addr,
        "POST",
        "/api/answer",
        Some(r#"{"query_id": 0, "answer": "skip"}"#),
        &[("Origin", &own)],
    );
    assert_eq!(got, 200, "the page's own origin answers");
    server.wait_for_query(1);
    // Once it is answered, query 0 is stale.
    let (status, _) = server.answer(0, "accept");
    assert_eq!(status, 409);
    let log = server.answers();
    assert_eq!(log.len(), 1);
    assert_eq!(log[0]["answer"], "skip");
    assert_eq!(request(server.addr, "GET", "/api/nothing", None).0, 404);
}

#[test]
fn a_restarted_server_resumes_exactly() {
    let runs = tempfile::tempdir().expect("temp dir");
    // The reference: one uninterrupted session that answers accept, reject, accept.
    let script = ["accept", "reject", "accept"];
    let reference = Server::start(runs.path(), "reference");
    for (query_id, answer) in script.iter().enumerate() {
        reference.wait_for_query(query_id as u64);
        assert_eq!(reference.answer(query_id as u64, answer).0, 200);
    }
    reference.wait_until("the end", |s| s["status"] == "done");
    let expected = reference.answers();
    let expected_metrics = std::fs::read_to_string(reference.run_dir.join("metrics.csv"));
    reference.kill();

    // Killed while query 1 waits: the restart shows that very query again.
    let server = Server::start(runs.path(), "restarted");
    server.wait_for_query(0);
    assert_eq!(server.answer(0, script[0]).0, 200);
    let waiting = server.wait_for_query(1);
    let checkpoint = std::fs::read(server.run_dir.join("state.json")).expect("checkpoint");
    let run_dir = server.run_dir.clone();
    server.kill();
    let server = Server::start(runs.path(), "restarted");
    let again = server.wait_for_query(1);
    assert_eq!(again["state"], waiting["state"]);
    assert_eq!(again["iteration"], 1);
    assert_eq!(server.answer(1, script[1]).0, 200);
    server.wait_for_query(2);
    server.kill();

    // A crash after the answer was logged but before the learner's checkpoint: the restart
    // replays the logged answer, and asks the same next query as the uninterrupted session.
    std::fs::write(run_dir.join("state.json"), checkpoint).expect("roll back the checkpoint");
    let server = Server::start(runs.path(), "restarted");
    let replayed = server.wait_for_query(2);
    assert_eq!(replayed["state"], expected[2]["state"]);
    assert_eq!(server.answer(2, script[2]).0, 200);
    server.wait_until("the end", |s| s["status"] == "done");
    let log = read_answers(&run_dir);
    assert_eq!(log.len(), 3, "no answer lost, none asked twice");
    for (got, want) in log.iter().zip(&expected) {
        for field in ["query_id", "state", "proposal", "answer"] {
            assert_eq!(got[field], want[field], "{field}");
        }
    }
    let metrics = std::fs::read_to_string(run_dir.join("metrics.csv"));
    assert_eq!(
        without_wall_times(&metrics.expect("metrics")),
        without_wall_times(&expected_metrics.expect("reference metrics"))
    );
}

#[test]
fn request_can_be_served_too() {
    let runs = tempfile::tempdir().expect("temp dir");
    let server = Server::start_with(runs.path(), "script", &["--method", "request"]);
    let given = answer_all(&server, 0);
    let done = server.wait_until("the end", |s| s["status"] == "done");
    // ReQueST infers no graph: the page shows the learned goal only.
    assert_eq!(done["result"]["graph"], Value::Null);
    assert_eq!(
        request(server.addr, "GET", "/api/result/test0.svg", None).0,
        200
    );
    assert_eq!(
        request(server.addr, "GET", "/api/result/graph.svg", None).0,
        404
    );
    let answers: Vec<Value> = server
        .answers()
        .iter()
        .map(|l| l["answer"].clone())
        .collect();
    assert_eq!(answers, given);
    assert!(server.run_dir.ends_with("task9/request/human-script/seed0"));
    let output = Command::new(env!("CARGO_BIN_EXE_gem"))
        .args(["serve", "task9", "--method", "mairl"])
        .output()
        .expect("gem runs");
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("asks no query"));
}

#[test]
fn a_restart_with_other_options_is_refused() {
    let runs = tempfile::tempdir().expect("temp dir");
    let server = Server::start(runs.path(), "alice");
    server.wait_for_query(0);
    server.kill();
    let runs_arg = runs.path().to_string_lossy().into_owned();
    let output = Command::new(env!("CARGO_BIN_EXE_gem"))
        .args(["serve", "task9", "--port", "0", "--runs-dir", &runs_arg])
        .args(["--annotator", "alice", "--queries", "5"])
        .output()
        .expect("gem runs");
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("another configuration"), "{stderr}");
    let output = Command::new(env!("CARGO_BIN_EXE_gem"))
        .args(["serve", "task9", "--annotator", "../escape"])
        .output()
        .expect("gem runs");
    assert_eq!(output.status.code(), Some(2));
}

/// `metrics.csv` without its last column (wall time, which differs from session to session).
fn without_wall_times(csv: &str) -> Vec<String> {
    csv.lines()
        .map(|line| {
            line.rsplit_once(',')
                .map_or(line, |(rest, _)| rest)
                .to_string()
        })
        .collect()
}

#[test]
fn the_last_answer_can_be_taken_back_and_the_learner_returns_exactly() {
    let runs = tempfile::tempdir().expect("temp dir");
    // The reference: accept, then reject, then skip, answered straight away.
    let reference = Server::start(runs.path(), "reference");
    for (query_id, answer) in ["accept", "reject", "skip"].iter().enumerate() {
        reference.wait_for_query(query_id as u64);
        assert_eq!(reference.answer(query_id as u64, answer).0, 200);
    }
    reference.wait_until("the end", |s| s["status"] == "done");
    let expected = std::fs::read_to_string(reference.run_dir.join("metrics.csv"));

    // The same answers, but query 1 first answered "accept", then taken back.
    let server = Server::start(runs.path(), "undoer");
    let first = server.wait_for_query(0);
    assert_eq!(first["can_undo"], false, "nothing to take back yet");
    assert_eq!(server.answer(0, "accept").0, 200);
    let asked = server.wait_for_query(1);
    assert_eq!(asked["answers_left"], 2);
    assert!(asked["next_query_s"].as_f64().is_some(), "{asked}");
    assert_eq!(server.answer(1, "accept").0, 200);
    server.wait_for_query(2);
    let undo = |id: u64| {
        request(
            server.addr,
            "POST",
            "/api/undo",
            Some(&format!("{{\"query_id\": {id}}}")),
        )
    };
    assert_eq!(undo(0).0, 409, "only the last answer");
    assert_eq!(undo(1).0, 200);
    let again = server.wait_for_query(1);
    assert_eq!(again["state"], asked["state"], "the same query again");
    assert_eq!(again["can_undo"], false, "one answer back, not two");
    assert_eq!(undo(0).0, 409);
    assert_eq!(server.answer(1, "reject").0, 200);
    server.wait_for_query(2);
    assert_eq!(server.answer(2, "skip").0, 200);
    server.wait_until("the end", |s| s["status"] == "done");
    assert_eq!(
        without_wall_times(
            &std::fs::read_to_string(server.run_dir.join("metrics.csv")).expect("metrics")
        ),
        without_wall_times(&expected.expect("reference metrics")),
        "the learner returned exactly to its state before the answer"
    );
    let lines = std::fs::read_to_string(server.run_dir.join("answers.jsonl")).expect("log");
    let entries: Vec<Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert_eq!(
        entries.len(),
        5,
        "three answers in effect, one undone, its undo"
    );
    assert_eq!(entries[2]["undo"], 1);
    assert_eq!(entries[2]["annotator"], "undoer");
    assert_eq!(undo(2).0, 409, "the session is over");

    // The session replays offline from its directory: the same queries, the same goal.
    let dir = server.run_dir.to_string_lossy().into_owned();
    let output = Command::new(env!("CARGO_BIN_EXE_gem"))
        .args(["replay", &dir, "--json"])
        .output()
        .expect("gem replay runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let replayed: Value = serde_json::from_slice(&output.stdout).expect("the replay's summary");
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(server.run_dir.join("summary.json")).expect("summary"),
    )
    .expect("json");
    assert_eq!(replayed["goal_states"], summary["goal_states"]);
    assert_eq!(replayed["annotator"], "undoer");
}
