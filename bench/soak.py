"""Soak: a real `trampoline serve` at 90 fps with 50 WebSocket clients (one slow) for minutes.

    python bench/soak.py                 # 2 minutes (CI), figures printed
    python bench/soak.py --minutes 10    # the long run (or SOAK_MINUTES=10)
    python bench/soak.py --json out.json # figures also as JSON (the soak test reads them)
    python bench/soak.py --long-session 1  # an hour of standing, an hour of session, its export

Long-session mode (``--long-session HOURS``): ``trampoline serve`` on the contact replay source
(no rendering, no estimator) replayed faster than real time, so an hour of 90 fps frames takes
minutes: first someone standing on the mat with no session open, then a jumping session with
contacts recorded, then that session's contacts.csv downloaded while the live loop goes on.
Per hour of session time: server RSS growth and loop stalls (health answers and stream gaps
over 100 ms); for the export: its time, the server's peak RSS above its RSS before, and the
stream's gaps during it. (Stalls are measured with the processing thread flat out, harder
than real time.)

Frames: the simulator's own rendering of a jumping session (frames 700.. of seed 0, where the
jumper jumps), rendered once into an MJPG video and replayed in a loop at 90 fps by the
server's video source with the real estimator and analytics. (The simulator renders ~15-40
frames/s on a loaded 2-core machine, so rendering live would measure the renderer, not the
server; --live-sim does exactly that if wanted.) A session is open throughout.

For the first 20 s one client only (the baseline of the same run, and the warm-up), then all of
them. Sampled every second: the server process's RSS, the server's fps and capture-to-bus
latency (its status message), and each client's capture-to-receipt latency (``capture_ns`` is
the server's CLOCK_MONOTONIC, the same clock as ours on this machine). At the end: frames each
well-behaved client missed that another client got (drops in delivery, must be 0), gaps in each
client's landings and landings not in the database, the slow client's share, RSS growth under load.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

WARMUP_S = 20.0  # one client only until then: the baseline of the same run, and the warm-up
FIRST_JUMP_FRAME = 700  # seed 0's jumper walks for ~8 s, then jumps


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def cpu_s(pid: int) -> float:
    """User + system CPU seconds the process has used (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def render_sim_video(folder: Path, frames: int, seed: int) -> Path:
    """The simulator's frames FIRST_JUMP_FRAME.. as an MJPG video, with matching calibration files."""
    import cv2

    from estimator.camera import CameraModel
    from estimator.correction import Correction
    from simulator.live import SimulatedTrampoline
    from formats.camera_file import save_camera
    from formats.correction_file import save_correction

    sim = SimulatedTrampoline(seed=seed, fps=90.0)
    lens, mat = sim.scene.lens, sim.scene.trampoline
    save_camera(folder / "data" / "calibration" / "camera.json",
                CameraModel(lens.fx, lens.fy, lens.cx, lens.cy, lens.k1, lens.k2, lens.k3, lens.k4,
                            (lens.width, lens.height)))
    save_correction(folder / "data" / "calibration" / "correction.json",
                    Correction.nominal("default", mat.mat_distance_mm, sim.scene.feet.foot_length_mm))
    path = folder / "sim.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 90.0, (lens.width, lens.height))
    sim.index = FIRST_JUMP_FRAME
    for _ in range(frames):
        writer.write(sim.next_frame().image)
    writer.release()
    return path


@dataclass
class ClientStats:
    slow: bool
    frames: list[int] = field(default_factory=list)
    latency_ms: list[float] = field(default_factory=list)
    landings: list[int] = field(default_factory=list)
    statuses: list[dict[str, Any]] = field(default_factory=list)
    closed: str | None = None


async def run_client(url: str, stats: ClientStats, stop: asyncio.Event, slow_delay_s: float) -> None:
    import websockets

    try:
        async with websockets.connect(url, max_queue=16) as ws:
            while not stop.is_set():
                try:
                    text = await asyncio.wait_for(ws.recv(), 1.0)
                except TimeoutError:
                    continue
                now = time.monotonic_ns()
                m = json.loads(text)
                kind = m["type"]
                if kind == "contacts":
                    stats.frames.append(m["frame"])
                    if not stats.slow:
                        stats.latency_ms.append((now - m["capture_ns"]) / 1e6)
                elif kind == "landing" and m.get("index") is not None:
                    stats.landings.append(m["index"])
                elif kind == "status":
                    stats.statuses.append(m)
                if stats.slow:
                    await asyncio.sleep(slow_delay_s)
    except Exception as exc:  # a close is a finding, reported
        stats.closed = f"{type(exc).__name__}: {exc}"


def pct(values: list[float], q: float) -> float | None:
    if not values:
        return None
    values = sorted(values)
    return round(values[min(len(values) - 1, int(q / 100 * len(values)))], 2)


async def soak(args: argparse.Namespace, http: str, ws: str, pid: int) -> dict[str, Any]:
    """Baseline first (one client, which is also the warm-up), then every client until the end."""
    import httpx

    async with httpx.AsyncClient(base_url=http, timeout=10) as client:
        session = (await client.post("/api/sessions", json={"user": "soak"})).json()
    stop = asyncio.Event()
    stats = [ClientStats(slow=i < args.slow_clients) for i in range(args.clients)]
    probe = stats[args.slow_clients]  # the baseline client, fast, connected throughout
    tasks = [asyncio.create_task(run_client(ws, probe, stop, args.slow_delay_s))]
    t0 = time.monotonic()
    samples: list[dict[str, Any]] = []
    duration = args.minutes * 60.0
    load_from_s = None
    while time.monotonic() - t0 < duration:
        await asyncio.sleep(1.0)
        elapsed = time.monotonic() - t0
        if load_from_s is None and elapsed >= min(WARMUP_S, duration / 4):
            load_from_s = elapsed
            tasks += [asyncio.create_task(run_client(ws, s, stop, args.slow_delay_s)) for s in stats if s is not probe]
        samples.append({"t_s": round(elapsed, 1), "rss_kib": rss_kib(pid), "cpu_s": cpu_s(pid)})
    stop.set()
    await asyncio.gather(*tasks)
    async with httpx.AsyncClient(base_url=http, timeout=30) as client:
        await client.post(f"/api/sessions/{session['id']}/stop")
        stored = (await client.get(f"/api/sessions/{session['id']}/landings.json")).json()["landings"]
        final = (await client.get("/api/status")).json()
    return figures(args, stats, probe, samples, load_from_s or 0.0, [m["index"] for m in stored], final)


def _contiguous(indices: list[int]) -> bool:
    return indices == list(range(indices[0], indices[0] + len(indices))) if indices else True


def figures(args: argparse.Namespace, stats: list[ClientStats], probe: ClientStats, samples: list[dict[str, Any]],
            load_from_s: float, stored: list[int], final: dict[str, Any]) -> dict[str, Any]:
    fast = [s for s in stats if not s.slow]
    slow = [s for s in stats if s.slow]
    # A frame is "sent" if any client got it; a well-behaved client missing one is a delivery drop.
    # Compared over the window every fast client was connected for.
    lo = max((min(s.frames) for s in fast if s.frames), default=0)
    hi = min((max(s.frames) for s in fast if s.frames), default=-1)
    sent = set().union(*(set(f for f in s.frames if lo <= f <= hi) for s in fast))
    drops = [len(sent - set(s.frames)) for s in fast]
    start_uptime = probe.statuses[0]["uptime_s"] if probe.statuses else 0.0

    def phase(t_from: float, t_to: float) -> list[dict[str, Any]]:
        return [st for st in probe.statuses if t_from <= st["uptime_s"] - start_uptime < t_to]

    base = phase(5.0, load_from_s)  # the first seconds: imports, first frames
    load = phase(load_from_s + 5.0, float("inf"))

    def med(rows: list[dict[str, Any]], key: str, sub: str | None = None) -> float | None:
        values = [r[key][sub] if sub else r[key] for r in rows if r.get(key) is not None]
        return round(statistics.median(values), 2) if values else None

    rss = [x["rss_kib"] for x in samples if x["t_s"] >= load_from_s + 5.0] or [x["rss_kib"] for x in samples]

    def cpu_ms_per_frame(rows: list[dict[str, Any]], samples_in: list[dict[str, Any]]) -> float | None:
        # Server CPU per processed frame over a phase: what the clients cost the server itself,
        # apart from what the other processes on the machine take from it.
        if len(rows) < 2 or len(samples_in) < 2:
            return None
        frames = rows[-1]["processed_frames"] - rows[0]["processed_frames"]
        cpu = samples_in[-1]["cpu_s"] - samples_in[0]["cpu_s"]
        return round(1000 * cpu / frames, 2) if frames > 0 else None

    base_samples = [x for x in samples if 5.0 <= x["t_s"] < load_from_s]
    load_samples = [x for x in samples if x["t_s"] >= load_from_s + 5.0]
    client_latency = [v for s in fast if s is not probe for v in s.latency_ms]
    stored_set = set(stored)
    fps_base, fps_load = med(base, "fps"), med(load, "fps")
    return {
        "minutes": args.minutes,
        "clients": args.clients,
        "slow_clients": args.slow_clients,
        "target_fps": 90.0,
        "baseline_s": round(load_from_s, 1),
        "fps_median_1_client": fps_base,
        "fps_median_all_clients": fps_load,
        "fps_ratio_all_vs_1": round(fps_load / fps_base, 3) if fps_base and fps_load else None,
        "fps_min_all_clients": min((r["fps"] for r in load), default=None),
        "server_cpu_ms_per_frame_1_client": cpu_ms_per_frame(base, base_samples),
        "server_cpu_ms_per_frame_all_clients": cpu_ms_per_frame(load, load_samples),
        "processed_frames": final["processed_frames"],
        "server_dropped_frames": final["dropped_frames"],
        "failed_frames": final["failed_frames"],
        "server_latency_ms_p50_1_client": med(base, "latency_ms", "p50"),
        "server_latency_ms_p50_all_clients": med(load, "latency_ms", "p50"),
        "server_latency_ms_p99_all_clients": med(load, "latency_ms", "p99"),
        "client_latency_ms_p50": pct(client_latency, 50),
        "client_latency_ms_p99": pct(client_latency, 99),
        "rss_mib_start_of_load": round(rss[0] / 1024, 1),
        "rss_mib_end": round(rss[-1] / 1024, 1),
        "rss_mib_max": round(max(rss) / 1024, 1),
        "rss_growth_mib": round((rss[-1] - rss[0]) / 1024, 1),
        "frames_sent_in_window": len(sent),
        "fast_client_drops_max": max(drops) if drops else None,
        "fast_clients_closed": sum(s.closed is not None for s in fast),
        "landings_stored": len(stored),
        "clients_with_landing_gaps": sum(not _contiguous(s.landings) or not set(s.landings) <= stored_set
                                         for s in stats),
        "fast_client_landings_min": min((len(s.landings) for s in fast), default=0),
        "slow_client_contacts": [len(s.frames) for s in slow],
        "slow_client_landings": [len(s.landings) for s in slow],
        "slow_clients_closed": [s.closed for s in slow],
        "closed_too_slow": final["clients_closed_too_slow"],
        "rss_samples_kib": [x["rss_kib"] for x in samples],
    }


# -- long-session mode ---------------------------------------------------------------------------

FPS = 90.0
STALL_MS = 100.0  # a health answer or a stream gap longer than this counts as a loop stall


def peak_rss_kib(pid: int, reset: bool = False) -> int:
    """VmHWM (peak RSS); ``reset`` sets it to the current RSS first (Linux clear_refs 5)."""
    if reset:
        Path(f"/proc/{pid}/clear_refs").write_text("5")
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return 0


class Watch:
    """Stalls as a user would see them: the health probe's answer times (every 0.2 s) and the
    gaps between the stream's messages (a client asking for contacts at 50 Hz)."""

    def __init__(self) -> None:
        self.health_ms: list[float] = []
        self.gaps_ms: list[float] = []
        self.closed: str | None = None

    def take(self) -> tuple[list[float], list[float]]:
        h, g = self.health_ms, self.gaps_ms
        self.health_ms, self.gaps_ms = [], []
        return h, g

    async def probe(self, http: str, stop: asyncio.Event) -> None:
        import httpx

        async with httpx.AsyncClient(base_url=http, timeout=30) as client:
            while not stop.is_set():
                t0 = time.monotonic()
                await client.get("/api/health")
                self.health_ms.append((time.monotonic() - t0) * 1000.0)
                await asyncio.sleep(0.2)

    async def stream(self, ws_url: str, stop: asyncio.Event) -> None:
        import websockets

        try:
            async with websockets.connect(ws_url) as ws:
                await ws.send(json.dumps({"type": "subscribe", "types": ["contacts"]}))
                await ws.send(json.dumps({"type": "set_rate", "contacts_hz": 50}))
                last = None
                while not stop.is_set():
                    try:
                        await asyncio.wait_for(ws.recv(), 1.0)
                    except TimeoutError:
                        continue
                    now = time.monotonic()
                    if last is not None:
                        self.gaps_ms.append((now - last) * 1000.0)
                    last = now
        except Exception as exc:  # a close is a finding, reported
            self.closed = f"{type(exc).__name__}: {exc}"


def _stalls(values: list[float]) -> dict[str, Any]:
    return {"max_ms": round(max(values), 1) if values else None, "p99_ms": pct(values, 99),
            "over_100ms": sum(v > STALL_MS for v in values), "samples": len(values)}


def start_server(folder: Path, name: str, toml: str) -> tuple[subprocess.Popen[bytes], str, Any]:
    import httpx

    config = folder / f"{name}.toml"
    config.write_text(toml)
    port = free_port()
    log = (folder / f"{name}.log").open("wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "trampoline", "serve", "--host", "127.0.0.1", "--port", str(port),
         "--config", str(config), "--data-dir", str(folder / "data"), "--no-zenoh", "--log-level", "warning"],
        cwd=REPO, stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    http = f"http://127.0.0.1:{port}"
    while True:
        with contextlib.suppress(httpx.HTTPError):
            if httpx.get(http + "/api/health", timeout=1).status_code == 200:
                return proc, http, log
        if proc.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"serve did not start: {(folder / f'{name}.log').read_text()[-2000:]}")
        time.sleep(0.1)


