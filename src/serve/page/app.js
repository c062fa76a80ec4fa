// The page of `gem serve` and of a study's links: polls api/state, shows the waiting query,
// posts the answer. Every URL is relative, so the same page works at `/` and under a study
// participant's `/p/<token>/`. No framework and no build step: the binary serves it as it is.
"use strict";

const POLL_MS = 400;
const KEYS = { y: "accept", n: "reject", s: "skip" };
const UNDO_KEY = "u";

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
// participant began. A new session reloads the page (another demonstration, another method).
let loadedSession = null;
let began = false;

function setAnswerable(on) {
  answerable = on;
  for (const b of buttons) b.disabled = !on;
}

function notice(text) {
  $("notice").textContent = text || "";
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
  $("progress-text").textContent =
    s.status === "done"
      ? `all ${s.queries_total} queries answered · ${s.accepted} accepted`
      : `query ${current} of ${s.queries_total} · ${s.accepted} accepted so far`;
}

function render(s) {
  if (s.session && loadedSession !== null && s.session.number !== loadedSession) {
    location.reload();
    return;
  }
  if (s.status === "intro") {
    showIntro();
    return;
  }
  if (s.status === "finished") {
    showThanks();
    return;
  }
  $("intro").hidden = true;
  $("ask").hidden = false;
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
  $("ask").hidden = true;
  $("intro").hidden = false;
  $("begin").disabled = began;
}

function showThanks() {
  finished = true;
  $("intro").hidden = true;
  $("ask").hidden = true;
  $("progress").hidden = true;
  $("thanks").hidden = false;
}

async function begin() {
  began = true;
  $("begin").disabled = true;
  try {
    const response = await fetch("api/begin", { method: "POST" });
    if (!response.ok) {
      const body = await response.json().catch(() => ({}));
      notice(body.error || `the server answered ${response.status}`);
      began = false;
      $("begin").disabled = false;
    }
  } catch (err) {
    notice(`cannot reach the server (${err.message}); try again`);
    began = false;
    $("begin").disabled = false;
  }
}

async function poll() {
  try {
    const response = await fetch("api/state", { cache: "no-store" });
    if (!response.ok) throw new Error(`the server answered ${response.status}`);
    render(await response.json());
    if (disconnected) {
      disconnected = false;
      notice("");
    }
    if (finished) return;
  } catch (err) {
    notice(`cannot reach the server (${err.message}); retrying…`);
    disconnected = true;
    setAnswerable(false);
    shownId = null;
  }
  setTimeout(poll, POLL_MS);
}

async function answer(kind) {
  if (!answerable) return;
  setAnswerable(false);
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
    // The same query comes back: show it afresh when the server asks it again.
    shownId = null;
  } catch (err) {
    notice(`the undo was not sent (${err.message}); try again`);
  }
}

buttons.forEach((b) => b.addEventListener("click", () => answer(b.id)));
$("undo").addEventListener("click", undo);
$("begin").addEventListener("click", begin);
document.addEventListener("keydown", (e) => {
  if (e.ctrlKey || e.metaKey || e.altKey) return;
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

async function loadInfo() {
  try {
    const info = await (await fetch("api/info")).json();
    if (info.session) {
      // A study: which session this is, but not its method (it must not lead the person).
      loadedSession = info.session.number;
      $("session").textContent = `session ${info.session.number} of ${info.session.of}`;
      $("intro-text").innerHTML = info.intro_html || "";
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
    notice(`cannot reach the server (${err.message})`);
  }
}

loadInfo();
poll();
