"""The soak (bench/soak.py) as a test: a real `trampoline serve` replaying simulator frames at
90 fps to 50 WebSocket clients, one slow, for SOAK_MINUTES (1 in CI: ~5,400 frames to each of
50 clients; the suite reached 25 of its 30 minutes when the compiled estimator stages added numba's
start-up to every server a test starts; the bench's own default and README's figure stay at 2).
No timing is asserted (the CI machine is shared); what must hold at any speed is."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.hardening.conftest import REPO


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_soak_no_growth_no_drops_for_well_behaved_clients(tmp_path):
    minutes = os.environ.get("SOAK_MINUTES", "1")
    out = tmp_path / "soak.json"
    run = subprocess.run([sys.executable, str(REPO / "bench" / "soak.py"), "--minutes", minutes, "--json", str(out)],
                         cwd=REPO, capture_output=True, text=True, timeout=60 * float(minutes) + 300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    print(run.stdout)  # the figures, in the test log (pytest -s or on failure)
    f = json.loads(out.read_text())
    assert f["processed_frames"] > 0 and f["failed_frames"] == 0
    assert f["fast_client_drops_max"] == 0, "a well-behaved client missed frames others got"
    assert f["frames_sent_in_window"] > 1000
    assert f["fast_clients_closed"] == 0 and f["slow_clients_closed"] == [None] * f["slow_clients"]
    assert f["closed_too_slow"] == 0  # slow is not stuck: it keeps its connection
    assert f["landings_stored"] > 0 and f["clients_with_landing_gaps"] == 0
    assert all(n > 0 for n in f["slow_client_landings"])  # events reach the slow client too
    # Bounded memory: under steady load the server's RSS does not keep growing.
    assert f["rss_growth_mib"] < 25, f["rss_samples_kib"]
