//! The HTTP side: the page (HTML, JS and CSS compiled into the binary) and the JSON API it
//! uses, which a script can use too.
//!
//! | route | does |
//! |---|---|
//! | `GET /` | the page |
//! | `GET /api/info` | the task, method, annotator and demonstration length |
//! | `GET /api/state` | `status` (`thinking`, `waiting`, `done`), `query_id`, `iteration`, `queries_total`, `accepted`, `state`, … |
//! | `GET /api/query/{id}.svg` | the picture of a query (waiting or answered) |
//! | `POST /api/answer` | `{"query_id": k, "answer": "accept" \| "reject" \| "skip"}` |
//! | `POST /api/undo` | `{"query_id": k}`: take back the last answer (to query k) |
//! | `GET /api/demo/{first.svg, last.svg, animation.gif}` | the demonstration |
//! | `GET /api/result/{graph.svg, test<i>.svg}` | the outcome, once done |
//!
//! `POST /api/answer` and `POST /api/undo` refuse a request whose `Origin` header names another
//! site than this server (403): another page open in the annotator's browser must not be able
//! to answer. A request without an `Origin` (a script, `curl`) is taken.

use super::pictures::{self, DemoPictures};
use super::session::{Refusal, Session};
use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use gem_learn::oracle::Answer;
use serde_json::{json, Value};
use std::net::{IpAddr, SocketAddr};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use watchmove::render::Frame;
use watchmove::Scenario;

const INDEX_HTML: &str = include_str!("page/index.html");
const APP_JS: &str = include_str!("page/app.js");
const STYLE_CSS: &str = include_str!("page/style.css");

/// What the handlers share with each other and with the learner thread.
pub struct Shared {
    /// The session; every change of it goes through this lock.
    pub session: Mutex<Session>,
    /// The task's objects and room, for pictures.
    pub scenario: Scenario,
    /// The demonstration's pictures.
    pub demo: DemoPictures,
    /// `GET /api/info`.
    pub info: Value,
    /// The origins whose pages may post answers.
    pub origins: Origins,
}

/// The origins of this server's own page: `http://HOST:PORT` with the port it listens on and a
/// host that reaches it — the address it is bound to, a loopback address or `localhost` (any
/// IP address when bound to all of them). Host names other than `localhost` are refused, so
/// that a page elsewhere cannot pass for this one by pointing its own name at this machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Origins {
    local: SocketAddr,
}

impl Origins {
    /// The origins of a server listening on `local`.
    pub fn of(local: SocketAddr) -> Self {
        Origins { local }
    }

    /// Whether a page of `origin` (an `Origin` header's value) is this server's own.
    pub fn allows(&self, origin: &str) -> bool {
        let Some(authority) = origin.strip_prefix("http://") else {
            return false;
        };
        let Some((host, port)) = authority.rsplit_once(':') else {
            return false;
        };
        if port.parse::<u16>().ok() != Some(self.local.port()) {
            return false;
        }
        let host = host
            .strip_prefix('[')
            .and_then(|h| h.strip_suffix(']'))
            .unwrap_or(host);
        if host.eq_ignore_ascii_case("localhost") {
            return true;
        }
        match host.parse::<IpAddr>() {
            Ok(ip) => ip.is_loopback() || ip == self.local.ip() || self.local.ip().is_unspecified(),
            Err(_) => false,
        }
    }
}

