// The page of `gem serve` and of a study's links: polls api/state, shows the waiting query,
// posts the answer. Every URL is relative, so the same page works at `/` and under a study
// participant's `/p/<token>/`. No framework and no build step: the binary serves it as it is.
//
// In a study the page also shows the intro and the consent form, a page between sessions,
// and the end with the participant's completion code (and the redirect to their platform).
"use strict";

const POLL_MS = 400;
const RETRY_MS = 1000;
const REDIRECT_MS = 5000;
const KEYS = { y: "accept", n: "reject", s: "skip" };
const UNDO_KEY = "u";
const ENDINGS = {
  finished: "Thank you",
  declined: "You did not agree to take part",
  timed_out: "The time limit has passed",
  failed: "Something went wrong on our side",
};

const $ = (id) => document.getElementById(id);
const buttons = ["accept", "reject", "skip"].map($);

// The query on screen and whether its answer may be sent: only once its picture has loaded
// (nobody judges a picture they have not seen) and only once (a double click sends nothing).
let shownId = null;
// When the query's picture appeared (performance.now()): the answer says how long it was shown,
// which the server logs as the answer's think time (a GET of the picture records nothing).
let shownSince = null;
let answerable = false;
let finished = false;
let disconnected = false;
// The last answered query, while its answer may be taken back (null otherwise).
let undoable = null;
// In a study: the session this page was loaded for (its number from 1), and whether the
// participant answered the consent form. A new session shows the page between sessions,
// then reloads (another demonstration, another learner).
let loadedSession = null;
let consenting = false;
let study = false;

function setAnswerable(on) {
  answerable = on;
  for (const b of buttons) b.disabled = !on;
}

function notice(text) {
  for (const id of ["notice", "intro-notice"]) $(id).textContent = text || "";
}

// Loads a picture, and again after a failure (the server may still be preparing it), until it
// shows: a participant never sees a broken image for good.
function loadPicture(img, src) {
  let tries = 0;
  img.onerror = () => {
    tries += 1;
    setTimeout(() => {
      img.src = `${src}?try=${tries}`;
    }, RETRY_MS);
  };
  img.onload = () => {
    img.dataset.loaded = "true";
  };
  img.src = src;
}

function loadDemo() {
  for (const id of ["demo-first", "demo-animation", "demo-last"]) {
    const img = $(id);
    loadPicture(img, img.dataset.src);
    img.addEventListener("click", () => enlarge(img));
  }
}

function enlarge(img) {
  if (!img.dataset.loaded) return;
  $("viewer-image").src = img.src;
  $("viewer-image").alt = img.alt;
  $("viewer").showModal();
}

let replays = 0;
function replay() {
  replays += 1;
  const img = $("demo-animation");
  // Another URL restarts the animation from its first frame.
  img.src = `${img.dataset.src}?play=${replays}`;
}

function showPace(s) {
  const left = s.answers_left;
  let text = left === 1 ? "1 answer left" : `${left} answers left`;
  if (s.next_query_s != null && s.status !== "done") {
    const seconds = Math.max(1, Math.round(s.next_query_s));
    text += ` · a new query takes about ${seconds} s`;
  }
  $("pace").textContent = s.status === "done" ? "" : text;
  undoable = s.can_undo ? s.last_answered : null;
  $("undo").disabled = undoable === null;
}

function showProgress(s) {
  const answered = s.iteration;
  const current = s.status === "waiting" ? s.query_id + 1 : Math.min(answered + 1, s.queries_total);
  $("progress-fill").style.width = `${(100 * answered) / s.queries_total}%`;
  const session = s.session ? `session ${s.session.number} of ${s.session.of} · ` : "";
  $("progress-text").textContent =
    s.status === "done"
      ? `all ${s.queries_total} queries answered · ${s.accepted} accepted`
      : `${session}query ${current} of ${s.queries_total} · ${s.accepted} accepted so far`;
}

function showTimeLeft(s) {
  const left = s.time_left_s;
  $("time-left").hidden = left == null;
  if (left == null) return;
  const minutes = Math.floor(left / 60);
  const seconds = String(Math.floor(left % 60)).padStart(2, "0");
  $("time-left").textContent = `time left ${minutes}:${seconds}`;
}

