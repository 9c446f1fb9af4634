// The trampoline stream in the browser: one WebSocket, JSON text frames, one `type` per message
// (docs/protocol.md). This module is the whole client side of the protocol that every page and the
// demo game use, so it is meant to be read:
//
//   const stream = new TrampolineStream({ types: ["landing", "session"], contactsHz: 30 });
//   stream.on("hello", (m) => console.log("device", m.device_id, "fps", m.fps));
//   stream.on("landing", (m) => console.log("landed at", m.x_mm, m.y_mm, "depth", m.depth_mm));
//   stream.on("state", (s) => console.log("connection", s.state));
//   stream.start();
//
// What it adds to a bare WebSocket, and why:
// - reconnection with exponential backoff and jitter, because the server restarts (a new
//   calibration, an update) and a coach's tablet must not need a reload; the jitter keeps a class of
//   thirty tablets from knocking at the same instant;
// - a watchdog: the server sends `status` about once a second, so a silent socket is a dead one
//   (a Wi-Fi drop can leave a socket that never reports an error);
// - the client's preferences (subscribe, set_rate) sent again after every reconnect;
// - ping/pong round-trip time and per-type message rates, which the pages show.

/** The WebSocket URL of a path on the server that served this page (ws: or wss:). */
export function streamUrl(path = "/ws") {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  return `${proto}//${location.host}${path}`;
}

/** Delay before reconnect attempt `attempt` (0, 1, ...): doubling from initialMs up to maxMs, times a random 0.5..1. */
export function backoffDelayMs(attempt, initialMs, maxMs, random = Math.random) {
  const base = Math.min(maxMs, initialMs * 2 ** Math.min(attempt, 30));
  return Math.round(base * (0.5 + 0.5 * random()));
}

export class TrampolineStream {
  /**
   * @param {object} [options]
   * @param {string} [options.url] ws:// URL; default: /ws on this page's server.
   * @param {string[]|null} [options.types] message types to receive (null: all the server sends).
   * @param {number|null} [options.contactsHz] ask for at most this many `contacts` a second.
   * @param {number} [options.initialDelayMs] first reconnect delay.
   * @param {number} [options.maxDelayMs] longest reconnect delay.
   * @param {number} [options.pingEveryMs] round-trip probe period; 0 turns pings off.
   * @param {number} [options.silenceMs] reconnect when nothing arrives for this long; 0 turns the watchdog off.
   * @param {string} [options.readyOn] the message type that proves the server works ("hello" on /ws;
   *   the class view's /ws/class has no hello and starts with "class").
   */
  constructor({
    url = streamUrl(),
    types = null,
    contactsHz = null,
    initialDelayMs = 500,
    maxDelayMs = 8000,
    pingEveryMs = 2000,
    silenceMs = 6000,
    readyOn = "hello",
  } = {}) {
    this.readyOn = readyOn;
    this.url = url;
    this.types = types;
    this.contactsHz = contactsHz;
    this.initialDelayMs = initialDelayMs;
    this.maxDelayMs = maxDelayMs;
    this.pingEveryMs = pingEveryMs;
    this.silenceMs = silenceMs;

    this.state = "idle"; // idle | connecting | connected | reconnecting | closed
    this.hello = null; // the last `hello`: device id, fps, calibration, open session
    this.rttMs = null; // last ping round trip
    this.retryInMs = null; // while reconnecting: the delay chosen
    this.rates = {}; // messages per second by type, over the last second

    this._handlers = new Map();
    this._ws = null;
    this._attempt = 0;
    this._timers = new Set();
    this._lastMessageAt = 0;
    this._pingId = 0;
    this._pingsSent = new Map();
    this._counts = {};
    this._stopped = true;
  }

  /** Call `handler(message)` for each message of `type`; "*" for every message, "state" for connection changes. */
  on(type, handler) {
    if (!this._handlers.has(type)) this._handlers.set(type, new Set());
    this._handlers.get(type).add(handler);
    return () => this._handlers.get(type).delete(handler);
  }

  start() {
    if (!this._stopped) return;
    this._stopped = false;
    this._every(1000, () => this._rollRates());
    if (this.pingEveryMs > 0) this._every(this.pingEveryMs, () => this._ping());
    if (this.silenceMs > 0) this._every(1000, () => this._watchdog());
    this._connect();
  }

  stop() {
    this._stopped = true;
    for (const t of this._timers) clearTimeout(t), clearInterval(t);
    this._timers.clear();
    if (this._ws) this._ws.close(1000, "client stopped");
    this._setState("closed");
  }

  /** Send one client message (an object with a `type`); dropped while disconnected. Returns whether it was sent. */
  send(message) {
    if (!this._ws || this._ws.readyState !== WebSocket.OPEN) return false;
    this._ws.send(JSON.stringify(message));
    return true;
  }

