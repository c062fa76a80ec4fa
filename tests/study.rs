//! `gem study` end to end, with small budgets: a study created, served to two participants who
//! answer from task 9's true goal through the API, its isolation rules, a kill in the middle of
//! an answer, and the report.

mod serve_support;

use serde_json::Value;
use serve_support::bin_support::assert_bad_input;
use serve_support::study::{create, create_with, gem, json_of, links, StudyServer};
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

    // The intro and the consent form first: nothing is asked before the participant agrees.
    let state = server.state(alice);
    assert_eq!(state["status"], "consent");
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
    assert!(
        info["consent_html"]
            .as_str()
            .expect("consent")
            .contains("Consent"),
        "{info}"
    );
    assert!(
        info.get("method").is_none() && info.get("seed").is_none(),
        "blind: {info}"
    );
    let evil = [("Origin", "http://evil.example")];
    let (status, _, _) = request_sending(
        server.addr,
        "POST",
        &format!("{alice}api/consent"),
        Some(r#"{"agree": true}"#),
        &evil,
    );
    assert_eq!(status, 403);
    assert_eq!(server.post(alice, "consent", r#"{"agree": "yes"}"#).0, 400);
    assert_eq!(server.state(alice)["status"], "consent");
    assert_eq!(server.consent(alice, true), 200);
    assert_eq!(server.consent(alice, true), 200, "the same answer again");
    assert_eq!(
        server.consent(alice, false),
        409,
        "consent is not taken back here"
    );
    let first = server.wait_until(alice, "alice's first query", |s| s["status"] == "waiting");
    assert_eq!(first["query_id"], 0);
    assert!(first["session"].get("method").is_none(), "blind: {first}");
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
    assert_eq!(server.state(bob)["status"], "consent");
    assert_eq!(server.consent(bob, true), 200);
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
    replay(session, &dir.path().join("replay"));
}

#[test]
fn a_kill_in_the_middle_of_an_answer_loses_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let study = dir.path().join("study");
    let created = create(&study, "gem", 5, 1);
    let link = &links(&created)[0];
    let server = StudyServer::start(&study);
    assert_eq!(server.consent(link, true), 200);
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
    replay(session, &dir.path().join("replay"));
}

/// `gem replay RUN_DIR --out OUT --json`, which must succeed: what it printed.
fn replay(run_dir: &str, out: &std::path::Path) -> Value {
    json_of(&gem(&[
        "replay",
        run_dir,
        "--out",
        &out.to_string_lossy(),
        "--json",
    ]))
}

/// The path and query of a `Location` header among `headers`.
fn location(headers: &[String]) -> Option<String> {
    headers
        .iter()
        .find_map(|h| h.strip_prefix("location: ").map(str::to_string))
}

#[test]
fn a_recruiting_platforms_people_join_consent_and_leave_with_their_codes() {
    let dir = tempfile::tempdir().expect("temp dir");
    let study = dir.path().join("study");
    let created = create_with(
        &study,
        "gem",
        6,
        2,
        &[
            "--catch-rate",
            "0.25",
            "--min-answer-seconds",
            "1000",
            "--completion-url",
            "https://app.prolific.com/submissions/complete?cc={code}",
            "--completion-code",
            "completed=DONE1234",
        ],
    );
    let join = created["join"].as_str().expect("a join path").to_string();
    assert!(join.starts_with("/join/") && join.len() == 6 + 32, "{join}");
    let codes = &created["completion_codes"];
    assert_eq!(codes["completed"], "DONE1234");
    let declined_code = codes["declined"].as_str().expect("a code");
    assert_eq!(declined_code.len(), 8);
    let links = links(&created);
    let server = StudyServer::start(&study);
    let join_as = |query: &str| {
        let (status, headers, body) =
            request_sending(server.addr, "GET", &format!("{join}?{query}"), None, &[]);
        (status, location(&headers), body)
    };

    // Each new ID gets a free link, a returning one its own; nobody gets two, or someone
    // else's.
    let (status, first, _) = join_as("PROLIFIC_PID=aaaa1111&STUDY_ID=st1&SESSION_ID=se1");
    assert_eq!(status, 303);
    assert_eq!(first.as_deref(), Some(links[0].as_str()));
    let (status, again, _) = join_as("PROLIFIC_PID=aaaa1111&STUDY_ID=st1&SESSION_ID=se2");
    assert_eq!((status, again), (303, first.clone()), "a returning ID");
    let (status, second, _) = join_as("participant=bbbb2222");
    assert_eq!((status, second.as_deref()), (303, Some(links[1].as_str())));
    let (status, _, page) = join_as("PROLIFIC_PID=cccc3333");
    assert_eq!(status, 409, "no link is free");
    assert!(page.contains("This study is full"), "{page}");
    let (status, _, page) = join_as("");
    assert_eq!(status, 400);
    assert!(page.contains("participant ID"), "{page}");
    let (status, _, _) = join_as("PROLIFIC_PID={{%PROLIFIC_PID%}}");
    assert_eq!(status, 400, "a placeholder the platform did not fill in");
    let (status, _, page) = request_sending(
        server.addr,
        "GET",
        "/join/0123456789abcdef0123456789abcdef?PROLIFIC_PID=x",
        None,
        &[],
    );
    assert_eq!(status, 404);
    assert!(
        page.contains("<h1>This link is not valid</h1>"),
        "an HTML page: {page}"
    );
    let (status, page) = request(
        server.addr,
        "GET",
        "/p/0123456789abcdef0123456789abcdef/",
        None,
    );
    assert_eq!(status, 404);
    assert!(page.contains("<h1>This link is not valid</h1>"), "{page}");
    let status = json_of(&gem(&[
        "study",
        "status",
        &study.to_string_lossy(),
        "--json",
    ]));
    let ids: Vec<&Value> = status["participants"]
        .as_array()
        .expect("participants")
        .iter()
        .map(|p| &p["external_id"])
        .collect();
    assert_eq!(
        ids,
        ["aaaa1111", "bbbb2222"],
        "the refused joins changed nothing"
    );
    assert_eq!(
        status["agreement"]["units"], 0,
        "no catch state judged twice yet"
    );

    // The demonstration is there before consent.
    let (alice, bob) = (&links[0], &links[1]);
    for file in ["first.svg", "last.svg", "animation.gif"] {
        let (status, _) = request(server.addr, "GET", &format!("{alice}api/demo/{file}"), None);
        assert_eq!(status, 200, "{file}");
    }

    // Alice declines: her link is closed, with the declined code and the redirect.
    assert_eq!(server.consent(alice, false), 200);
    let state = server.state(alice);
    assert_eq!(state["status"], "declined");
    assert_eq!(state["completion_code"], declined_code);
    assert_eq!(
        state["redirect"],
        format!("https://app.prolific.com/submissions/complete?cc={declined_code}")
    );
    assert_eq!(server.consent(alice, true), 409, "a decline stands");
    assert_eq!(server.answer(alice, 0, "accept"), 409);

    // Bob agrees and answers every query, catch queries among them, which the page cannot
    // tell apart: each answer but the last can be taken back once, its query comes back, and
    // the query after it is not there before it is shown.
    assert_eq!(server.answer(bob, 0, "accept"), 409, "not before consent");
    assert_eq!(server.consent(bob, true), 200);
    let mut shown = Vec::new();
    let mut undone = Vec::new();
    loop {
        let state = server.wait_until(bob, "a query or the end", |s| {
            s["status"] == "waiting" || s["status"] == "finished"
        });
        if let Some(previous) = shown.last().copied().filter(|p| !undone.contains(p)) {
            if state["status"] == "waiting" {
                assert_eq!(state["can_undo"], true, "{state}");
                assert_eq!(state["last_answered"], previous, "{state}");
                assert_eq!(
                    server
                        .post(bob, "undo", &format!(r#"{{"query_id": {previous}}}"#))
                        .0,
                    200
                );
                assert_eq!(
                    server
                        .post(bob, "undo", &format!(r#"{{"query_id": {previous}}}"#))
                        .0,
                    409,
                    "one undo before the next answer"
                );
                undone.push(previous);
                shown.pop();
                continue;
            }
        }
        if state["status"] == "finished" {
            assert_eq!(state["completion_code"], "DONE1234");
            assert_eq!(
                state["redirect"],
                "https://app.prolific.com/submissions/complete?cc=DONE1234"
            );
            break;
        }
        let id = state["query_id"].as_u64().expect("a query id");
        assert_eq!(state["queries_total"], 8, "6 queries and 2 catch queries");
        let (status, _) = request(
            server.addr,
            "GET",
            &format!("{bob}api/query/{id}.svg"),
            None,
        );
        assert_eq!(status, 200);
        let (status, _) = request(
            server.addr,
            "GET",
            &format!("{bob}api/query/{}.svg", id + 1),
            None,
        );
        assert_eq!(status, 404, "query {} is not shown yet", id + 1);
        assert_eq!(server.answer(bob, id, oracle_answer(&state)), 200);
        assert_eq!(server.answer(bob, id, "reject"), 409, "answered once");
        shown.push(id);
    }
    assert_eq!(
        undone,
        (0..7).collect::<Vec<u64>>(),
        "every answer but the last"
    );
    assert_eq!(
        shown,
        (0..8).collect::<Vec<u64>>(),
        "one id per place, in order"
    );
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
    assert_eq!(report["answers"], 6, "the learner's answers in effect");
    assert_eq!(report["catch_answers"], 2, "in effect");
    assert_eq!(report["undos"], 5, "the learner's 5 answers taken back");
    assert_eq!(
        report["flagged_answers"], 13,
        "every stored answer came sooner than 1000 s: the learner's 11, the 2 catch answers in \
         effect"
    );
    let csv = std::fs::read_to_string(out.join("answers.csv")).expect("answers.csv");
    let header = csv.lines().next().expect("a header");
    assert!(header.contains("external_id"), "{header}");
    assert!(csv.lines().skip(1).all(|l| l.contains("bbbb2222")), "{csv}");
    assert_eq!(
        csv.lines().filter(|l| l.contains(",catch,")).count(),
        2,
        "{csv}"
    );
    // Every place the page showed, once: the learner's answers in effect and the catch answers.
    let column = |name: &str| {
        header
            .split(',')
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let (kind, place, in_effect) = (column("kind"), column("place"), column("in_effect"));
    let mut places: Vec<u64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[kind] == "catch" || (f[kind] == "answer" && f[in_effect] == "true"))
        .map(|f| f[place].parse().expect("a place"))
        .collect();
    places.sort_unstable();
    assert_eq!(places, (0..8).collect::<Vec<u64>>(), "{csv}");
    // The catch queries never reached the learner: its run replays from its own six answers.
    let session = created["participants"][1]["sessions"][0]["run_dir"]
        .as_str()
        .expect("run dir");
    let replayed = replay(session, &dir.path().join("replay"));
    assert_eq!(replayed["queries"], 6, "{replayed}");
    assert_eq!(replayed["replay"]["answers"], 6, "{replayed}");
    assert_eq!(replayed["replay"]["queries_checked"], true, "{replayed}");
}

#[test]
fn a_time_limit_closes_the_link_with_its_code() {
    let dir = tempfile::tempdir().expect("temp dir");
    let study = dir.path().join("study");
    // 1.2 s: enough to see the limit shown, short enough to pass in a test.
    let created = create_with(&study, "gem", 3, 1, &["--time-limit", "0.02"]);
    let link = &links(&created)[0];
    let server = StudyServer::start(&study);
    assert_eq!(
        server.state(link)["time_left_s"],
        Value::Null,
        "not before consent"
    );
    assert_eq!(server.consent(link, true), 200);
    let left = server.state(link)["time_left_s"]
        .as_f64()
        .expect("time left");
    assert!(left <= 2.0, "{left}");
    std::thread::sleep(Duration::from_millis(1500));
    let state = server.state(link);
    assert_eq!(state["status"], "timed_out");
    assert_eq!(
        state["completion_code"],
        created["completion_codes"]["timed_out"]
    );
    assert_eq!(
        state.get("redirect"),
        None,
        "no completion URL: no redirect"
    );
    assert_eq!(server.answer(link, 0, "accept"), 409);
}

#[test]
fn a_study_that_makes_no_sense_is_refused_and_leaves_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("study");
    for (option, value, says) in [
        ("--completion-url", "ftp://example.org/done", "http(s)"),
        ("--completion-url", "https:///done", "host"),
        ("--completion-url", "https://example.org/a b", "character"),
        ("--catch-rate", "1", "catch-rate"),
        ("--catch-rate", "-0.1", "catch-rate"),
        ("--catch-rate", "NaN", "catch-rate"),
        ("--completion-code", "won=ABC", "endings"),
        ("--time-limit", "0", "time-limit"),
    ] {
        let refused = gem(&[
            "study",
            "create",
            "task9",
            "--participants",
            "1",
            "--out",
            &out.to_string_lossy(),
            &format!("{option}={value}"),
        ]);
        let stderr = String::from_utf8_lossy(&refused.stderr);
        assert_eq!(refused.status.code(), Some(2), "{option} {value}: {stderr}");
        assert!(stderr.contains(says), "{option} {value}: {stderr}");
        assert!(!out.join("study.db").exists(), "{option} {value}");
    }
}

#[test]
fn behind_a_reverse_proxy_the_public_urls_host_and_page_are_this_servers() {
    let dir = tempfile::tempdir().expect("temp dir");
    let study = dir.path().join("study");
    let created = create(&study, "gem", 2, 2);
    let links = links(&created);
    let server = StudyServer::start_with(&study, &["--public-url", "https://study.example.org"]);
    let public = "study.example.org";
    let consent = |link: &str, origin: &str| {
        request_to(
            server.addr,
            public,
            "POST",
            &format!("{link}api/consent"),
            Some(r#"{"agree": true}"#),
            &[("Origin", origin)],
        )
        .0
    };
    assert_eq!(consent(&links[0], "https://evil.example"), 403);
    assert_eq!(
        consent(&links[0], "http://study.example.org"),
        403,
        "not the proxy's scheme"
    );
    assert_eq!(consent(&links[0], "https://study.example.org"), 200);
    let (status, _, _) = request_to(
        server.addr,
        "elsewhere.example.org",
        "GET",
        &format!("{}api/state", links[1]),
        None,
        &[],
    );
    assert_eq!(status, 421);
}

#[test]
fn a_link_opened_once_is_never_handed_out_by_the_join_url() {
    let dir = tempfile::tempdir().expect("temp dir");
    let study = dir.path().join("study");
    let created = create(&study, "gem", 2, 2);
    let links = links(&created);
    let join = created["join"].as_str().expect("a join path").to_string();
    let server = StudyServer::start(&study);
    // The researcher opens the first link (to try it, or to hand it to someone).
    assert_eq!(request(server.addr, "GET", &links[0], None).0, 200);
    let join_as = |pid: &str| {
        let (status, headers, _) = request_sending(
            server.addr,
            "GET",
            &format!("{join}?PROLIFIC_PID={pid}"),
            None,
            &[],
        );
        (status, location(&headers))
    };
    assert_eq!(join_as("first"), (303, Some(links[1].clone())));
    assert_eq!(join_as("second").0, 409, "the opened link is not free");
    assert_eq!(
        join_as("first"),
        (303, Some(links[1].clone())),
        "a returning ID"
    );
}

/// The PostgreSQL server of the tests (`GEM_TEST_DATABASE`; `scripts/test` starts one with
/// pg_virtualenv), or `None` outside CI when there is none.
fn test_database() -> Option<String> {
    match std::env::var("GEM_TEST_DATABASE") {
        Ok(url) => Some(url),
        Err(_) => {
            assert!(
                std::env::var("CI").as_deref() != Ok("true"),
                "CI runs the PostgreSQL tests: set GEM_TEST_DATABASE"
            );
            eprintln!("no GEM_TEST_DATABASE: the two-server test is not run");
            None
        }
    }
}

#[test]
fn two_servers_share_a_study_and_one_takes_over_when_the_other_is_killed() {
    let Some(url) = test_database() else { return };
    let dir = tempfile::tempdir().expect("a directory");
    let study = dir.path().join("study");
    let name = format!("two_servers_{}", std::process::id());
    let created = create_with(
        &study,
        "gem,request",
        3,
        2,
        &["--catch-rate", "0", "--database", &url, "--name", &name],
    );
    assert!(study.join("postgres-study.txt").is_file());
    assert!(
        !study.join("study.db").exists(),
        "the study is kept in PostgreSQL"
    );
    let [first, second] = <[String; 2]>::try_from(links(&created)).expect("two links");
    let a = StudyServer::start_with(&study, &["--database", &url]);
    let b = StudyServer::start_with(&study, &["--database", &url]);

    // Each participant is served by one server: the other says so and changes nothing.
    assert_eq!(a.consent(&first, true), 200);
    let (status, refused) = b.post(&first, "consent", r#"{"agree": true}"#);
    assert_eq!(status, 503, "{refused}");
    assert_eq!(b.consent(&second, true), 200);
    assert!(a.answer_next(&first));
    assert!(b.answer_next(&second));

    // Server A dies; B takes its participant over, from the answers in the database.
    a.kill();
    let state = b.wait_until(&first, "the first participant's next query on B", |s| {
        s["status"] == "waiting"
    });
    assert_eq!(state["answers_left"], 2, "{state}");
    while b.answer_next(&first) {}
    while b.answer_next(&second) {}
    drop(b);

    let report = gem(&[
        "study",
        "report",
        &study.to_string_lossy(),
        "--database",
        &url,
        "--json",
    ]);
    let counts = json_of(&report);
    // 2 participants × 2 sessions × 3 queries, each stored once.
    assert_eq!(counts["answers_stored"], 12, "{counts}");
    assert_eq!(counts["answers"], 12, "{counts}");
    assert_eq!(counts["sessions_finished"], 4, "{counts}");
    let status = json_of(&gem(&[
        "study",
        "status",
        &study.to_string_lossy(),
        "--database",
        &url,
        "--json",
    ]));
    assert_eq!(status["finished"], 2, "{status}");

    // A second study of the same name in the same database is refused.
    let other = dir.path().join("other");
    let create_other = |database: &str| {
        gem(&[
            "study",
            "create",
            "task9",
            "--participants",
            "1",
            "--out",
            &other.to_string_lossy(),
            "--database",
            database,
            "--name",
            &name,
        ])
    };
    assert_bad_input(&create_other(&url), "already");
    // A database that cannot be reached: a clear error, its password not shown, nothing made.
    let unreachable = create_other("postgres://gem:secret@127.0.0.1:1/none?connect_timeout=2");
    assert_bad_input(&unreachable, "cannot reach the database");
    assert!(!String::from_utf8_lossy(&unreachable.stderr).contains("secret"));
    assert!(!other.exists(), "a refused create leaves nothing");
    drop_study(&url, &name);
}

/// Drops a test's study from the test database.
fn drop_study(url: &str, name: &str) {
    let mut client = postgres::Client::connect(url, postgres::NoTls).expect("the test database");
    client
        .batch_execute(&format!("DROP SCHEMA IF EXISTS \"gem_{name}\" CASCADE"))
        .expect("the study dropped");
}

#[test]
fn study_create_warns_of_the_tuning_flags_each_method_has_no_use_for() {
    let dir = tempfile::tempdir().expect("temp dir");
    let study = dir.path().join("study");
    let created = gem(&[
        "study",
        "create",
        "task9",
        "--methods",
        "gem,request",
        "--participants",
        "1",
        "--mairl-steps",
        "3000",
        "--finetune-steps",
        "50",
        "--out",
        &study.to_string_lossy(),
    ]);
    assert!(created.status.success(), "{created:?}");
    let stderr = String::from_utf8_lossy(&created.stderr);
    assert!(
        stderr.contains("warning: `gem` has no use for --mairl-steps, --finetune-steps:"),
        "{stderr}"
    );
    assert!(
        stderr.contains("warning: `request` has no use for --mairl-steps:"),
        "{stderr}"
    );
}
