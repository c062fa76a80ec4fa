//! The HTTP side: the page (HTML, JS and CSS compiled into the binary) and the JSON API it
//! uses, which a script can use too.
//!
//! The routes under `gem serve`'s `/` (a study's are the same under each participant's link,
//! `/p/<token>/`):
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
//! Every route first checks the request's `Host` (see [`super::hosts`]): none is 400, one that
//! is not this server's is 421 Misdirected Request, so that a DNS-rebinding page reads nothing.
//! Every `POST` (an answer, an undo, a study's consent) then is refused when its `Origin` is
//! not this server's page under that host (403): another page open in the annotator's browser
//! must not be able to answer. A request without an `Origin` (a script, `curl`) is taken. No
//! `GET` changes anything but a study's join URL, which hands out a link.

use super::hosts::Hosts;
use super::pictures::{self, DemoPictures};
use super::session::{Refusal, Session};
use axum::body::Bytes;
use axum::extract::connect_info::{ConnectInfo, Connected};
use axum::extract::{Path, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::serve::IncomingStream;
use axum::{Extension, Json, Router};
use gem_learn::oracle::Answer;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::net::{IpAddr, Ipv4Addr};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;
use watchmove::render::Frame;
use watchmove::Scenario;

const INDEX_HTML: &str = include_str!("page/index.html");
const APP_JS: &str = include_str!("page/app.js");
const STYLE_CSS: &str = include_str!("page/style.css");

/// What the page's handlers need of whatever serves it: `gem serve`'s one session, or the
/// current session of a study's participant. The handlers are the same for both.
pub trait Page: Send + Sync + 'static {
    /// The session on screen; every change of it goes through this lock.
    fn session(&self) -> MutexGuard<'_, Session>;
    /// The task's objects and room, for pictures.
    fn scenario(&self) -> &Scenario;
    /// The demonstration's pictures, once they are ready.
    fn demo(&self) -> Option<Arc<DemoPictures>>;
    /// `GET api/info`.
    fn info(&self) -> Value;
    /// `GET api/state`.
    fn state(&self) -> Value {
        self.session().status()
    }
    /// The state of the query the page calls `id`, and its answer once given.
    fn query_state(&self, id: usize) -> Option<(watchmove::State, Option<Answer>)> {
        self.session().query_state(id)
    }
    /// `POST api/answer` to the query the page calls `id`: whether the learner has a new
    /// answer to take up.
    fn submit(
        &self,
        id: usize,
        answer: Answer,
        shown_for: Option<Duration>,
    ) -> Result<bool, Refusal> {
        self.session().submit(id, answer, shown_for).map(|()| true)
    }
    /// `POST api/undo` of the answer to the query the page calls `id`.
    fn undo(&self, id: usize) -> Result<(), Refusal> {
        self.session().undo(id)
    }
    /// An answer or an undo was handed to the learner: let it run.
    fn wake(&self) {}
}

/// `gem serve`'s page: one session, its learner on a thread of its own.
pub struct Shared {
    /// The session; every change of it goes through this lock.
    pub session: Mutex<Session>,
    /// The task's objects and room, for pictures.
    pub scenario: Scenario,
    /// The demonstration's pictures.
    pub demo: Arc<DemoPictures>,
    /// `GET /api/info`.
    pub info: Value,
}

impl Page for Shared {
    fn session(&self) -> MutexGuard<'_, Session> {
        lock(&self.session)
    }

    fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    fn demo(&self) -> Option<Arc<DemoPictures>> {
        Some(Arc::clone(&self.demo))
    }

    fn info(&self) -> Value {
        self.info.clone()
    }
}

/// `mutex` locked. A handler that panicked while holding a lock left its data consistent
/// (every change is a single assignment after the log is written), so poisoning is ignored.
pub fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

/// What a handler knows of the connection a request came on: the address of this server's end,
/// which is an address of this machine that the client reached it at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Connection {
    local: IpAddr,
}

