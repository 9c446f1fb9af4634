"""The benchmarks run and print their figures beside a same-run baseline (tiny sizes; no timing
is asserted: bench figures are read by people, not by tests)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"


def run_bench(script: str, *args: str) -> str:
    return run_bench_streams(script, *args)[0]


def run_bench_streams(script: str, *args: str) -> tuple[str, str]:
    out = subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True,
                         text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout, out.stderr


def test_estimator_bench_times_all_three_paths_and_their_ratios():
    text = run_bench("estimator.py", "--frames", "6", "--distinct", "3", "--block", "2")
    for path in ("default", "paper", "baseline"):
        assert any(line.split()[:1] == [path] for line in text.splitlines()), text
    assert "baseline / default =" in text


def test_render_bench_compares_against_the_naive_renderer():
    text = run_bench("render.py", "--frames", "4", "--naive-frames", "1")
    assert "naive" in text.lower() and "x" in text, text


def test_analytics_bench_reports_precision_recall_against_the_baseline():
    text = run_bench("analytics.py", "--seeds", "1")
    lines = text.splitlines()
    for detector in ("analyzer", "baseline"):
        assert any(line.split()[:1] == [detector] and "P=" in line and "R=" in line for line in lines), text


def test_latency_bench_measures_ours_beside_a_bare_websocket():
    text = run_bench("latency.py", "--seconds", "1", "--source", "replay")
    assert "ours:" in text and "baseline:" in text and "ratio ours/baseline" in text, text


def test_fanout_bench_measures_ours_beside_a_bare_broadcast():
    text = run_bench("fanout.py", "--seconds", "1", "--clients", "5")
    rows = [line.split() for line in text.splitlines()]
    assert any(r[:2] == ["ours", "5"] for r in rows) and any(r[:2] == ["baseline", "5"] for r in rows), text


def test_protocol_bench_times_the_models_beside_the_plain_dict_they_replaced():
    text = run_bench("protocol.py", "--blocks", "2", "--per-block", "20")
    lines = text.splitlines()
    assert any(line.strip().startswith("model: contacts_message") and " x" in line for line in lines), text
    assert any(line.strip().startswith("baseline: dict + json.dumps for WS and again") for line in lines), text


@pytest.mark.slow  # renders a jig fit and a short session (~1-2 min on a loaded machine)
def test_feet_bench_prints_every_typed_length_for_both_methods():
    text, errors = run_bench_streams("feet.py", "--sessions", "1", "--duration", "2", "--fit-frames", "1")
    # today's method with no length typed places no foot: its mean bias prints nan, without a numpy warning
    assert "Warning" not in errors, errors
    rows = [line.split() for line in text.splitlines() if "|" in line]
    for case in ("true", "-15%", "-10%", "+10%", "+15%", "none"):
        for method in ("learned", "today"):
            assert any(r[:2] == [case, method] for r in rows), text
    assert "the estimator alone (each foot placed under its own true length)" in text, text


@pytest.mark.slow  # starts the server in its own process and times yardsticks (~40-90 s loaded)
def test_pi_budget_bench_prints_cpu_per_frame_beside_its_yardsticks_and_stops_its_server():
    text = run_bench("pi_budget.py", "--runs", "1", "--clients", "0,2", "--seconds", "1", "--warmup", "1",
                     "--frames", "20")
    assert "one MJPG decode" in text and "estimator alone" in text and "Pi 4 / this machine" in text, text
    for n in (0, 2):
        assert any(line.startswith(f"{n} clients: server CPU ") and "x one MJPG decode" in line
                   for line in text.splitlines()), text
    assert "live estimate" in text and "Pi 4 estimate:" in text, text


def test_calibration_bench_measures_a_camera_file_against_the_simulators_lens():
    camera = str(BENCH.parent / "config" / "sim" / "camera.json")
    text = run_bench("calibration.py", "--against-sim-lens", camera)
    row = next(line for line in text.splitlines() if line.startswith(f"| {camera}"))
    cells = row.split("|")[2:-1]
    assert len(cells) == 6 and all("px" in c for c in cells) and "mm" in cells[1]  # 50 deg: the 300 mm ring


def test_feet_bench_keeps_each_jumpers_frames_apart():
    """bench/feet.py --frames: sessions of two --seed values share the simulator's seeds (1000 +
    k); their frames were kept in one folder, and a run read the other jumper's frames."""
    sys.path.insert(0, str(BENCH))
    try:
        import feet
    finally:
        sys.path.remove(str(BENCH))
    a, b = feet.session_specs(1, 7)[0], feet.session_specs(1, 12)[0]
    assert a.seed == b.seed
    assert feet.frames_folder(Path("f"), a, 10) != feet.frames_folder(Path("f"), b, 10)
    assert feet.frames_folder(Path("f"), a, 10) == feet.frames_folder(Path("f"), feet.session_specs(2, 7)[0], 10)
