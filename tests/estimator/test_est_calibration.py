import numpy as np
import pytest
from est_scenes import CAMERA, board_view

from estimator.calibration import board_points, calibrate_camera, find_corners

POSES = [((0, 0), 350, (0, 0, 0)), ((20, 0), 350, (0.3, 0, 0)), ((30, 90), 330, (0, 0.4, 0)),
         ((40, 180), 330, (0.2, 0.3, 0)), ((45, 270), 320, (0, 0, 0.5)),
         ((55, 45), 300, (0.3, -0.3, 0)), ((50, 225), 320, (-0.3, 0.2, 0)),
         ((35, 30), 400, (0, 0.5, 0.3)), ((62, 135), 300, (0.1, 0, 0)),
         ((75, 315), 300, (0.2, 0, 0))]


@pytest.fixture(scope="module")
def views():
    return [board_view(d, dist, tilt, seed=i) for i, (d, dist, tilt) in enumerate(POSES)]


def rays_at(theta_deg, phi_deg):
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


def random_views(n=24, seed=0):
    rng = np.random.default_rng(seed)
    return [board_view((rng.uniform(0, 75), rng.uniform(0, 360)), rng.uniform(250, 400),
                       tuple(rng.normal(0, 0.3, 3)), seed=i) for i in range(n)]


@pytest.mark.slow
def test_recovers_known_intrinsics_and_skips_views_beyond_the_safe_angle():
    views = random_views()
    beyond = board_view((97, 0), 350)  # corners from ~80 to beyond 110 degrees
    cal = calibrate_camera(views + [beyond], (8, 5), 30.0)
    assert cal.rms_px < 0.3
    assert len(cal.used) >= 12
    assert len(views) in {i for i, _ in cal.skipped}
    assert all(reason for _, reason in cal.skipped)
    # The projection, not the coefficients (f and k trade off), is what must come back.
    theta, phi = np.meshgrid(np.linspace(0, 70, 15), np.linspace(0, 330, 12))
    rays = rays_at(theta.ravel(), phi.ravel())
    err = np.hypot(*(cal.camera.project(rays) - CAMERA.project(rays)).T)
    # Aliased synthetic corners (up to 0.4 px off) leave f and the polynomial trading off
    # by about 1 %; the back-projection is insensitive to a common scale of angles.
    assert err.mean() < 1.0 and err.max() < 2.0
    assert cal.camera.fx == pytest.approx(CAMERA.fx, rel=0.015)
    assert (cal.camera.cx, cal.camera.cy) == pytest.approx((CAMERA.cx, CAMERA.cy), abs=1.0)
    assert 60 < cal.max_off_axis_deg < 85
    assert 0.0 < cal.circle_coverage < 1.0
    report = cal.to_dict()
    assert report["used"] == list(cal.used) and "reason" in report["skipped"][0]


def test_board_points_are_row_major():
    pts = board_points((3, 2), 10.0)
    assert pts[:4].tolist() == [[0, 0, 0], [10, 0, 0], [20, 0, 0], [0, 10, 0]]


def test_find_corners_on_a_rendered_board_and_none_on_a_blank(views):
    corners = find_corners(views[0], (8, 5))
    assert corners is not None and corners.shape == (40, 2)
    assert find_corners(np.full((480, 640), 90, np.uint8), (8, 5)) is None


def test_too_few_boards_is_a_clear_error(views):
    blank = np.full((480, 640), 90, np.uint8)
    with pytest.raises(ValueError, match=r"only 2 usable checkerboard views of 4 \(need 4\)"):
        calibrate_camera([views[0], views[1], blank, blank], (8, 5), 30.0)
    with pytest.raises(ValueError, match="no images"):
        calibrate_camera([], (8, 5), 30.0)
    with pytest.raises(ValueError, match="image 1"):
        calibrate_camera([views[0], views[0][:100]], (8, 5), 30.0)
