// Charts on uPlot (web/vendor/, MIT): a rolling live chart and a static one, both sized to their
// container and styled for the dark pages.
import uPlot from "../vendor/uPlot.esm.js";

const AXIS = { stroke: "#9aa7b4", grid: { stroke: "#2c3641", width: 1 }, ticks: { stroke: "#2c3641" } };

function sizeOf(el, height) {
  return { width: Math.max(200, Math.floor(el.clientWidth || 300)), height };
}

function watchSize(el, plot, height) {
  const ro = new ResizeObserver(() => plot.setSize(sizeOf(el, height)));
  ro.observe(el);
  return ro;
}

const labelOf = (s) => (s.unit ? `${s.label} (${s.unit})` : s.label);

const COMPACT_PX = 140;

/**
 * The x range from the data itself. uPlot widens a lone time point by a whole day before a
 * scale's range function sees it (the axis then read 00:00:00 three times); a lone point, or
 * all points at one x, get a minute around them instead.
 */
function xRangeOfData(u, min, max) {
  const xs = u.data[0];
  if (!xs || xs.length === 0) return min === null || max === null || min === max ? [(min ?? 0) - 30, (min ?? 0) + 30] : [min, max];
  const lo = xs[0];
  const hi = xs[xs.length - 1];
  return hi - lo > 0 ? [lo, hi] : [lo - 30, hi + 30];
}

/** A step of 1, 2 or 5 times a power of ten, near `span` / 4 (the ends then overshoot little). */
function niceStep(span) {
  const raw = span / 4;
  const p = 10 ** Math.floor(Math.log10(raw));
  const m = raw / p;
  return (m <= 1 ? 1 : m <= 2 ? 2 : m <= 5 ? 5 : 10) * p;
}

/** [lo, hi] around [min, max], both multiples of a round step, never empty. */
export function niceEnds(min, max) {
  if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return [0, 1];
  // At least a fifth of the value (and 1): a jump height of 30 +- 0.4 mm is a flat line, not
  // a chart-high swing.
  const span = Math.max(max - min, Math.abs(max) * 0.2, 1);
  const step = niceStep(span);
  let lo = Math.floor(min / step) * step;
  let hi = Math.ceil(max / step) * step;
  if (hi - lo < step) (lo -= step / 2), (hi += step / 2);
  // Values that cannot go below zero (rates, heights, METs) are not given a negative end.
  if (min >= 0 && lo < 0) lo = 0;
  return [lo, hi];
}

/** The two end labels with the fewest decimals that still tell them apart. */
function endLabels(splits) {
  for (let n = 0; n < 3; n++) {
    const text = splits.map((v) => v.toFixed(n));
    if (new Set(text).size === splits.length) return text;
  }
  return splits.map((v) => v.toFixed(3));
}

/**
 * A line chart of (x, y) series. `series` is a list of {label, colour, unit?, points?: boolean,
 * dash?: number[]}; data is [xs, ys1, ys2, ...] in uPlot's column form.
 */
export function lineChart(el, { series, data, xLabel = "", xIsTime = false, height = 200, bars = false, yRange = null }) {
  el.replaceChildren();
  // A chart this short has room for two y labels at most: put them at the ends of a rounded range
  // (uPlot's own ticks leave one, often "0", and no scale to read the line against).
  const compact = height < COMPACT_PX;
  const opts = {
    ...sizeOf(el, height),
    scales: {
      x: { time: xIsTime, range: xRangeOfData },
      y: yRange ? { range: yRange } : compact ? { range: (u, min, max) => niceEnds(min, max) } : {},
    },
    axes: [
      {
        ...AXIS,
        label: xLabel,
        labelSize: xLabel ? 20 : 0,
        space: xIsTime ? 90 : 50, // px between ticks: room for "18:32:05"
        // Wall-clock axes as 24-hour times (uPlot's default adds the date, too long on a phone).
        values: xIsTime ? (u, splits) => splits.map((s) => new Date(s * 1000).toLocaleTimeString([], { hour12: false })) : undefined,
        ...(compact ? { size: 26 } : {}),
      },
      // One series: its name and unit on the axis, no legend. Several: a legend of names only
      // (live values would read "--" on a tablet, where there is no hover).
      {
        ...AXIS,
        size: 50,
        ...(series.length === 1 ? { label: series[0].unit || series[0].label, labelSize: 20 } : {}),
        ...(compact ? { splits: (u, i, min, max) => [min, max], values: (u, splits) => endLabels(splits) } : {}),
      },
    ],
    legend: { show: series.length > 1, live: false },
    cursor: { drag: { x: false, y: false } },
    series: [
      { label: xIsTime ? "time" : xLabel || "x" },
      ...series.map((s) => ({
        label: labelOf(s),
        stroke: s.colour,
        width: 2,
        dash: s.dash,
        fill: bars ? s.colour + "aa" : undefined,
        paths: bars ? uPlot.paths.bars({ size: [0.9, 60] }) : undefined,
        points: { show: s.points ?? !bars, size: 5, fill: s.colour },
        spanGaps: true,
      })),
    ],
  };
  const plot = new uPlot(opts, data, el);
  watchSize(el, plot, height);
  return plot;
}

/**
 * A live chart of one value over wall-clock time, keeping the last `windowS` seconds. push() is
 * cheap; the redraw happens at most once per animation frame.
 */
export class RollingChart {
  constructor(el, { label, unit = "", colour = "#ffb020", windowS = 180, height = 150, emptyText = "waiting for the first value…" }) {
    this.el = el;
    this.windowS = windowS;
    this.xs = [];
    this.ys = [];
    this._pending = false;
    this.plot = lineChart(el, {
      series: [{ label, unit, colour }],
      data: [[], []],
      xIsTime: true,
      height,
    });
    // Until the first value the chart is hidden behind a line saying what will come.
    this.empty = document.createElement("p");
    this.empty.className = "empty";
    this.empty.textContent = emptyText;
    el.after(this.empty);
    el.hidden = true;
    this.height = height;
  }

  /** Add a value at time `tS` (seconds since the epoch; default now). Missing values are skipped. */
  push(y, tS = Date.now() / 1000) {
    if (typeof y !== "number" || !Number.isFinite(y)) return;
    this.xs.push(tS);
    this.ys.push(y);
    if (this.el.hidden) {
      this.el.hidden = false;
      this.empty.hidden = true;
      this.plot.setSize(sizeOf(this.el, this.height));
    }
    while (this.xs.length && this.xs[0] < tS - this.windowS) {
      this.xs.shift();
      this.ys.shift();
    }
    if (!this._pending) {
      this._pending = true;
      requestAnimationFrame(() => {
        this._pending = false;
        this.plot.setData([this.xs, this.ys]);
      });
    }
  }

  get length() {
    return this.xs.length;
  }
}