  /** Change the contact rate now and after every reconnect. */
  setContactsRate(hz) {
    this.contactsHz = hz;
    this.send({ type: "set_rate", contacts_hz: hz });
  }

  _connect() {
    this._setState(this._attempt === 0 ? "connecting" : "reconnecting");
    let ws;
    try {
      ws = new WebSocket(this.url);
    } catch (err) {
      this._emit("error", { type: "error", code: "connect", message: String(err) });
      this._scheduleReconnect();
      return;
    }
    this._ws = ws;
    ws.onopen = () => {
      this._lastMessageAt = performance.now();
      // Preferences first, so the first burst already has the rate we want.
      if (this.types) this.send({ type: "subscribe", types: this.types });
      if (this.contactsHz) this.send({ type: "set_rate", contacts_hz: this.contactsHz });
    };
    ws.onmessage = (event) => this._receive(event.data);
    ws.onclose = () => {
      if (this._ws !== ws) return;
      this._ws = null;
      if (!this._stopped) this._scheduleReconnect();
    };
    // onerror is always followed by onclose, where the reconnect happens.
    ws.onerror = () => {};
  }

  _receive(text) {
    this._lastMessageAt = performance.now();
    let message;
    try {
      message = JSON.parse(text);
    } catch {
      return; // not ours to fix; the server never sends this
    }
    if (!message || typeof message.type !== "string") return;
    this._counts[message.type] = (this._counts[message.type] || 0) + 1;
    if (message.type === "hello") this.hello = message;
    if (message.type === this.readyOn && this.state !== "connected") {
      this._attempt = 0; // a server that says hello is a working server: next drop starts from a short delay
      this.retryInMs = null;
      this._setState("connected");
    } else if (message.type === "error") {
      // The server refused one of our messages: a bug in this client, so say it loudly.
      console.error(`server refused a message: ${message.code}: ${message.message}`);
    } else if (message.type === "pong") {
      const sentAt = this._pingsSent.get(message.id);
      if (sentAt !== undefined) {
        this.rttMs = performance.now() - sentAt;
        this._pingsSent.delete(message.id);
      }
    }
    this._emit(message.type, message);
    this._emit("*", message);
  }

  _scheduleReconnect() {
    const delay = backoffDelayMs(this._attempt, this.initialDelayMs, this.maxDelayMs);
    this._attempt += 1;
    this.retryInMs = delay;
    this._setState("reconnecting");
    const t = setTimeout(() => {
      this._timers.delete(t);
      if (!this._stopped) this._connect();
    }, delay);
    this._timers.add(t);
  }

  _ping() {
    this._pingId += 1;
    if (this.send({ type: "ping", id: this._pingId })) this._pingsSent.set(this._pingId, performance.now());
    // Forget pings that will never be answered (a reconnect lost them).
    for (const id of this._pingsSent.keys()) if (id < this._pingId - 5) this._pingsSent.delete(id);
  }

  _watchdog() {
    if (this.state !== "connected" || !this._ws) return;
    if (performance.now() - this._lastMessageAt > this.silenceMs) this._ws.close(4000, "silent");
  }

  _rollRates() {
    this.rates = this._counts;
    this._counts = {};
  }

  _every(ms, fn) {
    const t = setInterval(fn, ms);
    this._timers.add(t);
  }

  _setState(state) {
    if (state === this.state && state !== "reconnecting") return;
    this.state = state;
    this._emit("state", { state, retryInMs: this.retryInMs, attempt: this._attempt });
  }

  _emit(type, payload) {
    const handlers = this._handlers.get(type);
    if (!handlers) return;
    for (const handler of handlers) {
      try {
        handler(payload);
      } catch (err) {
        // One page widget failing must not stop the stream for the others.
        console.error(`handler for ${type} failed:`, err);
      }
    }
  }
}

/**
 * Maps the server's stream time (`t_s` of contacts and landings) onto this page's clock
 * (performance.now() in seconds). The offset is the smallest arrival delay seen recently, which
 * is the best estimate of transport delay plus clock difference; it restarts when the server's
 * time jumps (a session start resets t_s to 0).
 */
export class ServerClock {
  constructor({ windowS = 5 } = {}) {
    this.windowS = windowS;
    this.offsetS = null;
    this._samples = [];
  }

  /** Feed the `t_s` of a message as it arrives. */
  observe(tS, nowS = performance.now() / 1000) {
    if (typeof tS !== "number" || !Number.isFinite(tS)) return;
    const offset = nowS - tS;
    if (this.offsetS !== null && Math.abs(offset - this.offsetS) > 1.0) this._samples = [];
    this._samples.push([nowS, offset]);
    while (this._samples.length && this._samples[0][0] < nowS - this.windowS) this._samples.shift();
    this.offsetS = Math.min(...this._samples.map((s) => s[1]));
  }

  /** This page's clock (seconds) at server time `tS`, or null before the first observation. */
  toLocal(tS) {
    return this.offsetS === null ? null : tS + this.offsetS;
  }
}