impl Connected<IncomingStream<'_, tokio::net::TcpListener>> for Connection {
    fn connect_info(stream: IncomingStream<'_, tokio::net::TcpListener>) -> Self {
        // A stream without a local address is refused by every host check but the loopback
        // names' (the unspecified address is no request's host).
        let local = stream
            .io()
            .local_addr()
            .map_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED), |a| a.ip());
        Connection { local }
    }
}

/// `gem serve`'s routes: the page at `/`, its API under `/api/`.
pub fn router(shared: Arc<Shared>, hosts: Hosts) -> Router {
    let fallback = || async { error(StatusCode::NOT_FOUND, "no such page".into()) };
    guarded(
        page_routes::<Shared>("")
            .fallback(fallback)
            .layer(Extension(shared)),
        hosts,
    )
}

/// The page and its API under `prefix` (`""`, or a study's `/p/{token}`): the page at
/// `{prefix}/`, which loads everything else by relative URLs, so that it works under any
/// prefix. The handlers find their page as an `Extension<Arc<P>>` the caller adds.
pub fn page_routes<P: Page>(prefix: &str) -> Router {
    let at = |path: &str| format!("{prefix}{path}");
    Router::new()
        .route(&at("/"), get(|| async { html(INDEX_HTML) }))
        .route(
            &at("/app.js"),
            get(|| async { with_type("text/javascript; charset=utf-8", APP_JS) }),
        )
        .route(
            &at("/style.css"),
            get(|| async { with_type("text/css; charset=utf-8", STYLE_CSS) }),
        )
        .route(&at("/api/info"), get(info::<P>))
        .route(&at("/api/state"), get(state::<P>))
        .route(&at("/api/query/{file}"), get(query_picture::<P>))
        .route(&at("/api/answer"), post(answer::<P>))
        .route(&at("/api/undo"), post(undo::<P>))
        .route(&at("/api/demo/{file}"), get(demo_file::<P>))
        .route(&at("/api/result/{file}"), get(result_file::<P>))
}

/// `router` behind the Host check ([`this_servers_host`]), which runs before every route.
pub fn guarded(router: Router, hosts: Hosts) -> Router {
    router.layer(middleware::from_fn_with_state(
        Arc::new(hosts),
        this_servers_host,
    ))
}

/// Serves a request only if it names this server in its `Host` (and in its target, when that
/// is absolute): 400 without a `Host` (HTTP/1.1 requires one), 421 Misdirected Request for
/// another host. Runs before every route, so that a page under another name (DNS rebinding)
/// can read nothing.
async fn this_servers_host(
    State(ours_by_name): State<Arc<Hosts>>,
    request: Request,
    next: Next,
) -> Response {
    let local = request
        .extensions()
        .get::<ConnectInfo<Connection>>()
        .map(|info| info.0.local);
    let mut hosts = request.headers().get_all(header::HOST).iter();
    let (Some(host), None) = (hosts.next(), hosts.next()) else {
        return error(
            StatusCode::BAD_REQUEST,
            "the request must have one Host header".into(),
        );
    };
    let host = host.to_str().unwrap_or("");
    let target = request.uri().authority().map(|a| a.as_str());
    let ours = |authority: &str| local.is_some_and(|ip| ours_by_name.allows(authority, ip));
    let foreign = if ours(host) {
        target.filter(|t| !ours(t))
    } else {
        Some(host)
    };
    if let Some(named) = foreign {
        return error(
            StatusCode::MISDIRECTED_REQUEST,
            format!(
                "{named:?} is not this server's host; to reach it under another name, start \
                 `gem serve` with `--allow-host NAME` (see docs/serve.md)"
            ),
        );
    }
    let changes = !matches!(*request.method(), Method::GET | Method::HEAD);
    if changes && !from_own_page(request.headers(), host, &ours_by_name) {
        return error(
            StatusCode::FORBIDDEN,
            "answers are taken only from this server's own page".into(),
        );
    }
    next.run(request).await
}

