"""calibrate_camera on lenses that are not the simulator's: the shared real photographs (one
~184 degree lens, full size and letterboxed 640x480) and simulated lenses of 160, 190 and 220
degrees. The real-photo targets are relative to plain cv2.fisheye.calibrate on the same views."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from estimator.calibration import calibrate_camera, opencv_baseline
from estimator.camera import rising_limit_deg
from simulator.surround import textured_surround

ROOT = Path(__file__).resolve().parents[2]
REAL = Path("/work/shared/data/real-fisheye")
if not REAL.exists():
    REAL = ROOT.parent.parent / "shared" / "data" / "real-fisheye"
needs_real = pytest.mark.skipif(not (REAL / "urban_fisheye1").exists(), reason="shared real fisheye photos not here")


def _load(folder: Path):
    meta = json.loads((folder / "board.json").read_text())
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(folder.glob("*.png"))]
    return images, tuple(meta["inner_corners"]), float(meta["square_mm"])


@pytest.fixture(scope="module")
def real_full():
    images, pattern, square = _load(REAL / "urban_fisheye1")
    return images, pattern, square, calibrate_camera(images, pattern, square)


@needs_real
@pytest.mark.slow
@pytest.mark.timeout(1800)  # ~1 min on an idle machine; the 2-core box shared by 8 took 5+
def test_real_lens_every_view_used_and_as_accurate_as_opencv(real_full):
    images, pattern, square, cal = real_full
    base = opencv_baseline(images, pattern, square)
    assert len(cal.used) >= base.views_with_board - 1  # one outlier allowed
    assert base.best is not None and cal.rms_px <= 1.25 * base.best[0]
    cam = cal.camera
    # What the README measured with OpenCV: fx ~ 336.9, centre ~ (543.3, 377.6).
    assert cam.fx == pytest.approx(336.9, rel=0.01)
    assert (cam.cx, cam.cy) == pytest.approx((543.3, 377.6), abs=3.0)
    # Honest validity: where the curve still rises, and no further than the data supports.
    assert cam.max_angle_deg <= rising_limit_deg(cam.k1, cam.k2, cam.k3, cam.k4)
    assert cal.max_off_axis_deg < cam.max_angle_deg <= cal.max_off_axis_deg + 5.0 + 1e-9
    # The circle (~184 degrees across, the README says) is cut by the frame; not black around.
    assert cal.circle is not None and not cal.circle.inside_frame
    # The edge lies beyond max_angle_deg (corners + 5 degrees: the circle, seen over a quarter of
    # its length, does not bound it), where off_axis_deg refuses: extrapolate the curve itself.
    edge = float(np.degrees(cam.undistort_angle(np.array([cal.circle.radius / cam.fx]))[0]))
    # Only ~25 % of its edge is in the frame (the left and right arcs): its centre height and
    # radius are loose, and the reported uncertainty says so.
    assert 2 * edge == pytest.approx(184.0, abs=8.0)
    assert cal.circle.sigma_radius_px >= 0.3


@needs_real
@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_real_lens_letterboxed_agrees_with_full_size_mapped_to_640x480(real_full):
    images, pattern, square, full = real_full
    small_images, _, _ = _load(REAL / "urban_fisheye1_640x480")
    small = calibrate_camera(small_images, pattern, square)
    assert len(small.used) >= len(images) - 1
    # As accurate as OpenCV at this size too (its classic detector fails here: SB is the baseline).
    base = opencv_baseline(small_images, pattern, square)
    assert base.best is not None and small.rms_px <= 1.25 * base.best[0]
    assert small.camera.max_angle_deg <= rising_limit_deg(small.camera.k1, small.camera.k2, small.camera.k3,
                                                          small.camera.k4)
    box = json.loads((REAL / "urban_fisheye1_640x480" / "letterbox.json").read_text())
    mapped = full.camera.resized((640, 480))
    # The default mapping is the letterbox the README's copies were made with.
    assert mapped.fx / full.camera.fx == pytest.approx(box["scale_x"], rel=1e-9)
    assert small.camera.fx == pytest.approx(mapped.fx, rel=0.005)
    assert small.camera.fy == pytest.approx(mapped.fy, rel=0.005)
    assert (small.camera.cx, small.camera.cy) == pytest.approx((mapped.cx, mapped.cy), abs=1.0)


@needs_real
@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_cli_report_png_and_frame_size(tmp_path):
    out = subprocess.run([sys.executable, "-m", "trampoline", "calibrate-camera", str(REAL / "urban_fisheye1"),
                          "-o", str(tmp_path / "camera.json"), "--report", str(tmp_path / "report.png"),
                          "--frame-size", "640x480"], capture_output=True, text=True, timeout=1200, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "scaled by 0.61725 x 0.61697 and padded by 1 px left, 0 px top" in out.stdout
    assert "mat's field (to 65 deg off-axis)" in out.stdout and "valid to" in out.stdout
    data = json.loads((tmp_path / "camera.json").read_text())
    assert data["image_size"] == [640, 480] and data["calibration"]["calibrated_image_size"] == [1032, 778]
    assert len(data["calibration"]["per_view_rms_px"]) == len(data["calibration"]["used"])
    png = (tmp_path / "report.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


@needs_real
@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_real_lens_with_a_bright_textured_surround_letterboxed(real_full):
    """The letterboxed copies with the surround of the lit disk (and the padding) replaced by a
    bright texture: every view is used and the lens is the one the plain copies give; the image
    circle is not taken for the frame. (Its radius is not pinned: only the left and right slivers
    of it are in the frame, and the circle found there is r 335 px for the 319 drawn, with an
    uncertainty of 0.4 px that does not cover it (0.9 px since the bootstrap over arcs, still
    not): a known gap, docs/calibration.md.)"""
    _, pattern, square, full = real_full
    images, _, _ = _load(REAL / "urban_fisheye1_640x480")
    plain = full.camera.resized((640, 480))
    c = full.circle
    box = json.loads((REAL / "urban_fisheye1_640x480" / "letterbox.json").read_text())
    disk = (c.cx * box["scale_x"] + box["pad_left"], c.cy * box["scale_y"] + box["pad_top"],
            c.radius * box["scale_x"])
    cal = calibrate_camera(textured_surround(images, disk), pattern, square)
    assert len(cal.used) >= len(images) - 1
    assert cal.circle is None or cal.circle.radius < 0.9 * math.hypot(640, 480) / 2
    assert cal.camera.fx == pytest.approx(plain.fx, rel=0.005)
    assert (cal.camera.cx, cal.camera.cy) == pytest.approx((plain.cx, plain.cy), abs=1.0)


def _simulated_set(tmp_path: Path, fov: float, count: int, seed: int):
    from simulator.lens import lens_for_fov
    from simulator.scene import LensParams, SceneParams
    from simulator.writers import write_board_set

    lens = LensParams() if fov == 220 else lens_for_fov(fov, projection="equisolid" if fov < 180 else "equidistant")
    write_board_set(tmp_path, count=count, seed=seed, scene=SceneParams(lens=lens),
                    max_theta_deg=min(100.0, fov / 2 - 10))
    images, pattern, square = _load(tmp_path)
    truth = json.loads((tmp_path / "board_truth.json").read_text())["views"]
    return lens, images, pattern, square, truth


@pytest.mark.slow
@pytest.mark.timeout(1800)
@pytest.mark.parametrize("fov", [160.0, 190.0, 220.0])
def test_simulated_lens_recovered_with_every_view(tmp_path, fov):
    lens, images, pattern, square, truth = _simulated_set(tmp_path, fov, count=12, seed=int(fov))
    cal = calibrate_camera(images, pattern, square)
    not_found = {i for i, why in cal.skipped if "no checkerboard" in why}
    assert len(cal.used) == len(images) - len(not_found)  # every view with a board is used
    assert len(not_found) <= 2
    cam = cal.camera
    assert cam.fx == pytest.approx(lens.fx, rel=0.002) and cam.fy == pytest.approx(lens.fy, rel=0.002)
    assert (cam.cx, cam.cy) == pytest.approx((lens.cx, lens.cy), abs=0.3)
    reached = max(v["max_theta_deg"] for i, v in enumerate(truth) if i in cal.used)
    assert cal.max_off_axis_deg == pytest.approx(reached, abs=1.0)
    assert cam.max_angle_deg <= lens.max_theta_deg + 1.0


def test_report_labels_name_each_view_by_its_file():
    """The report's board labels were the stems' last 6 characters: 'rd_024', 'eye1_1'."""
    from trampoline.calibration_report import view_labels

    assert view_labels(["board_000.png", "board_024.png"]) == ["000", "024"]
    assert view_labels(["Fisheye1_1.png", "Fisheye1_10.png", "Fisheye1_2.png"]) == ["1", "10", "2"]
    assert view_labels(["board_010.png", "board_011.png"]) == ["010", "011"]  # never cut into the numbers
    assert view_labels(["left.png", "right.png"]) == ["left", "right"] and view_labels(["a.png"]) == ["a"]


# A board pose of `trampoline simulate boards --count 25 --seed 101` before the simulator kept
# boards inside the lens: its corners reach 114 degrees, 4 beyond the lens' 110 degree edge.
CUT_POSE = ([[0.6338183204635539, -0.7154268425972948, -0.2940047100575521],
             [0.6177811245650795, 0.23951550757371096, 0.7489851826056466],
             [-0.4654254169852196, -0.6563510908979837, 0.593786516099146]],
            [158.31876153915587, -351.34648575574926, 132.2257896108033])


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_a_board_cut_by_the_lens_edge_is_used_with_the_corners_inside_it(tmp_path):
    """The board is found only in a rectified view, with its corners beyond the lens' edge
    (in the dark) placed 2-9 px off by the detector's grid: the whole view used to be dropped
    as an outlier (1.15 px on the 25-view set it came from). Its lit corners are measured; those
    are used, the ones in the dark left out."""
    from simulator.boards import Board, BoardPose, render_board
    from simulator.scene import SceneParams
    from simulator.writers import write_board_set

    write_board_set(tmp_path, count=8, seed=11, max_theta_deg=100.0)
    images, pattern, square = _load(tmp_path)
    rng = np.random.default_rng(0)
    cut = render_board(SceneParams(), Board(), BoardPose(np.array(CUT_POSE[0]), np.array(CUT_POSE[1])), rng)
    images.append(cv2.cvtColor(cut, cv2.COLOR_BGR2GRAY))
    cal = calibrate_camera(images, pattern, square)
    cut_index = len(images) - 1
    assert cut_index in cal.used, cal.skipped
    k = cal.used.index(cut_index)
    assert 1 <= cal.corners_left_out[k] <= 10 and cal.per_view_rms_px[k] < 0.3
    assert cal.per_view_max_deg[k] < SceneParams().lens.max_theta_deg  # no corner from the dark beyond the edge
    assert cal.to_dict()["corners_left_out"][k] == cal.corners_left_out[k]
    assert len(cal.used) == len(images)


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_a_lens_the_code_never_saw(tmp_path):
    """A 200 degree stereographic-like lens (the simulator's is near equidistant) at 960x720, its
    principal point (+23, -16) px off the image centre and its image circle inside the frame, in
    a bright textured surround with text: nothing here was tuned on it."""
    from simulator.lens import FisheyeCamera, lens_for_fov
    from simulator.scene import MountParams, SceneParams
    from simulator.writers import write_board_set

    lens = lens_for_fov(200.0, width=960, height=720, projection="stereographic", circle_fraction=0.9,
                        centre_offset=(23.0, -16.0))
    write_board_set(tmp_path, count=8, seed=7, scene=SceneParams(lens=lens), max_theta_deg=90.0)
    images, pattern, square = _load(tmp_path)
    edge_r = lens.fx * float(FisheyeCamera.from_params(lens, MountParams()).distort(np.radians(lens.max_theta_deg)))
    images = textured_surround(images, (lens.cx, lens.cy, edge_r + 1.0))
    cal = calibrate_camera(images, pattern, square)
    not_found = {i for i, why in cal.skipped if "no checkerboard" in why}
    assert len(cal.used) == len(images) - len(not_found) and len(not_found) <= 1
    cam = cal.camera
    assert cam.fx == pytest.approx(lens.fx, rel=0.002) and cam.fy == pytest.approx(lens.fy, rel=0.002)
    assert (cam.cx, cam.cy) == pytest.approx((lens.cx, lens.cy), abs=0.3)
    assert cal.circle is not None and cal.circle.radius == pytest.approx(edge_r + 1.0, abs=2.0)
    assert cam.max_angle_deg <= lens.max_theta_deg + 0.5
