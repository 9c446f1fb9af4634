import math

import cv2
import numpy as np
import pytest
from est_scenes import CAMERA, board_view

from estimator.calibration import board_points, calibrate_camera, corner_candidates, find_corners
from estimator.camera import CameraModel
from estimator.fisheye_fit import fit_fisheye, pose_from_rays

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


def _rot(rv):
    rv = np.asarray(rv, float)
    a = np.linalg.norm(rv)
    if a < 1e-12:
        return np.eye(3)
    k = rv / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx


def synthetic_views(camera, directions_deg, obj, distance=300.0, seed=0):
    """Exact corners of a board facing the camera from each (off-axis, azimuth) direction."""
    rng = np.random.default_rng(seed)
    out = []
    centre = obj.mean(axis=0)
    for th, ph in directions_deg:
        d = rays_at(th, ph)
        z = -d
        x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
        x /= np.linalg.norm(x)
        r = np.stack([x, np.cross(z, x), z], axis=1) @ _rot(rng.normal(0, 0.25, 3))
        pts = (obj - centre) @ r.T + distance * d
        out.append(camera.project(pts))
    return out


def test_board_points_are_row_major():
    pts = board_points((3, 2), 10.0)
    assert pts[:4].tolist() == [[0, 0, 0], [10, 0, 0], [20, 0, 0], [0, 10, 0]]


def test_find_corners_on_a_rendered_board_and_none_on_a_blank(views):
    corners = find_corners(views[0], (8, 5))
    assert corners is not None and corners.shape == (40, 2)
    assert find_corners(np.full((480, 640), 90, np.uint8), (8, 5)) is None


def test_both_detectors_are_tried_and_agree_on_a_clean_board(views):
    found = corner_candidates(views[2], (8, 5))
    assert set(found) == {"sb", "sb+subpix", "classic"}
    # The same corners (each detector may start the grid at the opposite end: each set gets
    # its own pose, so either order is a valid labelling of the board).
    sb, classic = found["sb"], found["classic"]
    assert min(np.abs(sb - classic).max(), np.abs(sb - classic[::-1]).max()) < 1.0


def test_pose_from_rays_is_exact_for_a_board_beyond_90_degrees():
    obj = board_points((8, 5), 30.0)
    cam = CameraModel(120.0, 120.0, 320.0, 240.0, image_size=(640, 480), max_angle_deg=120.0)
    (corners,) = synthetic_views(cam, [(100.0, 30.0)], obj)
    rays = cam.unproject(corners)
    assert np.degrees(np.arccos(rays[:, 2])).max() > 100
    rvec, tvec = pose_from_rays(obj, rays)
    pts = obj @ _rot(rvec).T + tvec
    np.testing.assert_allclose(cam.project(pts), corners, atol=1e-6)


@pytest.mark.parametrize("fov_deg", [pytest.param(160.0, marks=pytest.mark.slow), 190.0,
                                     pytest.param(220.0, marks=pytest.mark.slow)])
def test_the_solver_recovers_a_lens_from_exact_corners_to_its_edge(fov_deg):
    """From nothing but corners (no assumed field of view): an equisolid-like lens of each
    field, boards out to 3 degrees from its edge, beyond 90 degrees for the wider two."""
    half = math.radians(fov_deg / 2)
    f = 235.0 / (2 * math.sin(half / 2))  # equisolid r = 2 f sin(theta / 2), circle of 235 px
    theta = np.linspace(1e-3, half, 200)
    # Kannala-Brandt coefficients of that lens (least squares on theta_d / theta - 1).
    a = np.stack([theta**2, theta**4, theta**6, theta**8], axis=1)
    k = np.linalg.lstsq(a, 2 * np.sin(theta / 2) / theta - 1, rcond=None)[0]
    truth = CameraModel(f, f * 1.002, 321.5, 238.2, *k, image_size=(640, 480), max_angle_deg=fov_deg / 2)
    obj = board_points((8, 5), 30.0)
    edge = fov_deg / 2 - 3
    dirs = [(0, 0)] + [(t, p) for t in (25, 45, 60) for p in (0, 120, 240)] + [(edge - 10, p) for p in (60, 180, 300)]
    views = synthetic_views(truth, dirs, obj, distance=350.0)
    reach = max(float(np.nanmax(truth.off_axis_deg(v))) for v in views)
    assert reach > fov_deg / 2 - 8
    fit = fit_fisheye([obj] * len(views), views, (320.0, 240.0), 240.0)
    assert fit.rms() < 1e-3
    fx, fy, cx, cy = fit.intrinsics[:4]
    assert fx == pytest.approx(truth.fx, rel=1e-4) and fy == pytest.approx(truth.fy, rel=1e-4)
    assert (cx, cy) == pytest.approx((truth.cx, truth.cy), abs=0.01)


def test_too_few_boards_is_a_clear_error(views):
    blank = np.full((480, 640), 90, np.uint8)
    with pytest.raises(ValueError, match=r"only 2 usable checkerboard views of 4 \(need 4\)"):
        calibrate_camera([views[0], views[1], blank, blank], (8, 5), 30.0)
    with pytest.raises(ValueError, match="no images"):
        calibrate_camera([], (8, 5), 30.0)
    with pytest.raises(ValueError, match="image 1"):
        calibrate_camera([views[0], views[0][:100]], (8, 5), 30.0)


