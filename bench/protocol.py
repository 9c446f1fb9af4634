"""Per-frame cost of the protocol models: the contacts message built and encoded, ours against
the plain dict + json.dumps it replaced (kept here as the same-run baseline).

Every processed frame makes one ``contacts`` message; the server encodes it once however many
WebSocket clients and Zenoh publishers take it (``ServerMessage.text``). The baseline builds the
same dict with the same rounding and encodes it with ``json.dumps`` (as server/messages.py did
before the models), once for the WebSocket clients and once more for Zenoh (as
server/zenoh_link.py did). Paths run in rotating blocks; medians of the blocks, in microseconds
per frame of this thread's CPU time (what the processing thread spends; less disturbed than
wall time on a shared machine), and each path's ratio to the baseline. The last path reads the
cached WebSocket frame once per client, for 10 clients, as the event loop does every frame.

    .venv/bin/python bench/protocol.py [--feet 2] [--blocks 15] [--per-block 2000]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from analytics.events import FootState  # noqa: E402
from server.messages import contacts_message, feet_json  # noqa: E402


# The helpers of server/messages.py before the models, verbatim.
def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, tuple):
        return [_finite(v) for v in value]
    return value


def _rounded(value: Any, digits: int = 3) -> Any:
    value = _finite(value)
    if isinstance(value, float):
        return round(value, digits)
    return value


def baseline_message(frame: int, t_s: float, feet: tuple[FootState, ...], capture_ns: int) -> dict[str, Any]:
    """The contacts message as a plain dict, as built before the models."""
    return {
        "type": "contacts",
        "t_s": round(t_s, 4),
        "frame": frame,
        "feet": [
            {"id": int(f.id), "side": f.side, "x_mm": _rounded(float(f.x_mm), 2), "y_mm": _rounded(float(f.y_mm), 2),
             "z_mm": _rounded(float(f.z_mm), 2), "in_contact": bool(f.in_contact)}
            for f in feet
        ],
        "capture_ns": capture_ns,
    }  # fmt: skip


def _dumps(message: Any) -> str:
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--feet", type=int, default=2, help="feet on the mat in each frame")
    parser.add_argument("--blocks", type=int, default=15)
    parser.add_argument("--per-block", type=int, default=2000)
    args = parser.parse_args(argv)
    feet = tuple(
        FootState(i + 1, ("left", "right")[i % 2], -82.1234 + 160 * i, 10.4567, 41.789, True) for i in range(args.feet)
    )

    def baseline_ws(i: int) -> Any:
        return _dumps(baseline_message(i, i / 90, feet, 123456789))

    def baseline_ws_zenoh(i: int) -> Any:
        d = baseline_message(i, i / 90, feet, 123456789)
        return _dumps(d), _dumps(d).encode()

    def model_ws(i: int) -> Any:
        return contacts_message(i, i / 90, feet, 123456789).text()

    def model_ws_zenoh(i: int) -> Any:
        m = contacts_message(i, i / 90, feet, 123456789)
        return m.text(), m.text().encode()

    def baseline_recorded(i: int) -> Any:
        d = baseline_message(i, i / 90, feet, 123456789)
        return _dumps(d), _dumps(d).encode(), _dumps(d["feet"])

    def model_recorded(i: int) -> Any:
        m = contacts_message(i, i / 90, feet, 123456789)
        return m.text(), m.text().encode(), feet_json(m)

    def model_ws_clients(i: int) -> Any:
        # The event loop reads the cached frame once per WebSocket client (server.ws's sink).
        m = contacts_message(i, i / 90, feet, 123456789)
        return [m.ws_frame() for _ in range(10)]

    paths = {
        "baseline: dict + json.dumps, WS only": baseline_ws,
        "baseline: dict + json.dumps for WS and again for Zenoh": baseline_ws_zenoh,
        "model: contacts_message + text(), WS only": model_ws,
        "model: contacts_message + text(), WS and Zenoh (encoded once)": model_ws_zenoh,
        "baseline, WS + Zenoh + recorded feet row": baseline_recorded,
        "model, WS + Zenoh + recorded feet row": model_recorded,
        "model: contacts_message, framed and read by 10 WS clients": model_ws_clients,
    }
    a, b = baseline_message(7, 7 / 90, feet, 1), contacts_message(7, 7 / 90, feet, 1)
    assert json.loads(_dumps(a)) == json.loads(b.text()), "the model's JSON differs from the baseline's"
    names = list(paths)
    samples: dict[str, list[float]] = {n: [] for n in names}
    for block in range(args.blocks):
        for name in names[block % len(names):] + names[: block % len(names)]:  # rotate the order
            fn = paths[name]
            t0 = time.thread_time()
            for i in range(args.per_block):
                fn(i)
            samples[name].append((time.thread_time() - t0) / args.per_block * 1e6)
    base = statistics.median(samples[names[1]])
    print(f"contacts message with {args.feet} feet, median of {args.blocks} blocks x {args.per_block} frames "
          f"(CPU us per frame; ratio to the path before the models, WS + Zenoh):")  # fmt: skip
    for name in names:
        us = statistics.median(samples[name])
        print(f"  {name:62s} {us:7.2f} us  x{us / base:4.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