function only(section) {
  for (const id of ["intro", "between", "end", "ask"]) $(id).hidden = id !== section;
}

function render(s) {
  showTimeLeft(s);
  if (ENDINGS[s.status]) {
    showEnd(s);
    return;
  }
  if (s.session && loadedSession !== null && s.session.number !== loadedSession) {
    showBetween(s);
    return;
  }
  if (s.status === "consent") {
    showIntro();
    return;
  }
  only("ask");
  $("progress").hidden = false;
  showProgress(s);
  showPace(s);
  $("stage").dataset.status = s.status;
  if (s.status === "waiting") {
    if (s.query_id !== shownId) {
      shownId = s.query_id;
      setAnswerable(false);
      const img = $("query");
      img.onload = () => {
        img.hidden = false;
        if (shownId === s.query_id) {
          shownSince = performance.now();
          setAnswerable(true);
        }
      };
      img.onerror = () => {
        // Asked again by the next poll.
        if (shownId === s.query_id) shownId = null;
      };
      img.src = `api/query/${s.query_id}.svg`;
    }
    $("question").textContent = `Query ${s.query_id + 1}: does this state reach the same goal?`;
  } else {
    setAnswerable(false);
    $("thinking-message").textContent = s.message || "";
  }
  if (s.status === "done" && !finished) {
    finished = true;
    showResult(s.result);
  }
}

function showResult(result) {
  $("stage").hidden = true;
  $("question-block").hidden = true;
  $("query-legend").hidden = true;
  $("result").hidden = false;
  const graph = $("graph");
  for (let i = 0; i < result.tests; i++) {
    const img = document.createElement("img");
    img.src = `api/result/test${i}.svg`;
    img.alt = `the learned goal in test layout ${i}`;
    graph.before(img);
  }
  if (result.graph) {
    graph.src = "api/result/graph.svg";
    $("graph-text").textContent = `inferred graph ${result.graph}; edge colours:`;
  } else {
    graph.hidden = true;
    $("legend").hidden = true;
  }
}

function showIntro() {
  only("intro");
  $("progress").hidden = true;
  $("agree").disabled = consenting;
  $("decline").disabled = consenting;
}

function showBetween(s) {
  only("between");
  const done = loadedSession;
  $("between-title").textContent = `Session ${done} of ${s.session.of} is done`;
  $("continue").textContent = `Continue to session ${s.session.number} of ${s.session.of}`;
  $("progress-fill").style.width = "100%";
  $("progress-text").textContent = `session ${done} of ${s.session.of} done`;
}

function showEnd(s) {
  finished = true;
  only("end");
  $("progress").hidden = true;
  $("end-title").textContent = ENDINGS[s.status];
  $("end-text").textContent = s.message || "";
  $("code-line").hidden = !s.completion_code;
  $("completion-code").textContent = s.completion_code || "";
  if (s.redirect) {
    $("redirect-line").hidden = false;
    $("redirect-link").href = s.redirect;
    $("redirect-note").textContent = `(you will be taken there in ${REDIRECT_MS / 1000} s)`;
    setTimeout(() => location.assign(s.redirect), REDIRECT_MS);
  }
}

async function consent(agree) {
  consenting = true;
  $("agree").disabled = true;
  $("decline").disabled = true;
  try {
    const response = await fetch("api/consent", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ agree }),
    });
    if (!response.ok) {
      const body = await response.json().catch(() => ({}));
      notice(body.error || `the server answered ${response.status}`);
    }
  } catch (err) {
    notice(`cannot reach the server (${err.message}); try again`);
  }
  consenting = false;
}

function offline(on, detail) {
  $("offline").hidden = !on;
  $("offline-detail").textContent = detail ? `(${detail})` : "";
}

async function poll() {
  try {
    const response = await fetch("api/state", { cache: "no-store" });
    if (!response.ok) throw new Error(`the server answered ${response.status}`);
    render(await response.json());
    if (disconnected) {
      disconnected = false;
      offline(false);
    }
    if (finished) return;
  } catch (err) {
    if (study) offline(true, err.message);
    else notice(`cannot reach the server (${err.message}); retrying…`);
    disconnected = true;
    setAnswerable(false);
    shownId = null;
  }
  setTimeout(poll, POLL_MS);
}