impl Shared {
    /// The session. A handler that panicked while holding the lock left it consistent (every
    /// change is a single assignment after the log is written), so poisoning is ignored.
    pub fn session(&self) -> MutexGuard<'_, Session> {
        self.session.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The routes of the page and the API.
pub fn router(shared: Arc<Shared>) -> Router {
    Router::new()
        .route("/", get(|| async { html(INDEX_HTML) }))
        .route(
            "/app.js",
            get(|| async { with_type("text/javascript; charset=utf-8", APP_JS) }),
        )
        .route(
            "/style.css",
            get(|| async { with_type("text/css; charset=utf-8", STYLE_CSS) }),
        )
        .route("/api/info", get(info))
        .route("/api/state", get(state))
        .route("/api/query/{file}", get(query_picture))
        .route("/api/answer", post(answer))
        .route("/api/undo", post(undo))
        .route("/api/demo/{file}", get(demo_file))
        .route("/api/result/{file}", get(result_file))
        .fallback(|| async { error(StatusCode::NOT_FOUND, "no such page".into()) })
        .with_state(shared)
}

fn html(body: &'static str) -> Response {
    with_type("text/html; charset=utf-8", body)
}

fn with_type(content_type: &'static str, body: impl IntoResponse) -> Response {
    let mut response = body.into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    // The session changes under the page: never let a browser reuse an old answer.
    headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    response
}

fn svg(body: String) -> Response {
    with_type("image/svg+xml", body)
}

fn error(status: StatusCode, message: String) -> Response {
    (status, Json(json!({ "error": message }))).into_response()
}

fn not_found(what: &str) -> Response {
    error(StatusCode::NOT_FOUND, format!("no {what}"))
}

async fn info(State(shared): State<Arc<Shared>>) -> Response {
    with_type("application/json", Json(shared.info.clone()))
}

async fn state(State(shared): State<Arc<Shared>>) -> Response {
    let status = shared.session().status();
    with_type("application/json", Json(status))
}

/// `{id}.svg`: the picture of a waiting or an answered query.
async fn query_picture(State(shared): State<Arc<Shared>>, Path(file): Path<String>) -> Response {
    let Some(query_id) = file
        .strip_suffix(".svg")
        .and_then(|id| id.parse::<usize>().ok())
    else {
        return not_found("such picture (ask for /api/query/<id>.svg)");
    };
    let found = {
        let mut session = shared.session();
        session.mark_shown(query_id);
        session.query_state(query_id)
    };
    let Some((query_state, answer)) = found else {
        return not_found(&format!("query {query_id} (not asked yet)"));
    };
    let verdict = answer.and_then(|a| match a {
        Answer::Accept => Some(Frame::Accepted),
        Answer::Reject => Some(Frame::Rejected),
        Answer::Skip => None,
    });
    match pictures::query_svg(&shared.scenario, &query_state, verdict) {
        Ok(body) => svg(body),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")),
    }
}

/// The body of `POST /api/answer`, checked: a JSON object with a non-negative integer
/// `query_id` and an `answer` of `accept`, `reject` or `skip`.
fn parse_answer(body: &[u8]) -> Result<(usize, Answer), String> {
    let value: Value =
        serde_json::from_slice(body).map_err(|e| format!("the body is not JSON: {e}"))?;
    let query_id = value
        .get("query_id")
        .and_then(Value::as_u64)
        .and_then(|id| usize::try_from(id).ok())
        .ok_or("`query_id` must be a non-negative integer")?;
    let answer = match value.get("answer").and_then(Value::as_str) {
        Some("accept") => Answer::Accept,
        Some("reject") => Answer::Reject,
        Some("skip") => Answer::Skip,
        Some(other) => {
            return Err(format!(
                "unknown answer {other:?} (expected accept, reject or skip)"
            ))
        }
        None => return Err("`answer` must be \"accept\", \"reject\" or \"skip\"".into()),
    };
    Ok((query_id, answer))
}

/// The refusal of a request from another site's page, if it is one.
fn foreign(shared: &Shared, headers: &HeaderMap) -> Option<Response> {
    let origin = headers.get(header::ORIGIN)?;
    let own = origin.to_str().is_ok_and(|o| shared.origins.allows(o));
    (!own).then(|| {
        error(
            StatusCode::FORBIDDEN,
            "answers are taken only from this server's own page".into(),
        )
    })
}

/// The HTTP response to a session's refusal.
fn refused(refusal: Refusal) -> Response {
    match refusal {
        Refusal::Storage(_) => error(StatusCode::INTERNAL_SERVER_ERROR, refusal.to_string()),
        _ => error(StatusCode::CONFLICT, refusal.to_string()),
    }
}

async fn answer(State(shared): State<Arc<Shared>>, headers: HeaderMap, body: Bytes) -> Response {
    if let Some(refusal) = foreign(&shared, &headers) {
        return refusal;
    }
    let (query_id, answer) = match parse_answer(&body) {
        Ok(parsed) => parsed,
        Err(message) => return error(StatusCode::BAD_REQUEST, message),
    };
    // Logging syncs the disk: keep it off the async workers.
    let submitted = {
        let shared = Arc::clone(&shared);
        tokio::task::spawn_blocking(move || shared.session().submit(query_id, answer)).await
    };
    match submitted {
        Ok(Ok(())) => with_type(
            "application/json",
            Json(json!({ "ok": true, "query_id": query_id, "answer": answer.name() })),
        ),
        Ok(Err(refusal)) => refused(refusal),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}

/// The body of `POST /api/undo`, checked: a JSON object with a non-negative integer
/// `query_id`, the query whose answer is taken back.
fn parse_undo(body: &[u8]) -> Result<usize, String> {
    let value: Value =
        serde_json::from_slice(body).map_err(|e| format!("the body is not JSON: {e}"))?;
    value
        .get("query_id")
        .and_then(Value::as_u64)
        .and_then(|id| usize::try_from(id).ok())
        .ok_or_else(|| "`query_id` must be a non-negative integer".into())
}

async fn undo(State(shared): State<Arc<Shared>>, headers: HeaderMap, body: Bytes) -> Response {
    if let Some(refusal) = foreign(&shared, &headers) {
        return refusal;
    }
    let query_id = match parse_undo(&body) {
        Ok(id) => id,
        Err(message) => return error(StatusCode::BAD_REQUEST, message),
    };
    let undone = {
        let shared = Arc::clone(&shared);
        tokio::task::spawn_blocking(move || shared.session().undo(query_id)).await
    };
    match undone {
        Ok(Ok(())) => with_type(
            "application/json",
            Json(json!({ "ok": true, "undone": query_id })),
        ),
        Ok(Err(refusal)) => refused(refusal),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}

async fn demo_file(State(shared): State<Arc<Shared>>, Path(file): Path<String>) -> Response {
    let demo = &shared.demo;
    match file.as_str() {
        "first.svg" => svg(demo.first_svg.clone()),
        "last.svg" => svg(demo.last_svg.clone()),
        "animation.gif" => with_type("image/gif", demo.gif.clone()),
        _ => not_found("such demonstration picture"),
    }
}

async fn result_file(State(shared): State<Arc<Shared>>, Path(file): Path<String>) -> Response {
    let session = shared.session();
    let Some(outcome) = session.outcome() else {
        return error(
            StatusCode::NOT_FOUND,
            "the session is not over yet: no result".into(),
        );
    };
    let picture = match file.as_str() {
        "graph.svg" => outcome.graph_svg.clone(),
        _ => file
            .strip_prefix("test")
            .and_then(|rest| rest.strip_suffix(".svg"))
            .and_then(|i| i.parse::<usize>().ok())
            .and_then(|i| outcome.test_svgs.get(i).cloned()),
    };
    match picture {
        Some(body) => svg(body),
        None => not_found("such result picture"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_servers_own_page_is_an_allowed_origin() {
        let loopback = Origins::of("127.0.0.1:8080".parse().expect("address"));
        for own in [
            "http://127.0.0.1:8080",
            "http://localhost:8080",
            "http://LOCALHOST:8080",
            "http://[::1]:8080",
        ] {
            assert!(loopback.allows(own), "{own}");
        }
        for other in [
            "http://127.0.0.1:8081",
            "https://127.0.0.1:8080",
            "http://evil.example:8080",
            "http://10.0.0.5:8080",
            "null",
            "http://127.0.0.1",
            "",
        ] {
            assert!(!loopback.allows(other), "{other}");
        }
        let everywhere = Origins::of("0.0.0.0:9000".parse().expect("address"));
        assert!(everywhere.allows("http://10.0.0.5:9000"));
        assert!(!everywhere.allows("http://attacker.example:9000"));
        let one = Origins::of("192.168.1.4:9000".parse().expect("address"));
        assert!(one.allows("http://192.168.1.4:9000") && !one.allows("http://192.168.1.5:9000"));
    }

    #[test]
    fn answer_bodies_are_checked() {
        assert_eq!(
            parse_answer(br#"{"query_id": 3, "answer": "skip"}"#),
            Ok((3, Answer::Skip))
        );
        for (body, fragment) in [
            (&b"{"[..], "not JSON"),
            (br#"{"answer": "accept"}"#, "query_id"),
            (br#"{"query_id": -1, "answer": "accept"}"#, "query_id"),
            (br#"{"query_id": "2", "answer": "accept"}"#, "query_id"),
            (br#"{"query_id": 2, "answer": "maybe"}"#, "unknown answer"),
            (br#"{"query_id": 2}"#, "`answer`"),
            (br#"[2, "accept"]"#, "query_id"),
        ] {
            let message = parse_answer(body).expect_err("refused");
            assert!(message.contains(fragment), "{message}");
        }
    }
}