/// Whether a request comes from this server's own page (or from no page at all): its `Origin`,
/// if it has one, is the page's under `host`.
fn from_own_page(headers: &HeaderMap, host: &str, hosts: &Hosts) -> bool {
    match headers.get(header::ORIGIN) {
        None => true,
        Some(origin) => origin.to_str().is_ok_and(|o| hosts.own_origin(o, host)),
    }
}

/// An HTML page.
pub fn html(body: impl IntoResponse) -> Response {
    with_type("text/html; charset=utf-8", body)
}

/// `body` as `content_type`, never cached.
pub fn with_type(content_type: &'static str, body: impl IntoResponse) -> Response {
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

/// An error as JSON: `{"error": message}`.
pub fn error(status: StatusCode, message: String) -> Response {
    (status, Json(json!({ "error": message }))).into_response()
}

fn not_found(what: &str) -> Response {
    error(StatusCode::NOT_FOUND, format!("no {what}"))
}

/// `what(page)` off the async workers (it may wait for a lock, or render the demonstration
/// the first time), answered as JSON.
async fn blocking_json<P: Page>(page: Arc<P>, what: fn(&P) -> Value) -> Response {
    match tokio::task::spawn_blocking(move || what(&page)).await {
        Ok(value) => with_type("application/json", Json(value)),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}

async fn info<P: Page>(Extension(page): Extension<Arc<P>>) -> Response {
    blocking_json(page, P::info).await
}

async fn state<P: Page>(Extension(page): Extension<Arc<P>>) -> Response {
    blocking_json(page, P::state).await
}

/// `{id}.svg`: the picture of a waiting or an answered query.
async fn query_picture<P: Page>(
    Extension(page): Extension<Arc<P>>,
    Path(params): Path<HashMap<String, String>>,
) -> Response {
    let file = file_of(&params);
    let Some(query_id) = file
        .strip_suffix(".svg")
        .and_then(|id| id.parse::<usize>().ok())
    else {
        return not_found("such picture (ask for /api/query/<id>.svg)");
    };
    // Serving the picture records nothing: a GET from anywhere must not change the session.
    let found = {
        let page = Arc::clone(&page);
        tokio::task::spawn_blocking(move || page.query_state(query_id))
            .await
            .ok()
            .flatten()
    };
    let Some((query_state, answer)) = found else {
        return not_found(&format!("query {query_id} (not asked yet)"));
    };
    let verdict = answer.and_then(|a| match a {
        Answer::Accept => Some(Frame::Accepted),
        Answer::Reject => Some(Frame::Rejected),
        Answer::Skip => None,
    });
    match pictures::query_svg(page.scenario(), &query_state, verdict) {
        Ok(body) => svg(body),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, format!("{e:#}")),
    }
}

/// The `{file}` of a route (beside a study link's `{token}`).
fn file_of(params: &HashMap<String, String>) -> String {
    params.get("file").cloned().unwrap_or_default()
}

/// A checked `POST /api/answer`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Submission {
    query_id: usize,
    answer: Answer,
    /// How long the page had shown the query when the person answered, as the page measured
    /// it; `None` from a script that does not say.
    shown_for: Option<Duration>,
}

/// The body of `POST /api/answer`, checked: a JSON object with a non-negative integer
/// `query_id`, an `answer` of `accept`, `reject` or `skip`, and optionally `shown_for_ms`, a
/// non-negative number of milliseconds.
fn parse_answer(body: &[u8]) -> Result<Submission, String> {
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
    let shown_for = match value.get("shown_for_ms") {
        None | Some(Value::Null) => None,
        Some(ms) => {
            let ms = ms
                .as_f64()
                .filter(|ms| *ms >= 0.0)
                .ok_or("`shown_for_ms` must be a non-negative number of milliseconds")?;
            // Far too long to be true is clamped by the session (to when the query was ready).
            Some(Duration::try_from_secs_f64(ms / 1000.0).unwrap_or(Duration::MAX))
        }
    };
    Ok(Submission {
        query_id,
        answer,
        shown_for,
    })
}

