//! `gem serve` end to end in a real headless Chromium, driven over WebDriver by a client of a
//! few lines: load the page, answer queries by clicking and by key, check the page's end and
//! the answers log.
//!
//! Needs Debian's `chromium` and `chromium-driver` (`.ci/run` installs them). Without them the
//! test prints why and passes, except under CI (`CI=true`), where it fails. Paths can be set
//! with `GEM_CHROMIUM` and `GEM_CHROMEDRIVER`. With `GEM_SERVE_SCREENSHOT=FILE.png` it also
//! saves a screenshot of the page showing the first query (docs/images/serve_page.png).

mod serve_support;

use serde_json::{json, Value};
use serve_support::study::{self, StudyServer};
use serve_support::{oracle_answer, request, Server, PATIENCE};
use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The W3C WebDriver key of an element reference.
const ELEMENT_KEY: &str = "element-6066-11e4-a52e-4f735466cecf";

/// A program from an environment variable, else the first of `names` found on the `PATH`.
fn find_program(variable: &str, names: &[&str]) -> Option<PathBuf> {
    if let Some(path) = std::env::var_os(variable) {
        return Some(PathBuf::from(path)).filter(|p| p.is_file());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|dir| names.iter().map(move |name| dir.join(name)))
        .find(|candidate| candidate.is_file())
}

/// A chromedriver process and one browser session in it; both end when dropped.
struct Browser {
    driver: Child,
    addr: SocketAddr,
    session: String,
}

