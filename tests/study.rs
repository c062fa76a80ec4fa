//! `gem study` end to end, with small budgets: a study created, served to two participants who
//! answer from task 9's true goal through the API, its isolation rules, a kill in the middle of
//! an answer, and the report.

mod serve_support;

use serde_json::Value;
use serve_support::study::{create, gem, json_of, links, StudyServer};
use serve_support::{oracle_answer, request, request_sending, request_to};
use std::time::Duration;

#[test]
fn a_study_is_created_served_answered_and_reported() {
    let dir = tempfile::tempdir().expect("temp dir");
    let study = dir.path().join("study");
    let created = create(&study, "gem,request", 3, 2);
    let people = created["participants"].as_array().expect("participants");
    assert_eq!(people.len(), 2);
    let tokens: Vec<&str> = people
        .iter()
        .map(|p| p["token"].as_str().expect("token"))
        .collect();
    for token in &tokens {
        assert!(
            token.len() == 32 && token.bytes().all(|b| b.is_ascii_hexdigit()),
            "{token}"
        );
    }
    assert_ne!(tokens[0], tokens[1]);
    // A balanced order: the second participant meets the methods the other way round, and
    // every session has its own seed.
    let order = |p: &Value| -> Vec<(String, u64)> {
        p["sessions"]
            .as_array()
            .expect("sessions")
            .iter()
            .map(|s| {
                (
                    s["method"].as_str().expect("method").into(),
                    s["seed"].as_u64().expect("seed"),
                )
            })
            .collect()
    };
    assert_eq!(
        order(&people[0]),
        [("gem".to_string(), 0), ("request".to_string(), 1)]
    );
    assert_eq!(
        order(&people[1]),
        [("request".to_string(), 2), ("gem".to_string(), 3)]
    );
    // Creating it again is refused, and so is a method that asks nothing.
    let again = gem(&[
        "study",
        "create",
        "task9",
        "--participants",
        "1",
        "--out",
        &study.to_string_lossy(),
    ]);
    assert_eq!(again.status.code(), Some(2));
    let other = dir.path().join("other");
    let mairl = gem(&[
        "study",
        "create",
        "task9",
        "--methods",
        "gem,mairl",
        "--participants",
        "1",
        "--out",
        &other.to_string_lossy(),
    ]);
    assert_eq!(mairl.status.code(), Some(2));
    assert!(
        !other.join("study.db").exists(),
        "a refused study leaves nothing"
    );

    let server = StudyServer::start(&study);
    let second = gem(&["study", "serve", &study.to_string_lossy(), "--port", "0"]);
    assert_eq!(second.status.code(), Some(2), "one server per study");
    let links = links(&created);
    let (alice, bob) = (&links[0], &links[1]);

    // Nobody where they do not belong.
    assert_eq!(
        request(
            server.addr,
            "GET",
            "/p/0123456789abcdef0123456789abcdef/api/state",
            None
        )
        .0,
        404
    );
    assert_eq!(
        request(
            server.addr,
            "GET",
            "/p/0123456789abcdef0123456789abcdef/",
            None
        )
        .0,
        404
    );
    assert_eq!(request(server.addr, "GET", "/", None).0, 404);
    let (status, _, _) = request_to(
        server.addr,
        "evil.example:80",
        "GET",
        &format!("{}api/state", links[0]),
        None,
        &[],
    );
    assert_eq!(
        status, 421,
        "a page under another host name (DNS rebinding) reads nothing"
    );
    let wrong_admin = format!("/admin/{}/", tokens[0]);
    assert_eq!(request(server.addr, "GET", &wrong_admin, None).0, 404);
    let (status, page) = request(server.addr, "GET", &server.admin, None);
    assert_eq!(status, 200);
    assert!(
        page.contains("Study progress") && page.contains("p01"),
        "{page}"
    );
    let (status, headers, _) =
        request_sending(server.addr, "GET", alice.trim_end_matches('/'), None, &[]);
    assert_eq!(status, 308);
    assert!(
        headers.iter().any(|h| h == &format!("location: {alice}")),
        "{headers:?}"
    );
    let (status, page) = request(server.addr, "GET", alice, None);
    assert_eq!(status, 200);
    assert!(page.contains("<script src=\"app.js\">"));

    // The intro first: nothing is asked before the participant begins.
    let state = server.state(alice);
    assert_eq!(state["status"], "intro");
    assert_eq!(state["session"]["number"], 1);
    assert_eq!(state["session"]["of"], 2);
    let info: Value =
        serde_json::from_str(&request(server.addr, "GET", &format!("{alice}api/info"), None).1)
            .expect("JSON");
    assert!(
        info["intro_html"]
            .as_str()
            .expect("intro")
            .contains("<h1>Welcome</h1>"),
        "{info}"
    );
    let evil = [("Origin", "http://evil.example")];
    let (status, _, _) = request_sending(
        server.addr,
        "POST",
        &format!("{alice}api/begin"),
        Some(""),
        &evil,
    );
    assert_eq!(status, 403);
    assert_eq!(server.state(alice)["status"], "intro");
    assert_eq!(server.post(alice, "begin", "").0, 200);
    let first = server.wait_until(alice, "alice's first query", |s| s["status"] == "waiting");
    assert_eq!(first["query_id"], 0);
    assert_eq!(first["session"]["method"], "gem");
    assert_eq!(first["ready"], true);
    assert_eq!(
        request(
            server.addr,
            "GET",
            &format!("{alice}api/demo/first.svg"),
            None
        )
        .0,
        200
    );
    assert_eq!(
        request(server.addr, "GET", &format!("{alice}api/query/0.svg"), None).0,
        200
    );

    // Bob's link cannot answer Alice's query, before he begins or after.
    assert_eq!(server.answer(bob, 0, "accept"), 409);
    assert_eq!(server.state(bob)["status"], "intro");
    assert_eq!(server.post(bob, "begin", "").0, 200);
    server.wait_until(bob, "bob's first query", |s| s["status"] == "waiting");
    assert_eq!(server.answer(alice, 0, oracle_answer(&first)), 200);
    server.wait_until(alice, "alice's second query", |s| {
        s["status"] == "waiting" && s["query_id"] == 1
    });
    assert_eq!(
        server.answer(bob, 1, "accept"),
        409,
        "bob's query 1 is not asked yet"
    );
    assert_eq!(server.state(bob)["query_id"], 0);
    assert_eq!(server.state(alice)["query_id"], 1);

    // Alice takes an answer back once, then both answer to the end.
    assert_eq!(server.post(alice, "undo", r#"{"query_id": 0}"#).0, 200);
    let again = server.wait_until(alice, "query 0 again", |s| {
        s["status"] == "waiting" && s["query_id"] == 0
    });
    assert_eq!(
        again["state"], first["state"],
        "the same query is asked again"
    );
    let mut posted = 0;
    while server.answer_next(alice) {
        posted += 1;
    }
    while server.answer_next(bob) {
        posted += 1;
    }
    assert_eq!(
        posted, 12,
        "2 participants × 2 sessions × 3 queries, query 0 answered again"
    );
    let done = server.state(alice);
    assert_eq!(done["status"], "finished");
    assert_eq!(done["sessions_done"], 2);

    let status = json_of(&gem(&[
        "study",
        "status",
        &study.to_string_lossy(),
        "--json",
    ]));
    assert_eq!(status["finished"], 2);
    assert_eq!(status["sessions_done"], 4);
    assert_eq!(status["answers"], 12);
    assert_eq!(
        status["answers_stored"], 13,
        "the answer taken back is stored too"
    );
    let (code, admin) = request(
        server.addr,
        "GET",
        &format!("{}api/status", server.admin),
        None,
    );
    assert_eq!(code, 200);
    let admin: Value = serde_json::from_str(&admin).expect("JSON");
    assert_eq!(admin["answers_stored"], 13);
    server.kill();

    let out = dir.path().join("report");
    let report = json_of(&gem(&[
        "study",
        "report",
        &study.to_string_lossy(),
        "--out",
        &out.to_string_lossy(),
        "--json",
    ]));
    assert_eq!(report["answers_stored"], 13);
    assert_eq!(report["answers"], 12);
    assert_eq!(report["undos"], 1);
    assert_eq!(report["sessions_finished"], 4);
    assert_eq!(
        report["judged"], 12,
        "no skips: every answer in effect is judged"
    );
    assert_eq!(
        report["agreed"], 12,
        "the scripted participants answer from the true goal"
    );
    for curve in report["curves"].as_array().expect("curves") {
        let points = curve["points"].as_array().expect("points");
        assert_eq!(points.len(), 3, "{curve}");
        assert_eq!(
            points[2][3], 2,
            "both participants reached 3 answers: {curve}"
        );
        assert!(curve["oracle"].as_f64().is_some(), "{curve}");
    }
    let csv = std::fs::read_to_string(out.join("answers.csv")).expect("answers.csv");
    assert_eq!(
        csv.lines().count(),
        1 + 14,
        "a header, 13 answers and an undo"
    );
    assert!(csv.lines().any(|l| l.contains(",undo,0,")), "{csv}");
    for file in ["report.md", "r_eval.svg", "r_eval.png", "report.json"] {
        assert!(out.join(file).is_file(), "{file}");
    }
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(md.contains("| p02 | 2 | gem | 3 | yes | 3 |"), "{md}");

    // Each session replays from its run directory alone.
    let session = people[0]["sessions"][0]["run_dir"]
        .as_str()
        .expect("run dir");
    let replay = gem(&[
        "replay",
        session,
        "--out",
        &dir.path().join("replay").to_string_lossy(),
        "--json",
    ]);
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
}

#[test]
fn a_kill_in_the_middle_of_an_answer_loses_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let study = dir.path().join("study");
    let created = create(&study, "gem", 5, 1);
    let link = &links(&created)[0];
    let server = StudyServer::start(&study);
    assert_eq!(server.post(link, "begin", "").0, 200);
    assert!(server.answer_next(link));
    assert!(server.answer_next(link));
    let state = server.wait_until(link, "query 2", |s| s["status"] == "waiting");
    assert_eq!(state["query_id"], 2);
    // The answer and the kill race: whatever the outcome, an answer that got 200 is kept, and
    // one that did not is either kept or asked for again, never both.
    let addr = server.addr;
    let (answer, path) = (oracle_answer(&state), format!("{link}api/answer"));
    let sender = std::thread::spawn(move || {
        let body = format!(r#"{{"query_id": 2, "answer": "{answer}"}}"#);
        std::panic::catch_unwind(|| request(addr, "POST", &path, Some(&body)).0).ok()
    });
    std::thread::sleep(Duration::from_millis(2));
    server.kill();
    let acknowledged = sender.join().expect("the sender") == Some(200);

    let server = StudyServer::start(&study);
    let state = server.wait_until(link, "the session again", |s| s["status"] == "waiting");
    let stored = json_of(&gem(&[
        "study",
        "status",
        &study.to_string_lossy(),
        "--json",
    ]))["answers_stored"]
        .as_u64()
        .expect("a count");
    match state["query_id"].as_u64() {
        Some(3) => assert_eq!(stored, 3, "the answer was kept, once"),
        Some(2) => {
            assert!(!acknowledged, "an answer that got 200 is never lost");
            assert_eq!(stored, 2);
        }
        other => panic!("after the restart the session asks {other:?}"),
    }
    while server.answer_next(link) {}
    server.kill();
    let report = json_of(&gem(&[
        "study",
        "report",
        &study.to_string_lossy(),
        "--json",
    ]));
    assert_eq!(report["answers_stored"], 5);
    assert_eq!(report["answers"], 5);
    assert_eq!(report["sessions_finished"], 1);
    let session = created["participants"][0]["sessions"][0]["run_dir"]
        .as_str()
        .expect("run dir");
    let replay = gem(&[
        "replay",
        session,
        "--out",
        &dir.path().join("replay").to_string_lossy(),
    ]);
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
}