@pytest.mark.slow
def test_recovers_known_intrinsics_with_every_view_to_beyond_90_degrees():
    views = random_views()
    beyond = board_view((97, 0), 350)  # corners from ~80 to beyond 105 degrees
    cal = calibrate_camera(views + [beyond], (8, 5), 30.0)
    assert cal.rms_px < 0.3
    found = [i for i in range(len(views) + 1) if i not in {j for j, r in cal.skipped if "no checkerboard" in r}]
    assert len(cal.used) >= len(found) - 1  # every view with a board (one outlier allowed)
    assert cal.max_off_axis_deg > 90  # boards beyond 90 degrees are used, not refused
    theta, phi = np.meshgrid(np.linspace(0, 100, 21), np.linspace(0, 330, 12))
    rays = rays_at(theta.ravel(), phi.ravel())
    err = np.hypot(*(cal.camera.project(rays) - CAMERA.project(rays)).T)
    assert err.mean() < 0.5 and err.max() < 1.5
    assert cal.camera.fx == pytest.approx(CAMERA.fx, rel=0.01)
    assert (cal.camera.cx, cal.camera.cy) == pytest.approx((CAMERA.cx, CAMERA.cy), abs=0.5)
    assert cal.camera.max_angle_deg <= cal.max_off_axis_deg + 5.0 + 1e-9
    assert 0.0 < cal.circle_coverage < 1.0 and 0.0 < cal.mat_coverage <= 1.0
    report = cal.to_dict()
    assert report["used"] == list(cal.used) and len(report["detectors"]) == len(cal.used)
    assert report["max_angle_reason"]



def test_opencv_baseline_calibrates_each_detectors_corners_of_the_views_with_a_board(views):
    """The reference of the real-lens target (bench/calibration.py and the tests share it)."""
    from estimator.calibration import opencv_baseline, opencv_fisheye_rms

    # A lens and boards OpenCV's x/z projection takes (within 60 degrees): it recovers them.
    k = np.array([[300.0, 0, 320], [0, 300.5, 240], [0, 0, 1]])
    d = np.array([0.02, -0.01, 0.002, -0.0005])
    obj = board_points((8, 5), 30.0)
    rng = np.random.default_rng(0)
    corners = []
    for a, b in [(0, 0), (0.3, 0), (-0.3, 0.1), (0, 0.35), (0.1, -0.35), (0.4, 0.3), (-0.35, -0.3), (0.2, 0.5)]:
        rvec = np.array([a, b, 0.1])
        tvec = -cv2.Rodrigues(rvec)[0] @ obj.mean(axis=0) + np.array([60 * b, -60 * a, 250.0])
        px, _ = cv2.fisheye.projectPoints(obj.reshape(1, -1, 3), rvec, tvec, k, d)
        corners.append(px.reshape(-1, 2) + rng.normal(0, 0.05, (len(obj), 2)))
    rms, kept = opencv_fisheye_rms(corners, obj, (640, 480))
    assert kept == 8 and 0.03 < rms < 0.07
    assert opencv_fisheye_rms(corners[:3], obj, (640, 480)) is None  # under 4 views: no calibration
    # On images: the views where either detector finds a board are counted (a blank one is not).
    base = opencv_baseline(views[:4] + [np.zeros_like(views[0])], (8, 5), 30.0)
    assert base.views_with_board == 4
    assert base.best is None or base.best[0] == min(r[0] for r in (base.sb, base.classic) if r is not None)


@pytest.mark.parametrize("refined_noise_px, unrefined_used", [(0.08, False), pytest.param(0.25, True, marks=pytest.mark.slow)])
def test_views_choose_among_refined_corners_unless_cornersubpix_does_not_fit_the_lens(
        monkeypatch, refined_noise_px, unrefined_used):
    """The sector detector's own corners ("sb") lean toward the image centre: an error smooth
    enough for the lens to absorb (here a pure 1 % shrink, all of it taken up by the focal
    length), with less noise than cornerSubPix's. Judged by their own fit they beat the refined
    sets on every view and the focal length came out 1 % short (the per-view best before);
    views now choose among the refined sets. Where cornerSubPix does not fit the lens (its
    corners 3x noisier than the detector's own over the whole set) the detector's own are used."""
    import estimator.calibration as calibration

    obj = board_points((8, 5), 30.0)
    dirs = [(0, 0)] + [(t, p) for t in (30, 55, 80) for p in (0, 120, 240)]
    truth = synthetic_views(CAMERA, dirs, obj, distance=350.0, seed=3)
    rng = np.random.default_rng(7)
    centre = np.array([CAMERA.cx, CAMERA.cy])
    found = [{"sb": centre + (c - centre) * 0.99 + rng.normal(0, 0.07, c.shape),
              "sb+subpix": c + rng.normal(0, refined_noise_px, c.shape)} for c in truth]
    images = [np.full((480, 640), i, np.uint8) for i in range(len(truth))]
    monkeypatch.setattr(calibration, "corner_candidates", lambda gray, pattern: dict(found[int(gray[0, 0])]))
    cal = calibrate_camera(images, (8, 5), 30.0)
    assert len(cal.used) == len(truth)
    if unrefined_used:
        assert set(cal.detectors) == {"sb"} and cal.rms_px < 0.11
        return
    assert "sb" not in cal.detectors
    assert cal.camera.fx == pytest.approx(CAMERA.fx, rel=3e-3) and cal.camera.fy == pytest.approx(CAMERA.fy, rel=3e-3)
    assert (cal.camera.cx, cal.camera.cy) == pytest.approx((CAMERA.cx, CAMERA.cy), abs=0.1)