def stop_server(proc: subprocess.Popen[bytes], log: Any) -> None:
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(10)
    log.close()


async def run_hours(http: str, pid: int, hours: float, label: str) -> dict[str, Any]:
    """Let the server process ``hours`` of 90 fps frames (as fast as it can), sampling RSS and
    stalls; figures per hour of session time (the frames' clock)."""
    import httpx

    watch, stop = Watch(), asyncio.Event()
    tasks = [asyncio.create_task(watch.probe(http, stop)),
             asyncio.create_task(watch.stream(http.replace("http", "ws") + "/ws", stop))]
    frames_total = int(hours * 3600 * FPS)
    rows: list[dict[str, Any]] = []
    t0 = time.monotonic()
    async with httpx.AsyncClient(base_url=http, timeout=30) as client:
        start = (await client.get("/api/status")).json()["processed_frames"]
        rss0 = rss_kib(pid)
        while True:
            await asyncio.sleep(2.0)
            done = (await client.get("/api/status")).json()["processed_frames"] - start
            health, gaps = watch.take()
            rows.append({"session_h": done / FPS / 3600, "rss_kib": rss_kib(pid), "health": health, "gaps": gaps})
            if done >= frames_total or time.monotonic() - t0 > 6 * 3600:
                break
        final = (await client.get("/api/status")).json()
    stop.set()
    await asyncio.gather(*tasks)
    wall = time.monotonic() - t0
    health = [v for r in rows for v in r["health"]]
    gaps = [v for r in rows for v in r["gaps"]]
    session_h = rows[-1]["session_h"]
    grow = (rows[-1]["rss_kib"] - rss0) / 1024
    return {
        f"{label}: session hours": round(session_h, 3),
        f"{label}: wall time, s (speed-up)": f"{wall:.0f} ({session_h * 3600 / wall:.1f}x real time)",
        f"{label}: server RSS start -> end, MiB": f"{rss0 / 1024:.1f} -> {rows[-1]['rss_kib'] / 1024:.1f}",
        f"{label}: RSS growth per session hour, MiB": round(grow / session_h, 1) if session_h else None,
        f"{label}: health answer (stalls > 100 ms)": _stalls(health),
        f"{label}: stream gaps at 50 Hz (stalls > 100 ms)": _stalls(gaps),
        f"{label}: stalls > 100 ms per session hour": round((sum(v > STALL_MS for v in health + gaps)) / session_h, 1)
        if session_h else None,
        f"{label}: stream client closed": watch.closed,
        f"{label}: failed frames": final["failed_frames"],
    }


