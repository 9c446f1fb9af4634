// The live page: the mat, the jump counter, the depth gauge, session controls and live charts,
// all fed by one TrampolineStream.
import { TrampolineStream } from "./stream.js";
import { bindConnection } from "./connection.js";
import { api, ApiError, setToken } from "./api.js";
import { MatView, DEFAULT_MAT_RADIUS_MM } from "./mat.js";
import { RollingChart } from "./charts.js";
import { renderFigures, fmt, fmtDuration } from "./figures.js";

const $ = (id) => document.getElementById(id);

// Depth gauge full scale: a hard landing presses a mat some 100-150 mm.
const GAUGE_FULL_MM = 160;
// Intervals used for the page's own jumps-per-minute estimate when no session figure gives one.
const RATE_INTERVALS = 6;
// The figures worth a glance during a session; History shows them all.
const LIVE_FIGURES = [
  "duration_s", "jumps_per_min_rolling", "mean_jump_height_mm", "best_jump_height_mm", "mean_peak_depth_mm",
  "intensity_met", "intensity_zone", "energy_kcal", "bpm", "on_beat_pct", "depth_symmetry_pct", "foot_lengths",
];

const stream = new TrampolineStream({ contactsHz: 30 });
const mat = new MatView($("mat"), { radiusMm: DEFAULT_MAT_RADIUS_MM });
// Short charts: with the mat, the counter, the session and its figures, all above a tablet's fold.
const CHART_PX = 95;
const charts = {
  jpm: new RollingChart($("chart-jpm"), { label: "jumps", unit: "/min", colour: "#3ccf6e", height: CHART_PX, emptyText: "after the third landing" }),
  height: new RollingChart($("chart-height"), { label: "height", unit: "mm", colour: "#ffb020", height: CHART_PX, emptyText: "one point per landing" }),
  intensity: new RollingChart($("chart-intensity"), {
    label: "intensity",
    unit: "MET",
    colour: "#ff5a5a",
    height: CHART_PX,
    emptyText: "The session's intensity score, once a session is running.",
  }),
};

const state = {
  session: null, // {id, user, footMm, targetBpm, startedAt} while a session is open
  jumpCount: 0,
  finished: null, // {id, user} of the session just stopped: its final count stays until the next one starts
  landingTimes: [], // stream t_s of recent landings, for the page's own rate
  lastFigures: null,
};

let drawFrames = 0;
let drawFps = null; // not measured before the first second (the header said "draw 0 fps")
setInterval(() => ((drawFps = drawFrames), (drawFrames = 0)), 1000);
bindConnection(stream, { extra: () => (drawFps === null ? "" : `draw ${drawFps} fps`) });

// ---- stream -> page -------------------------------------------------------------------------

stream.on("hello", (m) => {
  $("device-id").textContent = m.device_id ? `· ${m.device_id}` : "";
  updateAxesNote();
  // The hello carries the session open on the server right now (null when none).
  applySession(m.session ? asSessionMessage(m.session) : null);
  // Opened mid-session: the session's last jump at once, not "-" until the next landing.
  if (m.session && m.last_landing) showLastLanding(m.last_landing);
});

stream.on("calibration", (m) => {
  const file = m.calibration && m.calibration.file ? `: ${m.calibration.file}` : "";
  say(m.estimator_ready ? `New calibration in use${file}.` : "The new calibration could not be used.", !m.estimator_ready);
});

stream.on("contacts", (m) => {
  mat.setFeet(m.feet);
  const depths = (m.feet || []).filter((f) => f.in_contact && typeof f.z_mm === "number").map((f) => f.z_mm);
  setGauge(depths.length ? Math.max(...depths) : 0);
});

stream.on("landing", (m) => {
  mat.addLanding(m);
  // Count landings of the open session only (a landing of a session another tablet just stopped
  // may still arrive); with no session, free jumps, unless a stopped session's final count is shown.
  const ofOpen = state.session && (m.session_id === undefined || m.session_id === null || m.session_id === state.session.id);
  if (ofOpen || (!state.session && !state.finished)) {
    const index = Number.isInteger(m.index) ? m.index : null;
    state.jumpCount = state.session && index !== null ? Math.max(state.jumpCount + 1, index) : state.jumpCount + 1;
    renderCount();
  }
  trackRate(m.t_s);
  showLastLanding(m);
  charts.height.push(m.jump_height_mm);
  const rate = currentRate();
  if (rate !== null) {
    $("jpm").textContent = fmt(rate, 0);
    charts.jpm.push(rate);
  }
});

stream.on("session", (m) => applySession(m));