async function answer(kind) {
  if (!answerable) return;
  setAnswerable(false);
  // The answer being sent becomes the last one: the next poll says whether it may be undone.
  undoable = null;
  $("undo").disabled = true;
  notice("");
  $("stage").dataset.status = "thinking";
  $("thinking-message").textContent = "sending your answer";
  try {
    const response = await fetch("api/answer", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({
        query_id: shownId,
        answer: kind,
        shown_for_ms: Math.max(0, Math.round(performance.now() - shownSince)),
      }),
    });
    if (!response.ok) {
      const body = await response.json().catch(() => ({}));
      notice(body.error || `the server answered ${response.status}`);
      if (response.status >= 500) {
        // Nothing was taken: let the person try again.
        setAnswerable(true);
      }
    }
  } catch (err) {
    notice(`the answer was not sent (${err.message}); try again`);
    setAnswerable(true);
  }
}

async function undo() {
  if (undoable === null) return;
  const queryId = undoable;
  undoable = null;
  $("undo").disabled = true;
  setAnswerable(false);
  notice("");
  try {
    const response = await fetch("api/undo", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ query_id: queryId }),
    });
    if (!response.ok) {
      const body = await response.json().catch(() => ({}));
      notice(body.error || `the server answered ${response.status}`);
    }
  } catch (err) {
    notice(`the undo was not sent (${err.message}); try again`);
  } finally {
    // The same query comes back (or, after a failure, the one on screen stays): show it afresh
    // at the next poll, with its buttons.
    shownId = null;
  }
}

buttons.forEach((b) => b.addEventListener("click", () => answer(b.id)));
$("undo").addEventListener("click", undo);
$("agree").addEventListener("click", () => consent(true));
$("decline").addEventListener("click", () => consent(false));
$("continue").addEventListener("click", () => location.reload());
$("replay").addEventListener("click", replay);
$("viewer-close").addEventListener("click", () => $("viewer").close());
$("viewer").addEventListener("click", (e) => {
  if (e.target === $("viewer")) $("viewer").close();
});
document.addEventListener("keydown", (e) => {
  if (e.ctrlKey || e.metaKey || e.altKey || $("viewer").open) return;
  const key = e.key.toLowerCase();
  if (key === UNDO_KEY) {
    e.preventDefault();
    undo();
    return;
  }
  const kind = KEYS[key];
  if (kind) {
    e.preventDefault();
    answer(kind);
  }
});

function describeDuration(info) {
  const parts = [];
  if (info.duration_min) parts.push(`This study takes about ${Math.round(info.duration_min)} minutes`);
  if (info.time_limit_min) {
    parts.push(`you have ${Math.round(info.time_limit_min)} minutes from agreeing to your last answer`);
  }
  return parts.length ? `${parts.join("; ")}.` : "";
}

async function loadInfo() {
  try {
    const response = await fetch("api/info");
    if (!response.ok) throw new Error(`the server answered ${response.status}`);
    const info = await response.json();
    study = Boolean(info.study);
    if (info.session) {
      // A study: which session this is, never its method (it must not lead the person).
      loadedSession = info.session.number;
      $("session").textContent = `session ${info.session.number} of ${info.session.of}`;
      $("intro-text").innerHTML = info.intro_html || "";
      $("consent-text").innerHTML = info.consent_html || "";
      $("duration").textContent = describeDuration(info);
    } else {
      $("session").textContent =
        `${info.task} · method ${info.method} · seed ${info.seed} · annotator ${info.annotator}`;
    }
    if (info.description) {
      $("description").textContent = info.description;
      $("description").hidden = false;
    }
    const legend = $("legend");
    for (const [name, colour] of info.legend) {
      const item = document.createElement("li");
      const swatch = document.createElement("span");
      swatch.style.background = colour;
      item.append(swatch, name);
      legend.append(item);
    }
  } catch (err) {
    // Asked again: without it the page cannot say which session this is.
    setTimeout(loadInfo, RETRY_MS);
    if (study) offline(true, err.message);
    else notice(`cannot reach the server (${err.message})`);
  }
}

loadDemo();
loadInfo();
poll();
