"""The compiled ray stage must import where numba cannot write a cache: a read-only install
with no writable home (systemd's ProtectSystem=strict + ProtectHome=yes on the Pi). numba
refuses ``cache=True`` there ("no locator available"), and the server could not start."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

MODULE = '''
from estimator.rays import compiled

@compiled(nogil=True, error_model="numpy")
def twice(x):
    return 2 * x
'''


def _run(tmp_path: Path, *, cache_writable: bool) -> subprocess.CompletedProcess[str]:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "twice_mod.py").write_text(MODULE)
    home = tmp_path / "home"
    home.mkdir()
    if not cache_writable:
        # Files where numba's cache folders would go: creating them fails even for root.
        (pkg / "__pycache__").write_text("")
        (home / ".cache").write_text("")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_"))}
    env.update(HOME=str(home), PYTHONPATH=os.pathsep.join([str(ROOT), str(pkg)]), PYTHONDONTWRITEBYTECODE="1")
    code = "import twice_mod; print(twice_mod.twice(21)); print(twice_mod.twice._cache.__class__.__name__)"
    return subprocess.run([sys.executable, "-c", code], check=False, env=env, capture_output=True, text=True, timeout=120)


def test_compiled_without_a_writable_cache_still_imports_and_runs(tmp_path):
    out = _run(tmp_path, cache_writable=False)
    assert out.returncode == 0, out.stderr[-2000:]
    value, cache = out.stdout.split()
    assert value == "42"
    assert cache == "NullCache"  # compiled at every start: no cache to write


def test_compiled_caches_where_it_can(tmp_path):
    out = _run(tmp_path, cache_writable=True)
    assert out.returncode == 0, out.stderr[-2000:]
    value, cache = out.stdout.split()
    assert value == "42" and cache == "FunctionCache"
    assert list((tmp_path / "pkg" / "__pycache__").glob("twice_mod.twice-*.nbi"))
