"""A gym on loopback: a router, three `trampoline serve` processes and `trampoline class`.

Multicast scouting off, explicit tcp/127.0.0.1 endpoints on free ports, tmp data folders. All
three trampolines appear with their sessions and jump counts matching their own REST summaries;
one killed with SIGKILL shows offline, and online again when restarted.
"""

import asyncio
import os
import sys
from pathlib import Path

import httpx
import pytest

from server.settings import load_settings

REPO = Path(__file__).resolve().parents[2]
# Shared with the web tests: a trampoline.toml whose [estimator] files to use instead of the defaults.
CALIBRATION_CONFIG_ENV = "TRAMPOLINE_WEB_TEST_CONFIG"
DEVICES = ("gym-a", "gym-b", "gym-c")

pytestmark = pytest.mark.slow


def tiles(body) -> dict:
    return {t["device_id"]: t for t in body["trampolines"]}


def rest_jumps(summary) -> int:
    figures = summary.get("figures") or {}
    return int(figures.get("jump_count", summary["session"]["landing_count"]))


def test_three_trampolines_in_one_class_view(tmp_path, free_port, processes, until):
    router = f"tcp/127.0.0.1:{free_port()}"
    config = tmp_path / "trampoline.toml"
    # The calibration the defaults name (or the web tests' config, when one is given), as
    # absolute paths: relative ones in a config file are taken from its own folder.
    defaults = load_settings(os.environ.get(CALIBRATION_CONFIG_ENV) or None)
    config.write_text(
        "[source]\nfps = 30.0\n"
        f'[estimator]\ncamera_file = "{defaults.resolve_path(defaults.estimator.camera_file)}"\n'
        f'correction_file = "{defaults.resolve_path(defaults.estimator.correction_file)}"\n'
        "[zenoh]\nmulticast_scouting = false\n"
    )
    ports = {d: free_port() for d in DEVICES}
    class_port = free_port()

    def serve(device: str) -> None:
        processes.start(device, [
            sys.executable, "-m", "trampoline", "serve", "--config", str(config), "--device-id", device,
            "--port", str(ports[device]), "--data-dir", str(tmp_path / device),
            "--zenoh-mode", "client", "--zenoh-connect", router, "--log-level", "warning",
        ], REPO)  # fmt: skip

    processes.start("router", [sys.executable, "scripts/zenoh_router.py", "--listen", router,
                               "--no-multicast-scouting"], REPO)
    processes.start("class", [sys.executable, "-m", "trampoline", "class", "--port", str(class_port),
                              "--zenoh-mode", "client", "--zenoh-connect", router, "--no-multicast-scouting",
                              "--offline-after", "2"], REPO)
    for device in DEVICES:
        serve(device)

    async def main():
        async with httpx.AsyncClient(timeout=5.0) as http:
            async def get(url):
                response = await http.get(url)
                response.raise_for_status()
                return response.json()

            def api(device, path):
                return f"http://127.0.0.1:{ports[device]}/api{path}"

            class_url = f"http://127.0.0.1:{class_port}/api/class"
            for device in DEVICES:
                await until(lambda d=device: get(api(d, "/health")), lambda b: b["status"] == "ok", 90, f"{device} up")
            session_ids = {}
            for device in DEVICES:
                response = await http.post(api(device, "/sessions"), json={"user": f"user-{device}", "weight_kg": 60})
                assert response.status_code == 201, response.text
                session_ids[device] = response.json()["id"]

            body = await until(lambda: get(class_url), lambda b: len(b["trampolines"]) == 3 and all(
                t["online"] and t["session"] is not None for t in b["trampolines"]), 60, "three online with sessions")
            for device, tile in tiles(body).items():
                assert tile["session"]["user"] == f"user-{device}"
                assert tile["session"]["session_id"] == session_ids[device]
                assert tile["status"]["device_id"] == device

            # Jump counts: the class view against each trampoline's own REST summary, bracketed in time.
            def settled(s):  # running with its estimator, or stopped by a stated problem
                running = s["source"]["state"] == "running" and s["estimator"]["ready"]
                return running or bool(s["source"].get("error") or s["estimator"].get("error"))

            statuses = {d: await until(lambda d=d: get(api(d, "/status")), settled, 90, f"{d} settled")
                        for d in DEVICES}
            jumping = all(s["source"]["state"] == "running" and s["estimator"]["ready"] for s in statuses.values())
            if jumping:
                for device in DEVICES:
                    summary_url = api(device, f"/sessions/{session_ids[device]}/summary.json")
                    await until(lambda u=summary_url: get(u), lambda s: rest_jumps(s) >= 2, 120, f"{device} jumping")
                for device in DEVICES:
                    summary_url = api(device, f"/sessions/{session_ids[device]}/summary.json")
                    before = rest_jumps(await get(summary_url))
                    seen = tiles(await get(class_url))[device]["session"]["jump_count"]
                    after = rest_jumps(await get(summary_url))
                    # A landing is stored before it is published, so the class view never counts more
                    # than REST does; it trails by the landings in flight (milliseconds): at most one.
                    assert seen >= 2 and before - 1 <= seen <= after, (device, before, seen, after)

            # One killed: offline (its liveliness token goes with its connection), the others stay.
            processes.stop("gym-b", kill=True)
            body = await until(lambda: get(class_url), lambda b: not tiles(b)["gym-b"]["online"], 15, "gym-b offline")
            assert tiles(body)["gym-a"]["online"] and tiles(body)["gym-c"]["online"]

            # Restarted on the same data: online again; the session it left open was closed at start-up.
            serve("gym-b")
            body = await until(lambda: get(class_url), lambda b: tiles(b)["gym-b"]["online"], 90, "gym-b back")
            assert tiles(body)["gym-b"]["session"] is None
            assert len(body["trampolines"]) == 3
            return jumping, statuses

    jumping, statuses = asyncio.run(main())
    logs = processes.stop_all()
    for name, log in logs.items():
        assert "Traceback" not in log, f"{name}:\n{log}"
    if not jumping:
        reasons = {d: (s["source"].get("error"), s["estimator"].get("error")) for d, s in statuses.items()}
        pytest.skip(f"presence and offline/online checked; jump counts not: no frames flow yet {reasons}")