async def export_under_load(http: str, pid: int, session_id: int) -> dict[str, Any]:
    """Download the long session's contacts.csv while the live loop runs (a second session open):
    time, server peak RSS, and the stream's and health probe's stalls during it."""
    import httpx

    watch, stop = Watch(), asyncio.Event()
    tasks = [asyncio.create_task(watch.probe(http, stop)),
             asyncio.create_task(watch.stream(http.replace("http", "ws") + "/ws", stop))]
    await asyncio.sleep(3.0)
    before_health, before_gaps = watch.take()
    base = peak_rss_kib(pid, reset=True)
    t0 = time.monotonic()
    size = rows = 0
    async with httpx.AsyncClient(base_url=http, timeout=600) as client:
        async with client.stream("GET", f"/api/sessions/{session_id}/contacts.csv") as r:
            async for chunk in r.aiter_bytes():
                size += len(chunk)
                rows += chunk.count(b"\n")
    took = time.monotonic() - t0
    peak = peak_rss_kib(pid)
    health, gaps = watch.take()
    stop.set()
    await asyncio.gather(*tasks)
    return {
        "export: contacts.csv rows, MiB": f"{rows - 1} rows, {size / 2**20:.1f} MiB",
        "export: time, s": round(took, 2),
        "export: server peak RSS above its RSS before, MiB": round((peak - base) / 1024, 1),
        "export: stream gaps before (during), max ms": f"{_stalls(before_gaps)['max_ms']} ({_stalls(gaps)['max_ms']})",
        "export: health answer before (during), max ms": f"{_stalls(before_health)['max_ms']} ({_stalls(health)['max_ms']})",
    }


