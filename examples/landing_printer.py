"""A small game client: connects to a trampoline's stream and prints every landing.

    python examples/landing_printer.py                      # ws://127.0.0.1:8000/ws
    python examples/landing_printer.py --url ws://pi.local:8000/ws --count 10

It shows the whole client side of the protocol (docs/protocol.md): read `hello`, subscribe to
the types you need, handle `landing` and `session` messages, reconnect when the server restarts.
Needs only the `websockets` package.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys

import websockets


def describe(landing: dict) -> str:
    height = landing.get("jump_height_mm")
    where = f"({landing['x_mm']:+7.1f}, {landing['y_mm']:+7.1f}) mm"
    parts = [
        f"landing #{landing['index']}" if landing.get("index") is not None else "landing (no session)",
        f"t={landing['t_s']:.2f}s",
        where,
        f"depth {landing['depth_mm']:.0f} mm",
        f"{landing['feet']} foot" if landing["feet"] == 1 else "2 feet",
    ]
    if height is not None:
        parts.append(f"jump {height:.0f} mm")
    return "  ".join(parts)


async def print_landings(url: str, count: int | None, out=sys.stdout) -> int:
    """Print landings until ``count`` of them were seen (forever when None); returns how many."""
    seen = 0
    delay = 0.5
    while count is None or seen < count:
        try:
            async with websockets.connect(url, open_timeout=5) as ws:
                hello = json.loads(await ws.recv())
                if hello.get("type") != "hello" or hello.get("protocol") != 1:
                    raise SystemExit(f"{url}: not a trampoline stream of protocol 1: {hello}")
                print(f"connected to {hello['device_id']} ({hello['fps']:.0f} fps)", file=out, flush=True)
                await ws.send(json.dumps({"type": "subscribe", "types": ["landing", "session"]}))
                delay = 0.5
                async for text in ws:
                    message = json.loads(text)
                    if message["type"] == "landing":
                        seen += 1
                        print(describe(message), file=out, flush=True)
                        if count is not None and seen >= count:
                            return seen
                    elif message["type"] == "session" and message["state"] == "stopped":
                        jumps = (message.get("figures") or {}).get("jump_count")
                        print(f"session {message['session_id']} stopped: {jumps} jumps", file=out, flush=True)
        except (OSError, websockets.ConnectionClosed, TimeoutError) as exc:
            print(f"disconnected ({exc}); retrying in {delay:.1f} s", file=sys.stderr, flush=True)
            await asyncio.sleep(delay)
            delay = min(delay * 2, 10.0)
    return seen


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="ws://127.0.0.1:8000/ws")
    parser.add_argument("--count", type=int, default=None, help="stop after this many landings")
    args = parser.parse_args(argv)
    try:
        asyncio.run(print_landings(args.url, args.count))
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
