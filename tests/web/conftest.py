"""Browser tests of web/: Debian's headless Chromium driven by Playwright, against real servers.

A real `trampoline serve` (simulated trampoline and jumper) runs as a subprocess on a free port
of 127.0.0.1 with a temporary data folder; every page is opened in a fresh browser context whose
console errors and uncaught exceptions fail the test. Screenshots go to artifacts/screenshots/.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from web_browser import CHROMIUM, CHROMIUM_ARGS, Pages, Server, estimator_problem, free_port, serve_args


# Module scope, not session: Playwright's sync API keeps its event loop running in this thread
# while open, which makes every later asyncio.run() (the Zenoh tests) fail; and a simulated server
# left running would eat a core during the rest of the suite.
@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing (Debian's chromium package; ./scripts/test.sh installs it as root)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def server(browser: Any, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """One trampoline server with the simulator, shared by the tests that do not restart it."""
    base = tmp_path_factory.mktemp("serve")
    port = free_port()
    s = Server(serve_args(port, base / "data"), port, base / "serve.log").start()
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture
def estimating_server(server: Server) -> Server:
    """The shared server, for tests that need landings: skipped (saying why) while its estimator
    cannot run, e.g. the calibration files of the configuration are missing."""
    problem = estimator_problem(server)
    if problem:
        pytest.skip(f"the server's estimator is not ready, so no landings come: {problem}")
    return server


@pytest.fixture
def pages(browser: Any) -> Iterator[Pages]:
    p = Pages(browser)
    try:
        yield p
    finally:
        p.close()
    assert not p.errors, "the pages logged errors:\n" + "\n".join(p.errors)


