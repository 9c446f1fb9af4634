// The history page: stored sessions, one session's summary and charts, and its exports.
// Everything here comes from REST: GET /api/sessions, /api/sessions/{id}, .../summary.json,
// .../landings.json; the export buttons link to .../landings.csv|landings.json|summary.json.
import { api, listOf, sessionId } from "./api.js";
import { lineChart } from "./charts.js";
import { drawHeatmap, DEFAULT_MAT_RADIUS_MM } from "./mat.js";
import { renderFigures, fmt, fmtDuration, pick } from "./figures.js";

const $ = (id) => document.getElementById(id);
let selected = null;
let matRadiusMm = DEFAULT_MAT_RADIUS_MM;
let lastLandings = [];

async function loadList() {
  try {
    const sessions = listOf(await api("/api/sessions"), "sessions").sort((a, b) => sessionId(b) - sessionId(a));
    $("list-message").textContent = "";
    renderList(sessions);
    return sessions;
  } catch (err) {
    $("list-message").textContent = err.message;
    $("list-message").classList.add("error");
    return [];
  }
}

function renderList(sessions) {
  const body = $("session-rows");
  body.replaceChildren();
  $("no-sessions").hidden = sessions.length > 0;
  for (const s of sessions) {
    const id = sessionId(s);
    const tr = document.createElement("tr");
    tr.dataset.sessionId = id;
    tr.setAttribute("aria-selected", String(id === selected));
    const jumps = s.landing_count ?? pick(s.figures, "jump_count");
    const cells = [id, s.user ?? "", s.started_at ? shortTime(s.started_at) : "", s.state === "open" ? `${fmt(jumps)} ●` : fmt(jumps)];
    for (const text of cells) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    tr.addEventListener("click", () => select(id));
    body.append(tr);
  }
}

function shortTime(iso) {
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toLocaleString([], { month: "short", day: "numeric", hour: "2-digit", minute: "2-digit", hour12: false });
}

async function select(id) {
  selected = id;
  history.replaceState(null, "", `?id=${id}`);
  for (const tr of $("session-rows").children) tr.setAttribute("aria-selected", String(Number(tr.dataset.sessionId) === id));
  $("summary-message").textContent = "";
  try {
    const [session, summary, landingsData] = await Promise.all([
      api(`/api/sessions/${id}`),
      api(`/api/sessions/${id}/summary.json`).catch(() => null), // a summary may not exist yet for an empty session
      api(`/api/sessions/${id}/landings.json`),
    ]);
    if (selected !== id) return; // another row was clicked meanwhile
    showSummary(id, session, summary, listOf(landingsData, "landings"));
  } catch (err) {
    $("summary-message").textContent = `Session ${id}: ${err.message}`;
    $("summary-message").classList.add("error");
  }
}

/** The figures object of a summary.json, whatever its wrapping. */
function figuresOf(summary, session) {
  if (summary && typeof summary === "object") {
    if (summary.figures && typeof summary.figures === "object") return summary.figures;
    if (summary.summary && typeof summary.summary === "object") return summary.summary;
    if ("jump_count" in summary) return summary;
  }
  return (session && session.figures) || {};
}

function showSummary(id, session, summary, landings) {
  $("summary").hidden = false;
  const s = (summary && summary.session) || session || {};
  const figures = figuresOf(summary, session);
  $("summary-title").textContent = `Session ${id}${s.user ? ` · ${s.user}` : ""}`;
  const parts = [];
  if (s.started_at) parts.push(`started ${new Date(s.started_at).toLocaleString()}`);
  if (s.state) parts.push(s.state);
  if (typeof s.weight_kg === "number") parts.push(`${fmt(s.weight_kg)} kg`);
  if (typeof s.target_bpm === "number") parts.push(`target ${fmt(s.target_bpm, 0)} BPM`);
  parts.push(`${landings.length} landings stored`);
  $("summary-info").textContent = parts.join(" · ");
  $("export-csv").href = `/api/sessions/${id}/landings.csv`;
  $("export-csv").setAttribute("download", `session-${id}-landings.csv`);
  $("export-json").href = `/api/sessions/${id}/landings.json`;
  $("export-json").setAttribute("download", `session-${id}-landings.json`);
  $("export-summary").href = `/api/sessions/${id}/summary.json`;
  $("export-summary").setAttribute("download", `session-${id}-summary.json`);

  renderFigures($("figures"), figures);
  if (!Object.keys(figures).length) $("figures").textContent = "No figures for this session.";

  const rows = landings.filter((l) => typeof l.t_s === "number").sort((a, b) => a.t_s - b.t_s);
  const t = rows.map((l) => l.t_s);
  chartOrEmpty($("chart-height"), rows.length, () =>
    lineChart($("chart-height"), {
      series: [{ label: "jump height", unit: "mm", colour: "#ffb020" }],
      data: [t, rows.map((l) => l.jump_height_mm ?? null)],
      xLabel: "session time (s)",
    }),
  );

  // Intensity per landing when the landings carry it; otherwise the landing's peak depth, which
  // is what the mat feels (force grows with deflection) and is labelled as such.
  const hasIntensity = rows.some((l) => typeof l.intensity === "number");
  $("intensity-title").textContent = hasIntensity ? "Intensity over time" : "Intensity: peak depth over time";
  chartOrEmpty($("chart-intensity"), rows.length, () =>
    lineChart($("chart-intensity"), {
      series: [
        hasIntensity
          ? { label: "intensity", colour: "#ff5a5a" }
          : { label: "peak depth", unit: "mm", colour: "#ff5a5a" },
      ],
      data: [t, rows.map((l) => (hasIntensity ? l.intensity : l.depth_mm) ?? null)],
      xLabel: "session time (s)",
    }),
  );

  lastLandings = rows;
  const n = drawHeatmap($("heatmap"), rows, { radiusMm: matRadiusMm });
  $("heatmap-note").textContent = n ? `${n} landings.` : "No landings.";

  renderSymmetry(rows, figures);
  renderRhythm(rows, s.target_bpm ?? pick(figures, "target_bpm"));
}