impl Browser {
    fn start(chromium: &Path, chromedriver: &Path) -> Browser {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let driver = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let addr: SocketAddr = ([127, 0, 0, 1], port).into();
        let deadline = Instant::now() + PATIENCE;
        while std::net::TcpStream::connect(addr).is_err() {
            assert!(Instant::now() < deadline, "chromedriver does not listen");
            std::thread::sleep(Duration::from_millis(50));
        }
        let mut browser = Browser {
            driver,
            addr,
            session: String::new(),
        };
        let capabilities = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": chromium,
                "args": ["--headless=new", "--no-sandbox", "--disable-gpu",
                         "--disable-dev-shm-usage", "--window-size=1280,1000"],
            },
        }}});
        let created = browser.call("POST", "/session", Some(capabilities));
        browser.session = created["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no browser session: {created}"))
            .to_string();
        browser
    }

    /// One WebDriver command; returns its `value`.
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let body = body.map(|b| b.to_string());
        let (status, text) = request(self.addr, method, path, body.as_deref());
        let value: Value = serde_json::from_str(&text).expect("WebDriver answers JSON");
        assert_eq!(status, 200, "{method} {path}: {value}");
        value["value"].clone()
    }

    /// A command on this session.
    fn session_call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        self.call(method, &format!("/session/{}{path}", self.session), body)
    }

    fn open(&self, url: &str) {
        self.session_call("POST", "/url", Some(json!({ "url": url })));
    }

    fn element(&self, css: &str) -> String {
        let found = self.session_call(
            "POST",
            "/element",
            Some(json!({"using": "css selector", "value": css})),
        );
        found[ELEMENT_KEY]
            .as_str()
            .expect("an element reference")
            .to_string()
    }

    fn click(&self, css: &str) {
        let id = self.element(css);
        self.session_call("POST", &format!("/element/{id}/click"), Some(json!({})));
    }

    /// Types one key on the page, as a person would.
    fn press(&self, key: &str) {
        let actions = json!({"actions": [{"type": "key", "id": "keyboard", "actions": [
            {"type": "keyDown", "value": key}, {"type": "keyUp", "value": key}]}]});
        self.session_call("POST", "/actions", Some(actions));
    }

    /// The value of a JavaScript expression on the page.
    fn eval(&self, expression: &str) -> Value {
        let script = format!("return {expression};");
        self.session_call(
            "POST",
            "/execute/sync",
            Some(json!({"script": script, "args": []})),
        )
    }

    /// Polls `expression` until it is `true`.
    fn wait_for(&self, what: &str, expression: &str) {
        let deadline = Instant::now() + PATIENCE;
        while self.eval(expression) != Value::Bool(true) {
            assert!(Instant::now() < deadline, "the page never showed {what}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Waits until query `query_id` is on screen with its buttons enabled.
    fn wait_for_query(&self, query_id: u64) {
        self.wait_for(
            &format!("query {query_id}"),
            &format!(
                "document.getElementById('query').getAttribute('src') === 'api/query/{query_id}.svg' \
                 && !document.getElementById('accept').disabled"
            ),
        );
    }

    fn screenshot(&self, path: &Path) {
        let encoded = self.session_call("GET", "/screenshot", None);
        let png = decode_base64(encoded.as_str().expect("base64 text"));
        std::fs::write(path, png).expect("write the screenshot");
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let path = format!("/session/{}", self.session);
            let _ = request(self.addr, "DELETE", &path, None);
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

/// Standard base64 (WebDriver's screenshots), without validation beyond the alphabet.
fn decode_base64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let digits: Vec<u8> = text
        .bytes()
        .filter(|c| !c.is_ascii_whitespace() && *c != b'=')
        .map(value)
        .collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for group in digits.chunks(4) {
        let bits = group
            .iter()
            .enumerate()
            .fold(0u32, |acc, (i, &d)| acc | u32::from(d) << (18 - 6 * i));
        out.extend(bits.to_be_bytes()[1..group.len()].iter());
    }
    out
}

/// Chromium and chromedriver, or `None` (with why) where they are missing and that is allowed.
fn browser_programs() -> Option<(PathBuf, PathBuf)> {
    let chromium = find_program(
        "GEM_CHROMIUM",
        &["chromium", "chromium-browser", "google-chrome"],
    );
    let chromedriver = find_program("GEM_CHROMEDRIVER", &["chromedriver"]);
    let (Some(chromium), Some(chromedriver)) = (chromium, chromedriver) else {
        let message = "chromium or chromedriver not found: install Debian's `chromium` and \
                       `chromium-driver` (or set GEM_CHROMIUM / GEM_CHROMEDRIVER)";
        assert!(std::env::var("CI").as_deref() != Ok("true"), "{message}");
        println!("skipping the browser test: {message}");
        return None;
    };
    Some((chromium, chromedriver))
}

#[test]
fn a_person_answers_in_a_real_browser() {
    let Some((chromium, chromedriver)) = browser_programs() else {
        return;
    };
    let runs = tempfile::tempdir().expect("temp dir");
    let server = Server::start(runs.path(), "browser");
    let browser = Browser::start(&chromium, &chromedriver);
    browser.open(&server.url());

    // Query 1: a double click on the oracle's button; the page sends one answer.
    browser.wait_for_query(0);
    browser.wait_for(
        "the demonstration",
        "document.getElementById('demo-animation').naturalWidth > 0",
    );
    let progress = browser.eval("document.getElementById('progress-text').textContent");
    assert_eq!(progress, "query 1 of 3 · 0 accepted so far");
    if let Some(path) = std::env::var_os("GEM_SERVE_SCREENSHOT") {
        browser.screenshot(Path::new(&path));
    }
    let first = oracle_answer(&server.state());
    browser.click(&format!("#{first}"));
    let _ = browser.eval(&format!("document.getElementById('{first}').click()"));

    // Query 2: the oracle's key.
    browser.wait_for_query(1);
    assert_eq!(server.answers().len(), 1, "the double click answered twice");
    let second = oracle_answer(&server.state());
    browser.press(if second == "accept" { "y" } else { "n" });

    // Query 3 on screen: the second answer taken back by its key, and given again.
    browser.wait_for_query(2);
    browser.wait_for(
        "the undo button",
        "!document.getElementById('undo').disabled",
    );
    let pace = browser.eval("document.getElementById('pace').textContent");
    assert!(
        pace.as_str()
            .is_some_and(|p| p.starts_with("1 answer left")),
        "{pace}"
    );
    browser.press("u");
    browser.wait_for(
        "query 2 again",
        "document.getElementById('query').getAttribute('src') === 'api/query/1.svg' \
         && !document.getElementById('accept').disabled \
         && document.getElementById('undo').disabled",
    );
    browser.press(if second == "accept" { "y" } else { "n" });

    // Query 3: skipped by the button.
    browser.wait_for_query(2);
    browser.click("#skip");

    browser.wait_for(
        "the learned goal",
        "!document.getElementById('result').hidden \
         && document.querySelector('#tests img') !== null \
         && document.querySelector('#tests img').naturalWidth > 0 \
         && document.getElementById('graph').naturalWidth > 0",
    );
    let progress = browser.eval("document.getElementById('progress-text').textContent");
    let accepted = [first, second].iter().filter(|a| **a == "accept").count();
    assert_eq!(
        progress,
        format!("all 3 queries answered · {accepted} accepted")
    );
    let graph_text = browser.eval("document.getElementById('graph-text').textContent");
    assert!(
        graph_text
            .as_str()
            .expect("text")
            .starts_with("inferred graph {"),
        "{graph_text}"
    );
    assert_eq!(
        browser.eval("document.getElementById('legend').children.length"),
        4
    );

    let log = server.answers();
    let undos: Vec<&Value> = log
        .iter()
        .filter(|line| line.get("undo").is_some())
        .collect();
    assert_eq!(undos.len(), 1, "the undo is logged");
    assert_eq!(undos[0]["undo"], 1);
    let log: Vec<&Value> = log
        .iter()
        .filter(|line| line.get("answer").is_some())
        .collect();
    let answers: Vec<&str> = log
        .iter()
        .map(|line| line["answer"].as_str().expect("answer"))
        .collect();
    assert_eq!(answers, [first, second, second, "skip"]);
    assert!(log.iter().all(|line| line["annotator"] == "browser"));
    // The page reports how long each query was on screen: shown_at lies between when the
    // query was ready and when it was answered.
    for line in &log {
        let time = |name: &str| {
            line[name]
                .as_str()
                .unwrap_or_else(|| panic!("{name}: {line}"))
        };
        let (ready, shown, answered) = (time("ready_at"), time("shown_at"), time("answered_at"));
        assert!(ready <= shown && shown <= answered, "{line}");
    }
}

/// A stand-in for a recruiting platform's completion page: answers every request with a short
/// page and keeps the request lines it got. Ends with the test.
struct Platform {
    addr: SocketAddr,
    requests: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl Platform {
    fn start() -> Platform {
        use std::io::{BufRead, BufReader, Write};
        let listener = TcpListener::bind("127.0.0.1:0").expect("a free port");
        let addr = listener.local_addr().expect("an address");
        let requests = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let seen = std::sync::Arc::clone(&requests);
        std::thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                let mut reader = BufReader::new(&stream);
                let mut line = String::new();
                if reader.read_line(&mut line).is_err() {
                    continue;
                }
                seen.lock().expect("the list").push(line.trim().to_string());
                let body = "<!doctype html><title>platform</title><p>submission received</p>";
                let _ = write!(
                    &stream,
                    "HTTP/1.1 200 OK\r\ncontent-type: text/html\r\ncontent-length: {}\r\n\
                     connection: close\r\n\r\n{body}",
                    body.len()
                );
            }
        });
        Platform { addr, requests }
    }

    fn requests(&self) -> Vec<String> {
        self.requests.lock().expect("the list").clone()
    }
}

/// A study made for a browser walk: two participants of task 9, `methods` × `queries`, catch
/// queries at `catch_rate`, the completion URL this `platform`'s.
fn browser_study(dir: &Path, methods: &str, queries: usize, platform: &Platform) -> Value {
    let url = format!("http://{}/submissions/complete?cc={{code}}", platform.addr);
    study::create_with(
        dir,
        methods,
        queries,
        2,
        &["--catch-rate", "0.25", "--completion-url", &url],
    )
}

/// Joins as a Prolific participant would, from the study's shared URL: the browser lands on a
/// personal link. Returns that link (its path).
fn join_in_browser(browser: &Browser, server: &StudyServer, created: &Value, pid: &str) -> String {
    let join = created["join"].as_str().expect("a join path");
    browser.open(&format!(
        "http://{}{join}?PROLIFIC_PID={pid}&STUDY_ID=study1&SESSION_ID=attempt1",
        server.addr
    ));
    browser.wait_for(
        "the consent form",
        "!document.getElementById('intro').hidden \
         && document.getElementById('intro-text').textContent.includes('Welcome') \
         && document.getElementById('consent-text').textContent.includes('Consent')",
    );
    let url = browser.eval("location.pathname");
    let link = url.as_str().expect("a path").to_string();
    assert!(study::links(created).contains(&link), "{link}");
    assert_eq!(server.state(&link)["status"], "consent");
    link
}

/// A participant from a recruiting platform, walked in a real browser: the shared join URL
/// with a `PROLIFIC_PID`, the intro and the consent form, every session's demonstration seen
/// loaded, every query (catch queries among them) answered by clicking, the page between the
/// sessions, and at the end the redirect to the platform with the completion code.
#[test]
fn a_prolific_participant_walks_a_study_in_a_real_browser() {
    let Some((chromium, chromedriver)) = browser_programs() else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let platform = Platform::start();
    let created = browser_study(dir.path(), "gem,request", 3, &platform);
    let code = created["completion_codes"]["completed"]
        .as_str()
        .expect("a code")
        .to_string();
    let server = StudyServer::start(dir.path());
    let browser = Browser::start(&chromium, &chromedriver);
    let link = join_in_browser(&browser, &server, &created, "5f0c9d8e7b6a5f4e3d2c1b0a");
    // With GEM_STUDY_SCREENSHOTS=DIR, the pages a participant sees, for docs/study.md.
    let shots = std::env::var_os("GEM_STUDY_SCREENSHOTS").map(PathBuf::from);
    let shoot = |name: &str| {
        if let Some(dir) = &shots {
            let _ = browser.eval("window.scrollTo(0, 0)");
            browser.screenshot(&dir.join(format!("study_{name}.png")));
        }
    };
    shoot("intro");
    browser.click("#agree");
    let mut answered = 0;
    for session in 1..=2 {
        browser.wait_for(
            &format!("session {session}"),
            &format!("document.getElementById('session').textContent === 'session {session} of 2'"),
        );
        // The demonstration is on the page, loaded: no broken picture.
        browser.wait_for(
            "the demonstration, loaded",
            "['demo-first', 'demo-animation', 'demo-last'].every(id => \
             document.getElementById(id).complete && document.getElementById(id).naturalWidth > 0)",
        );
        let total = server.state(&link)["queries_total"]
            .as_u64()
            .expect("a total");
        assert_eq!(total, 4, "3 queries and a catch query");
        for query in 0..total {
            browser.wait_for_query(query);
            let state = server.state(&link);
            assert_eq!(state["session"]["number"], session);
            if session == 1 && query == 1 {
                shoot("query");
            }
            let progress = browser.eval("document.getElementById('progress-text').textContent");
            let progress = progress.as_str().expect("text");
            assert!(
                progress.starts_with(&format!(
                    "session {session} of 2 · query {} of 4",
                    query + 1
                )),
                "{progress}"
            );
            browser.click(&format!("#{}", oracle_answer(&state)));
            answered += 1;
            browser.wait_for(
                "the answer to be taken",
                &format!(
                    "document.getElementById('accept').disabled \
                     || document.getElementById('query').getAttribute('src') !== 'api/query/{query}.svg'"
                ),
            );
        }
        if session == 1 {
            browser.wait_for(
                "the page between the sessions",
                "!document.getElementById('between').hidden \
                 && document.getElementById('ask').hidden \
                 && document.getElementById('between-title').textContent === 'Session 1 of 2 is done'",
            );
            shoot("between");
            browser.click("#continue");
        }
    }
    assert_eq!(answered, 8);
    browser.wait_for(
        "the completion code",
        &format!(
            "location.pathname !== '{link}' \
             || document.getElementById('completion-code').textContent === '{code}'"
        ),
    );
    if location_is(&browser, &link) {
        shoot("end");
    }
    let redirect = format!("http://{}/submissions/complete?cc={code}", platform.addr);
    browser.wait_for(
        "the redirect to the platform",
        &format!("location.href === '{redirect}'"),
    );
    let completions: Vec<String> = platform
        .requests()
        .into_iter()
        .filter(|r| r.contains("/submissions/"))
        .collect();
    assert_eq!(
        completions,
        [format!("GET /submissions/complete?cc={code} HTTP/1.1")]
    );
    let state = server.state(&link);
    assert_eq!(state["status"], "finished");
    assert_eq!(state["completion_code"], code.as_str());
    let status = study::json_of(&study::gem(&[
        "study",
        "status",
        &dir.path().to_string_lossy(),
        "--json",
    ]));
    assert_eq!(status["answers_stored"], 6, "the learners' answers");
    assert_eq!(status["finished"], 1);
}

/// Whether the browser still shows the page at `path`.
fn location_is(browser: &Browser, path: &str) -> bool {
    browser.eval("location.pathname").as_str() == Some(path)
}

/// A participant who declines the consent form leaves with the declined code, and nothing
/// of theirs starts.
#[test]
fn a_participant_who_declines_leaves_with_the_declined_code() {
    let Some((chromium, chromedriver)) = browser_programs() else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let platform = Platform::start();
    let created = browser_study(dir.path(), "gem", 3, &platform);
    let code = created["completion_codes"]["declined"]
        .as_str()
        .expect("a code")
        .to_string();
    let server = StudyServer::start(dir.path());
    let browser = Browser::start(&chromium, &chromedriver);
    let link = join_in_browser(&browser, &server, &created, "decliner01");
    browser.click("#decline");
    browser.wait_for(
        "the declined code",
        &format!(
            "location.pathname !== '{link}' \
             || (!document.getElementById('end').hidden \
                 && document.getElementById('completion-code').textContent === '{code}')"
        ),
    );
    let redirect = format!("http://{}/submissions/complete?cc={code}", platform.addr);
    browser.wait_for(
        "the redirect to the platform",
        &format!("location.href === '{redirect}'"),
    );
    let state = server.state(&link);
    assert_eq!(state["status"], "declined");
    assert_eq!(state["completion_code"], code.as_str());
    assert_eq!(server.answer(&link, 0, "accept"), 409);
}

#[test]
fn base64_decodes() {
    assert_eq!(decode_base64("aGVsbG8="), b"hello");
    assert_eq!(decode_base64("aGVsbG8hIQ=="), b"hello!!");
    assert_eq!(decode_base64("YWJj"), b"abc");
}