/// The HTTP response to a session's refusal.
pub fn refused(refusal: Refusal) -> Response {
    match refusal {
        Refusal::Storage(_) => error(StatusCode::INTERNAL_SERVER_ERROR, refusal.to_string()),
        _ => error(StatusCode::CONFLICT, refusal.to_string()),
    }
}

async fn answer<P: Page>(Extension(page): Extension<Arc<P>>, body: Bytes) -> Response {
    let Submission {
        query_id,
        answer,
        shown_for,
    } = match parse_answer(&body) {
        Ok(parsed) => parsed,
        Err(message) => return error(StatusCode::BAD_REQUEST, message),
    };
    // Logging syncs the disk: keep it off the async workers.
    let submitted = {
        let page = Arc::clone(&page);
        tokio::task::spawn_blocking(move || page.submit(query_id, answer, shown_for)).await
    };
    if matches!(submitted, Ok(Ok(true))) {
        page.wake();
    }
    match submitted {
        Ok(Ok(_)) => with_type(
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

async fn undo<P: Page>(Extension(page): Extension<Arc<P>>, body: Bytes) -> Response {
    let query_id = match parse_undo(&body) {
        Ok(id) => id,
        Err(message) => return error(StatusCode::BAD_REQUEST, message),
    };
    let undone = {
        let page = Arc::clone(&page);
        tokio::task::spawn_blocking(move || page.undo(query_id)).await
    };
    if matches!(undone, Ok(Ok(()))) {
        page.wake();
    }
    match undone {
        Ok(Ok(())) => with_type(
            "application/json",
            Json(json!({ "ok": true, "undone": query_id })),
        ),
        Ok(Err(refusal)) => refused(refusal),
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}

async fn demo_file<P: Page>(
    Extension(page): Extension<Arc<P>>,
    Path(params): Path<HashMap<String, String>>,
) -> Response {
    let file = file_of(&params);
    let found = tokio::task::spawn_blocking(move || page.demo()).await;
    let Ok(Some(demo)) = found else {
        return not_found("demonstration yet (the session is being prepared)");
    };
    match file.as_str() {
        "first.svg" => svg(demo.first_svg.clone()),
        "last.svg" => svg(demo.last_svg.clone()),
        "animation.gif" => with_type("image/gif", demo.gif.clone()),
        _ => not_found("such demonstration picture"),
    }
}

async fn result_file<P: Page>(
    Extension(page): Extension<Arc<P>>,
    Path(params): Path<HashMap<String, String>>,
) -> Response {
    let file = file_of(&params);
    let session = page.session();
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
    fn answer_bodies_are_checked() {
        assert_eq!(
            parse_answer(br#"{"query_id": 3, "answer": "skip"}"#),
            Ok(Submission {
                query_id: 3,
                answer: Answer::Skip,
                shown_for: None
            })
        );
        let timed = |ms: &str| {
            parse_answer(
                format!(r#"{{"query_id": 1, "answer": "accept", "shown_for_ms": {ms}}}"#)
                    .as_bytes(),
            )
            .map(|s| s.shown_for)
        };
        assert_eq!(timed("1500"), Ok(Some(Duration::from_millis(1500))));
        assert_eq!(timed("0.5"), Ok(Some(Duration::from_micros(500))));
        assert_eq!(timed("null"), Ok(None));
        assert_eq!(timed("1e300"), Ok(Some(Duration::MAX)));
        for bad in ["-1", "\"12\"", "true"] {
            let message = timed(bad).expect_err("refused");
            assert!(message.contains("shown_for_ms"), "{bad}: {message}");
        }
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