function chartOrEmpty(el, n, make) {
  if (!n) {
    el.replaceChildren();
    const p = document.createElement("p");
    p.className = "empty";
    p.textContent = "No landings in this session.";
    el.append(p);
    return;
  }
  make();
}

const mean = (xs) => (xs.length ? xs.reduce((a, b) => a + b, 0) / xs.length : null);

/** Left/right: the mean peak depth under each side (landings carry left_depth_mm / right_depth_mm), and one-foot landings by side. */
function renderSymmetry(rows, figures) {
  const box = $("symmetry");
  box.replaceChildren();
  const left = rows.map((l) => l.left_depth_mm).filter((v) => typeof v === "number");
  const right = rows.map((l) => l.right_depth_mm).filter((v) => typeof v === "number");
  const oneFoot = { left: 0, right: 0 };
  for (const l of rows) {
    if (l.feet === 1 && Array.isArray(l.sides) && l.sides.length === 1 && l.sides[0] in oneFoot) oneFoot[l.sides[0]] += 1;
  }
  const mL = mean(left);
  const mR = mean(right);
  if (mL === null || mR === null || mL + mR <= 0) {
    const p = document.createElement("p");
    p.className = "empty";
    const fig = pick(figures, "symmetry", "symmetry_pct", "left_right_symmetry");
    p.textContent = fig !== undefined ? `Symmetry (session figure): ${typeof fig === "object" ? JSON.stringify(fig) : fmt(fig)}` : "No per-side depths in these landings.";
    box.append(p);
    return;
  }
  const leftPct = (100 * mL) / (mL + mR);
  const bar = document.createElement("div");
  bar.className = "bar";
  const l = document.createElement("div");
  l.className = "l";
  l.style.width = `${leftPct}%`;
  l.textContent = `L ${leftPct.toFixed(0)}%`;
  const r = document.createElement("div");
  r.className = "r";
  r.style.width = `${100 - leftPct}%`;
  r.textContent = `R ${(100 - leftPct).toFixed(0)}%`;
  bar.append(l, r);
  const p = document.createElement("p");
  p.textContent = `Share of landing depth: mean ${fmt(mL, 0)} mm left, ${fmt(mR, 0)} mm right over ${Math.min(left.length, right.length)} two-foot landings; one-foot landings: ${oneFoot.left} left, ${oneFoot.right} right.`;
  box.append(bar, p);
}

/** Rhythm: the interval between landings over the session, its median, spread and the target. */
function renderRhythm(rows, targetBpm) {
  const t = [];
  const intervals = [];
  for (let i = 1; i < rows.length; i++) {
    t.push(rows[i].t_s);
    intervals.push(rows[i].t_s - rows[i - 1].t_s);
  }
  if (intervals.length < 2) {
    $("rhythm-text").textContent = "Needs at least three landings.";
    $("chart-rhythm").replaceChildren();
    return;
  }
  const sorted = [...intervals].sort((a, b) => a - b);
  const q = (f) => sorted[Math.min(sorted.length - 1, Math.floor(f * sorted.length))];
  const median = q(0.5);
  const iqr = q(0.75) - q(0.25);
  let text = `Median interval ${fmt(median, 3)} s (${fmt(60 / median, 0)} BPM), spread (IQR) ${fmt(iqr * 1000, 0)} ms.`;
  const series = [{ label: "interval", unit: "s", colour: "#3ccf6e" }];
  const data = [t, intervals];
  if (typeof targetBpm === "number" && targetBpm > 0) {
    const target = 60 / targetBpm;
    const within = intervals.filter((v) => Math.abs(v - target) <= 0.1 * target).length;
    text += ` Target ${fmt(targetBpm, 0)} BPM (${fmt(target, 3)} s): ${Math.round((100 * within) / intervals.length)}% of intervals within ±10%.`;
    series.push({ label: "target", unit: "s", colour: "#ffffff", points: false, dash: [6, 4] });
    data.push(intervals.map(() => target));
  }
  $("rhythm-text").textContent = text;
  lineChart($("chart-rhythm"), { series, data, xLabel: "session time (s)", height: 180, yRange: [0, Math.max(1.5 * median, q(0.95))] });
}

$("refresh").addEventListener("click", async () => {
  await loadList();
  if (selected !== null) select(selected);
});
window.addEventListener("resize", () => drawHeatmap($("heatmap"), lastLandings, { radiusMm: matRadiusMm }));

async function main() {
  try {
    const status = await api("/api/status");
    const r = pick(status, "mat_radius_mm");
    if (typeof r === "number" && r > 0) matRadiusMm = r;
  } catch {
    /* the default radius will do */
  }
  const sessions = await loadList();
  const wanted = Number(new URLSearchParams(location.search).get("id"));
  const first = sessions.find((s) => sessionId(s) === wanted) || sessions[0];
  if (first) await select(sessionId(first));
}

main();
window.trampolineHistory = { select, loadList };
