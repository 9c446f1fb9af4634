"""The example game client prints landings from a live server."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.server.conftest import ContactStreamSource, StreamEstimator
from tests.server.test_live_server import jump_stream

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "landing_printer.py"


def test_landing_printer_prints_landings(serve):
    stream, frames, by_frame = jump_stream(4)
    server = serve(source=ContactStreamSource(frames, rate_hz=120), estimator=StreamEstimator(by_frame))
    out = subprocess.run(
        [sys.executable, str(EXAMPLE), "--url", server.ws, "--count", "3"],
        capture_output=True, text=True, timeout=60,
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("connected to sim-1")
    assert sum(line.startswith("landing") for line in lines) == 3
