"""Fan-out: 100 and 500 WebSocket clients on loopback at 90 Hz, ours against a bare broadcast.

For each client count, `trampoline serve --source replay` (the whole server path without
rendering or estimating, so that the 2 cores measure the fan-out) and then the bare websocket
baseline (bench/stream_load.py: same messages, same stream, `websockets.broadcast`) each serve
``--seconds`` of contacts to N clients in one client process. Prints per-client delivered rate
(median and worst), latency p50/p99 (capture -> client), the server's CPU (% of one core) and
the client process's CPU (the clients share the machine's 2 cores with the server).

    .venv/bin/python bench/fanout.py [--seconds 5] [--clients 100 500] [--hz 90]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

# First, while bench/ is still sys.path[0]: stream_load takes bench/ off the path (its scripts
# are named like our packages) and puts the repository on it.
import stream_load  # noqa: E402

cpu_seconds = stream_load.cpu_seconds
percentiles = stream_load.percentiles
run_clients = stream_load.run_clients
start_baseline = stream_load.start_baseline
start_ours = stream_load.start_ours


def measure(server, n: int, seconds: float, hz: float) -> dict:
    cpu0, own0, t0 = cpu_seconds(server.proc.pid), time.process_time(), time.monotonic()
    stats = asyncio.run(run_clients(server.url, n, seconds))
    wall = time.monotonic() - t0
    cpu = (cpu_seconds(server.proc.pid) - cpu0) / wall * 100
    own = (time.process_time() - own0) / wall * 100
    rates = [s.contacts / seconds for s in stats]
    latencies = [v for s in stats for v in s.latencies_ms]
    failed = [s.closed for s in stats if s.closed]
    return {
        "clients": n,
        "rate_median_hz": round(statistics.median(rates), 1),
        "rate_min_hz": round(min(rates), 1),
        "delivered_pct": round(100 * sum(rates) / (n * hz), 1),
        **{f"latency_{k}_ms": v for k, v in percentiles(latencies).items()},
        "server_cpu_pct": round(cpu, 1),
        "client_cpu_pct": round(own, 1),
        "failed_clients": len(failed),
        "first_failure": failed[0] if failed else None,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--clients", type=int, nargs="+", default=[100, 500])
    parser.add_argument("--hz", type=float, default=90.0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    rows = []
    for n in args.clients:
        with tempfile.TemporaryDirectory() as tmp:
            ours = start_ours("replay", Path(tmp), args.hz, queue=256)
            try:
                time.sleep(1.0)
                rows.append({"server": "ours", **measure(ours, n, args.seconds, args.hz)})
            finally:
                ours.stop()
        base = start_baseline(args.hz)
        try:
            time.sleep(0.5)
            rows.append({"server": "baseline", **measure(base, n, args.seconds, args.hz)})
        finally:
            base.stop()
    print(f"fan-out at {args.hz:g} Hz, {args.seconds:g} s per run, loopback, {os.cpu_count()} cores shared with the clients")
    print(f"{'server':9} {'clients':>7} {'rate med':>9} {'rate min':>9} {'deliv%':>7} {'p50 ms':>8} {'p99 ms':>8} {'srv CPU%':>9} {'cli CPU%':>9} {'failed':>6}")
    for r in rows:
        print(f"{r['server']:9} {r['clients']:>7} {r['rate_median_hz']:>9} {r['rate_min_hz']:>9} {r['delivered_pct']:>7} "
              f"{r['latency_p50_ms']!s:>8} {r['latency_p99_ms']!s:>8} {r['server_cpu_pct']:>9} {r['client_cpu_pct']:>9} {r['failed_clients']:>6}")
    for n in args.clients:
        o = next(r for r in rows if r["server"] == "ours" and r["clients"] == n)
        b = next(r for r in rows if r["server"] == "baseline" and r["clients"] == n)
        if o["latency_p50_ms"] and b["latency_p50_ms"]:
            print(f"{n} clients: ours/baseline latency p50 {o['latency_p50_ms'] / b['latency_p50_ms']:.1f}x, "
                  f"server CPU {o['server_cpu_pct'] / max(b['server_cpu_pct'], 0.1):.1f}x, "
                  f"delivered {o['delivered_pct']}% vs {b['delivered_pct']}%")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
