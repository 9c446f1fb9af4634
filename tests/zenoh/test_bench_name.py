"""bench/zenoh.py must never shadow Eclipse Zenoh for a script that puts bench/ on sys.path."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_importing_zenoh_with_bench_on_the_path_gives_the_real_package():
    code = (
        "import sys; sys.path.insert(0, 'bench'); import zenoh, zenoh.handlers; "
        "assert callable(zenoh.open) and hasattr(zenoh.handlers, 'Callback'); "
        "assert sys.path[0] == 'bench'; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