function showLastLanding(m) {
  $("last-height").textContent = fmt(m.jump_height_mm, 0);
  $("peak-depth").textContent = `${fmt(m.depth_mm, 0)} mm`;
  setPeak(m.depth_mm);
}

// ---- session state ----------------------------------------------------------------------------

function isOpen(m) {
  return m && m.state === "open";
}

/** A session as REST and hello.session give it (`id`) in the shape of a `session` message
 * (`session_id`; docs/protocol.schema.json), which is what applySession reads. */
function asSessionMessage(session) {
  return { ...session, session_id: session.id };
}

/** Show a session message (or null): open -> counters follow it; closed -> keep its last figures. */
function applySession(m) {
  const id = m ? m.session_id : null;
  if (m && isOpen(m)) {
    if (!state.session || state.session.id !== id) {
      state.session = { id, user: m.user, footMm: m.foot_size_mm ?? null, targetBpm: m.target_bpm ?? null, startedAt: m.started_at };
      state.finished = null;
      state.jumpCount = 0;
      state.landingTimes = [];
    }
    const figures = m.figures || {};
    const count = figures.jump_count ?? m.landing_count;
    // The server's count is the truth; between two session messages our own landings run ahead.
    if (typeof count === "number") state.jumpCount = Math.max(count, state.jumpCount);
    showFigures(figures);
    const intensity = figures.intensity_met;
    if (typeof intensity === "number") charts.intensity.push(intensity);
    const rolling = figures.jumps_per_min_rolling;
    if (typeof rolling === "number") $("jpm").textContent = fmt(rolling, 0);
  } else if (m && state.session && (id === null || id === state.session.id)) {
    // The open session was stopped (here or elsewhere): keep its final figures in view.
    showFigures(m.figures || state.lastFigures || {});
    $("session-message").textContent = `Session ${state.session.id} of ${state.session.user || "?"} stopped.`;
    finish(m.figures?.jump_count ?? m.landing_count);
  } else if (!m && state.session) {
    // A reconnect found no open session: the server closed it (a restart closes a crashed session).
    say(`Session ${state.session.id} is no longer open on the server; see History.`);
    finish(undefined);
  }
  renderSession();
  renderCount();
}

/** The open session has ended: keep its final count on the counter until the next one starts. */
function finish(finalCount) {
  if (typeof finalCount === "number") state.jumpCount = finalCount; // the server's count is the truth
  state.finished = { id: state.session.id, user: state.session.user };
  state.session = null;
}

function showFigures(figures) {
  state.lastFigures = figures;
  renderFigures($("figures"), figures, { only: LIVE_FIGURES, skipMissing: true });
  $("figures-empty").hidden = Object.keys(figures).length > 0;
}

function renderCount() {
  $("jump-count").textContent = String(state.jumpCount);
  const s = state.session;
  const done = state.finished;
  $("count-label").textContent = s
    ? `jumps · ${s.user || "session " + s.id}`
    : done
      ? `jumps · ${done.user ? done.user + ", " : ""}session ${done.id} stopped`
      : "jumps (no session)";
}

function renderSession() {
  const open = Boolean(state.session);
  $("session-start").disabled = open;
  $("session-stop").disabled = !open;
  $("session-form").classList.toggle("running", open);
  for (const el of $("session-form").querySelectorAll("input:not(#token)")) el.disabled = open;
  const s = state.session;
  $("session-info").textContent = open
    ? `Session ${s.id}: ${s.user || "?"}${typeof s.footMm === "number" ? `, foot ${fmt(s.footMm)} mm` : ""}${s.targetBpm ? `, target ${s.targetBpm} BPM` : ""}${s.startedAt ? `, since ${new Date(s.startedAt).toLocaleTimeString()}` : ""}`
    : "No session open: contacts stream, landings are not stored.";
}

// ---- controls ---------------------------------------------------------------------------------

$("session-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const body = { user: $("user").value.trim(), weight_kg: Number($("weight").value) };
  // Empty: the server's default foot length (the placeholder says which).
  if ($("foot").value) body.foot_size_mm = Number($("foot").value);
  if ($("target-bpm").value) body.target_bpm = Number($("target-bpm").value);
  await act(async () => {
    const created = await api("/api/sessions", { method: "POST", body });
    const id = created.id;
    applySession(asSessionMessage(created));
    say(`Session ${id} started for ${body.user}.`);
  });
});

// The browser checks min/max/step before a submit and shows its own short-lived bubble; the
// message line says it too, for the first wrong field. ("invalid" does not bubble: capture it.)
$("session-form").addEventListener(
  "invalid",
  () => {
    const el = $("session-form").querySelector("input:invalid");
    if (!el) return;
    const name = (el.labels && el.labels[0] ? el.labels[0].textContent : el.name).trim();
    say(`${name}: ${el.validationMessage}`, true);
  },
  true,
);

