"""Glass-to-client latency: capture timestamp -> a loopback WebSocket client receiving the contact.

Runs `trampoline serve` (default: the simulator and the estimator, as shipped) and one client for
``--seconds``, then a bare websocket server broadcasting the same contacts messages from the same
contact stream (bench/stream_load.py) to one client: the transport's own latency. Prints p50/p99
of both, their ratio, and the server's per-stage breakdown from /api/status.

    .venv/bin/python bench/latency.py [--seconds 10] [--source sim|replay|FILE] [--hz 90]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import tempfile
import time
from pathlib import Path

# First, while bench/ is still sys.path[0]: stream_load takes bench/ off the path (its scripts
# are named like our packages) and puts the repository on it.
import stream_load  # noqa: E402

import httpx  # noqa: E402
percentiles = stream_load.percentiles
run_clients = stream_load.run_clients
start_baseline = stream_load.start_baseline
start_ours = stream_load.start_ours


def measure(server, seconds: float) -> dict:
    stats = asyncio.run(run_clients(server.url, 1, seconds))[0]
    return {"contacts": stats.contacts, "rate_hz": round(stats.contacts / seconds, 1),
            **percentiles(stats.latencies_ms), "error": stats.closed}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--source", default="sim")
    parser.add_argument("--hz", type=float, default=90.0)
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        ours = start_ours(args.source, Path(tmp), args.hz)
        try:
            # The simulator builds its ray tables first: measure once frames flow (at most 120 s).
            deadline = time.monotonic() + 120
            status_url = f"http://127.0.0.1:{ours.port}/api/status"
            while httpx.get(status_url, timeout=10).json()["processed_frames"] < 30:
                if time.monotonic() > deadline:
                    raise SystemExit("the source delivered no frames in 120 s")
                time.sleep(0.5)
            results["ours"] = measure(ours, args.seconds)
            status = httpx.get(status_url, timeout=10).json()
        finally:
            ours.stop()
    base = start_baseline(args.hz)
    try:
        results["baseline"] = measure(base, args.seconds)
    finally:
        base.stop()
    o, b = results["ours"], results["baseline"]
    stages = {k: v["p50"] for k, v in status.get("stage_ms", {}).items()}
    print(f"glass-to-client latency, {args.source} source at {args.hz:g} Hz, {args.seconds:g} s each, loopback")
    print(f"  ours:     p50 {o['p50']} ms  p99 {o['p99']} ms  ({o['contacts']} contacts, {o['rate_hz']} Hz)")
    print(f"  baseline: p50 {b['p50']} ms  p99 {b['p99']} ms  ({b['contacts']} contacts, bare websocket broadcast)")
    if o["p50"] and b["p50"]:
        print(f"  ratio ours/baseline: p50 {o['p50'] / b['p50']:.1f}x  p99 {o['p99'] / b['p99']:.1f}x")
    print("  server stages, p50 ms: " + ", ".join(f"{k} {v}" for k, v in stages.items()))
    print(f"  server capture->bus latency: {status.get('latency_ms')}")
    print(f"  server fps {status.get('fps')}, dropped frames {status.get('dropped_frames')}, "
          f"estimator ready {status.get('estimator', {}).get('ready')}")
    results["stages_p50_ms"] = stages
    results["server_status"] = {k: status.get(k) for k in ("fps", "dropped_frames", "latency_ms", "estimator")}
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
