import os
import socket
import subprocess
from collections.abc import Callable

import pytest


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def free_port() -> Callable[[], int]:
    """Call it for a TCP port on 127.0.0.1 that nothing listens on right now."""
    return _free_port


class Processes:
    """Child processes of one test, each logging to its own file; all stopped at teardown."""

    def __init__(self, folder):
        self.folder = folder
        self.running: dict[str, object] = {}

    def start(self, name: str, args: list[str], cwd) -> "subprocess.Popen":
        log = open(self.folder / f"{name}.log", "a")  # noqa: SIM115 (closed in stop)
        proc = subprocess.Popen(args, cwd=cwd, stdout=log, stderr=subprocess.STDOUT,
                                env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.running[name] = (proc, log)
        return proc

    def stop(self, name: str, *, kill: bool = False) -> str:
        proc, log = self.running.pop(name)
        if kill:
            proc.kill()
        else:
            proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        log.close()
        return self.log(name)

    def log(self, name: str) -> str:
        return (self.folder / f"{name}.log").read_text(errors="replace")

    def stop_all(self) -> dict[str, str]:
        return {name: self.stop(name) for name in list(self.running)}


@pytest.fixture
def processes(tmp_path):
    procs = Processes(tmp_path)
    yield procs
    procs.stop_all()


async def _until(fetch, predicate, timeout_s: float, what: str):
    """Await ``fetch()`` until ``predicate`` holds on its result; fails after ``timeout_s``."""
    import asyncio
    import time

    import httpx

    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        try:
            last = await fetch()
            if predicate(last):
                return last
        except (httpx.HTTPError, KeyError, ValueError) as exc:
            last = exc
        await asyncio.sleep(0.1)
    raise AssertionError(f"{what}: not within {timeout_s} s; last: {last!r}")


@pytest.fixture
def until():
    """``await until(fetch, predicate, timeout_s, what)``: a bounded wait on a condition."""
    return _until