def long_session(args: argparse.Namespace) -> dict[str, Any]:
    """Hours of standing with no session, then hours of a jumping session, then its export."""
    import httpx

    hours = args.long_session
    out: dict[str, Any] = {}
    base = "[source]\nkind = 'replay'\nrealtime = false\nreplay = '{pattern}'\n[zenoh]\nenabled = false\n"
    with tempfile.TemporaryDirectory(prefix="soak-long-") as tmp:
        folder = Path(tmp)
        proc, http, log = start_server(folder, "standing", base.format(pattern="standing"))
        try:
            out |= asyncio.run(run_hours(http, proc.pid, hours, "standing, no session"))
        finally:
            stop_server(proc, log)
        proc, http, log = start_server(folder, "jumping", base.format(pattern="jumps"))
        try:
            session = httpx.post(http + "/api/sessions", json={"user": "soak"}).json()["id"]
            out |= asyncio.run(run_hours(http, proc.pid, hours, "jumping, session open"))
            stopped = httpx.post(f"{http}/api/sessions/{session}/stop", timeout=60).json()
            out["jumping: landings stored"] = stopped["landing_count"]
            httpx.post(http + "/api/sessions", json={"user": "live"})  # the live loop goes on meanwhile
            out |= asyncio.run(export_under_load(http, proc.pid, session))
        finally:
            stop_server(proc, log)
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=float(os.environ.get("SOAK_MINUTES", "2")))
    p.add_argument("--clients", type=int, default=50)
    p.add_argument("--slow-clients", type=int, default=1)
    p.add_argument("--slow-delay-s", type=float, default=0.1, help="the slow client's pause after each message")
    p.add_argument("--loop-frames", type=int, default=180, help="simulator frames rendered into the looped video")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--live-sim", action="store_true", help="render live instead of replaying (measures the renderer)")
    p.add_argument("--json", type=Path, help="also write the figures here")
    p.add_argument("--long-session", type=float, metavar="HOURS",
                   help="long-session mode: HOURS of session time each (frames replayed faster than real "
                        "time): standing with no session, then a jumping session, then its export")
    args = p.parse_args(argv)
    if args.long_session:
        result = long_session(args)
        width = max(len(k) for k in result)
        for key, value in result.items():
            print(f"{key:<{width}}  {value}")
        if args.json:
            args.json.write_text(json.dumps(result, indent=2) + "\n")
        return 0

    with tempfile.TemporaryDirectory(prefix="soak-") as tmp:
        folder = Path(tmp)
        t = time.monotonic()
        video = render_sim_video(folder, 1 if args.live_sim else args.loop_frames, args.seed)
        print(f"soak: rendered {args.loop_frames} simulator frames in {time.monotonic() - t:.0f} s", flush=True)
        port = free_port()
        source = ["--source", "sim"] if args.live_sim else ["--source", str(video), "--loop"]
        log = (folder / "serve.log").open("wb")
        proc = subprocess.Popen(
            [sys.executable, "-m", "trampoline", "serve", "--host", "127.0.0.1", "--port", str(port),
             "--data-dir", str(folder / "data"), "--no-zenoh", "--log-level", "warning", *source],
            cwd=REPO, stdout=log, stderr=subprocess.STDOUT,
        )
        try:
            import httpx

            deadline = time.monotonic() + 60
            while True:
                with contextlib.suppress(httpx.HTTPError):
                    if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1).status_code == 200:
                        break
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise SystemExit(f"serve did not start: {(folder / 'serve.log').read_text()[-2000:]}")
                time.sleep(0.1)
            print(f"soak: {args.clients} clients ({args.slow_clients} slow) for {args.minutes:g} min", flush=True)
            result = asyncio.run(soak(args, f"http://127.0.0.1:{port}", f"ws://127.0.0.1:{port}/ws", proc.pid))
        finally:
            stop_server(proc, log)
    shown = {k: v for k, v in result.items() if k != "rss_samples_kib"}
    width = max(len(k) for k in shown)
    for key, value in shown.items():
        print(f"{key:<{width}}  {value}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