$("session-stop").addEventListener("click", async () => {
  if (!state.session) return;
  const id = state.session.id;
  await act(async () => {
    const stopped = await api(`/api/sessions/${id}/stop`, { method: "POST" });
    applySession(asSessionMessage(stopped));
    const n = state.lastFigures ? state.lastFigures.jump_count : undefined;
    say(`Session ${id} stopped${typeof n === "number" ? ` after ${n} jump${n === 1 ? "" : "s"}` : ""}: see History.`);
  });
});

/** Run a REST action with the buttons held, showing the server's error message if it fails. */
async function act(fn) {
  const token = $("token").value.trim();
  if (token) setToken(token);
  $("session-start").disabled = $("session-stop").disabled = true;
  try {
    await fn();
  } catch (err) {
    if (err instanceof ApiError && (err.status === 401 || err.status === 403)) {
      $("token-label").hidden = false;
      say("This server needs its access token (printed when it first started): type it and try again.", true);
    } else {
      say(err.message, true);
    }
  } finally {
    renderSession();
  }
}

function say(text, isError = false) {
  const el = $("session-message");
  el.textContent = text;
  el.classList.toggle("error", isError);
}

// ---- gauges and rates -------------------------------------------------------------------------

function setGauge(depthMm) {
  const frac = Math.max(0, Math.min(1, depthMm / GAUGE_FULL_MM));
  $("gauge-fill").style.height = `${(frac * 100).toFixed(1)}%`;
  $("depth").textContent = fmt(depthMm, 0);
}

function setPeak(depthMm) {
  if (typeof depthMm !== "number") return;
  const peak = $("gauge-peak");
  peak.style.bottom = `calc(${(Math.min(1, depthMm / GAUGE_FULL_MM) * 100).toFixed(1)}% - 3px)`;
  peak.style.opacity = "1";
}

function trackRate(tS) {
  if (typeof tS !== "number") return;
  const times = state.landingTimes;
  if (times.length && tS < times[times.length - 1]) times.length = 0; // the stream clock restarted
  times.push(tS);
  if (times.length > RATE_INTERVALS + 1) times.shift();
}

/** Jumps per minute now: the session's rolling figure when it has one, else 60 / median recent interval. */
function currentRate() {
  const rolling = state.session && state.lastFigures ? state.lastFigures.jumps_per_min_rolling : undefined;
  if (typeof rolling === "number") return rolling;
  const t = state.landingTimes;
  if (t.length < 3) return null;
  const intervals = t.slice(1).map((v, i) => v - t[i]).sort((a, b) => a - b);
  const median = intervals[Math.floor(intervals.length / 2)];
  return median > 0 ? 60 / median : null;
}

/** The foot length the server uses when none is given (its configuration), in the placeholder. */
async function showDefaultFoot() {
  try {
    const config = await api("/api/config");
    const mm = config?.settings?.session?.default_foot_size_mm;
    if (typeof mm === "number") $("foot").placeholder = `default ${fmt(mm)}`;
  } catch {
    /* the page's own placeholder (the shipped configuration's 260 mm) stays */
  }
}

/**
 * The form's ranges are the API's own (its OpenAPI schema for starting a session), so the page
 * never refuses what the server accepts, or the reverse. The HTML's min/max stay if it cannot be read.
 */
async function alignRangesWithTheApi() {
  try {
    const spec = await (await fetch("/openapi.json", { cache: "no-store" })).json();
    const schema = spec?.components?.schemas?.SessionStart;
    for (const [name, id] of [["weight_kg", "weight"], ["foot_size_mm", "foot"], ["target_bpm", "target-bpm"]]) {
      const prop = schema?.properties?.[name];
      const number = prop && (prop.anyOf || [prop]).find((p) => p.type === "number" || p.type === "integer");
      if (!number) continue;
      const min = number.minimum ?? number.exclusiveMinimum;
      const max = number.maximum ?? number.exclusiveMaximum;
      if (typeof min === "number") $(id).min = String(min);
      if (typeof max === "number") $(id).max = String(max);
    }
  } catch {
    /* the page's own ranges stay */
  }
}

function updateAxesNote() {
  $("mat-radius").textContent = fmt(mat.radiusMm, 0);
}

function frame() {
  mat.draw();
  drawFrames += 1;
  requestAnimationFrame(frame);
}

renderSession();
renderCount();
updateAxesNote();
showDefaultFoot();
alignRangesWithTheApi();
requestAnimationFrame(frame);
stream.start();
// For the browser tests and for poking at the stream from the console.
window.trampoline = { stream, state, mat };
