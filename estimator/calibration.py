"""Fisheye camera calibration from checkerboard views (Kannala-Brandt, our own solver).

What it does, and why:

- The image circle comes from the images (``estimator.image_circle``): it seeds the principal
  point, bounds the lens' field, and is what "coverage" is measured against.
- Each view's corners are found by both of OpenCV's detectors (the sector-based
  ``findChessboardCornersSB`` and the classic ``findChessboardCorners`` with ``cornerSubPix``):
  which one is more accurate depends on the lens, the blur and the board's size in the image,
  so after a first fit each view keeps the set that fits the lens best - among the sets
  measured alike, by ``cornerSubPix`` (see ``REFINED_RMS_TOLERANCE`` for why and when the
  sector detector's own, unrefined corners are used instead).
- The solver (``estimator.fisheye_fit``) projects by the angle from the axis, so every board is
  used to the lens' edge, beyond 90 degrees too; it starts from an equidistant lens fitted to
  the boards, not from an assumed field of view.
- A view is dropped only for a measured reason (no board, degenerate geometry, a reprojection
  error far above the others'), and the reason is reported. A board that crosses the lens' edge
  (found in a rectified view) keeps its corners inside the image circle and lit (the board's
  contrast around them): those beyond the edge lie in the dark and were placed by the
  detector's grid, not measured (on a simulated board 4 degrees
  past the edge they were 2-9 px off, which made the whole view an outlier). Where the circle is
  not known well enough, such corners show as a few far off in a view whose others fit, and
  are left out for that (``CORNER_OUTLIER_FACTOR``), not the view.
- ``max_angle_deg`` is honest: no further than where the fitted curve still rises, than the
  corners reached (plus a little: ``EXTRAPOLATION_DEG``) and than the image circle's edge.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from estimator.camera import CameraModel, rising_limit_deg
from estimator.fisheye_fit import FisheyeFit, fit_fisheye, fit_view_pose, initial_pose, refine
from estimator.image_circle import ImageCircle, find_image_circle

MAT_FIELD_DEG = 65.0  # how far off-axis the mat's edge is seen from under its centre
EXTRAPOLATION_DEG = 5.0  # how far beyond the furthest corner the fitted curve is trusted
OUTLIER_FACTOR = 3.0  # a view whose RMS is this many times the median's is an outlier...
OUTLIER_FLOOR_PX = 1.0  # ...and above this
UNLIT_CONTRAST = 0.35  # a corner whose surroundings show less than this of the view's median contrast is unlit
CORNER_OUTLIER_FACTOR = 5.0  # a corner off by this many robust sigmas of all corners (and the floor) is misplaced
MAT_SECTORS = 8  # azimuth sectors of the mat's outer ring (MAT_RING_DEG..MAT_FIELD_DEG) to reach
MAT_RING_DEG = 40.0
# The sector detector's own corners (unrefined "sb") have a smooth error: on a fisheye they lean
# toward the image centre, more where the board is small and curved. A view's pose and the lens
# absorb most of it, so their RMS understates it and beats refined corners' (whose error is
# noise) on a view by up to 1.8x, while the focal length they give is biased (simulated 220
# degree lens, 30 views: the per-view best kept them on 10 views, fy +0.17 %; refined corners on
# every view +0.08 %, at +5 % RMS). So views choose among corner sets refined by cornerSubPix
# in the same window (like with like), and the unrefined ones only where cornerSubPix does not
# fit this lens: when the per-view best of all sets beats the refined sets' fit by more than
# this factor over the whole set (the real shared lens: 1.02x, the simulated 220 degree: 1.05x).
REFINED_RMS_TOLERANCE = 1.2


@dataclass(frozen=True, slots=True)
class CameraCalibration:
    """The result of :func:`calibrate_camera`.

    ``rms_px`` reprojection RMS over the used views; ``used`` indices of the views used;
    ``skipped`` ``(index, reason)`` of the others; ``per_view_rms_px``, ``per_view_max_deg``
    (the furthest corner off-axis) and ``detectors`` (which corner set each kept) aligned with
    ``used``; ``max_off_axis_deg`` the largest off-axis angle a used corner reached;
    ``circle_coverage`` the fraction of the image circle covered by the used boards;
    ``mat_coverage`` the same for the mat's field (off-axis angles up to ``mat_field_deg``) and
    ``mat_sectors`` how many of ``MAT_SECTORS`` azimuth sectors of its outer ring hold corners;
    ``circle`` the image circle found (or None); ``max_angle_reason`` what bounds
    ``camera.max_angle_deg``; ``warnings`` what a person should act on.
    ``corners``/``residuals`` per used view ``(N, 2)`` pixels (for the report's picture);
    ``corners_left_out`` per used view, how many of its corners were left out (beyond the image
    circle, or far off while the view's others fit).
    """

    camera: CameraModel
    rms_px: float
    used: tuple[int, ...]
    skipped: tuple[tuple[int, str], ...]
    per_view_rms_px: tuple[float, ...]
    max_off_axis_deg: float
    circle_coverage: float
    per_view_max_deg: tuple[float, ...] = ()
    detectors: tuple[str, ...] = ()
    mat_coverage: float = 0.0
    mat_sectors: int = 0
    mat_field_deg: float = MAT_FIELD_DEG
    circle: ImageCircle | None = None
    max_angle_reason: str = ""
    warnings: tuple[str, ...] = ()
    corners: tuple[np.ndarray, ...] = field(default=(), repr=False)
    residuals: tuple[np.ndarray, ...] = field(default=(), repr=False)
    corners_left_out: tuple[int, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready report (the camera itself is ``formats.camera_file.camera_to_dict(camera)``)."""
        return {
            "rms_px": self.rms_px,
            "used": list(self.used),
            "skipped": [{"index": i, "reason": r} for i, r in self.skipped],
            "per_view_rms_px": list(self.per_view_rms_px),
            "per_view_max_deg": list(self.per_view_max_deg),
            "detectors": list(self.detectors),
            "corners_left_out": list(self.corners_left_out),
            "max_off_axis_deg": self.max_off_axis_deg,
            "circle_coverage": self.circle_coverage,
            "mat_field_deg": self.mat_field_deg,
            "mat_coverage": self.mat_coverage,
            "mat_sectors_covered": [self.mat_sectors, MAT_SECTORS],
            "image_circle": None if self.circle is None else self.circle.to_dict(),
            "max_angle_deg": self.camera.max_angle_deg,
            "max_angle_reason": self.max_angle_reason,
            "warnings": list(self.warnings),
        }


def board_points(inner_corners: tuple[int, int], square_mm: float) -> np.ndarray:
    """``(cols * rows, 3)`` corner positions on the board plane (z = 0), row by row."""
    cols, rows = inner_corners
    grid = np.zeros((rows * cols, 3))
    grid[:, 0] = np.tile(np.arange(cols), rows) * square_mm
    grid[:, 1] = np.repeat(np.arange(rows), cols) * square_mm
    return grid


def _subpix_window(corners: np.ndarray, pattern: tuple[int, int]) -> int:
    """Half-size of cornerSubPix's window: 0.4 of the closest corner spacing (a window
    reaching the next corner pulls toward it), 3 to 11 pixels (smaller ones see too little of
    the corner's edges: on simulated boards 3 halves the error of 2)."""
    grid = corners.reshape(pattern[1], pattern[0], 2)
    d = min(float(np.min(np.hypot(*np.diff(grid, axis=1).reshape(-1, 2).T))),
            float(np.min(np.hypot(*np.diff(grid, axis=0).reshape(-1, 2).T))))
    return int(np.clip(0.4 * d, 3, 11))


def corner_candidates(gray: np.ndarray, inner_corners: tuple[int, int]) -> dict[str, np.ndarray]:
    """Every detector's corners ``(cols * rows, 2)`` for one grey view, by name: ``"sb"``
    (``findChessboardCornersSB``), ``"sb+subpix"`` (those refined by ``cornerSubPix``: the
    sector detector's corners lean toward the image centre by ~0.1 px on a fisheye, which
    ``cornerSubPix`` removes on simulated boards, though not on every real lens) and
    ``"classic"`` (``findChessboardCorners`` + ``cornerSubPix``); empty when no board is found."""
    pattern = (int(inner_corners[0]), int(inner_corners[1]))
    n = pattern[0] * pattern[1]
    out: dict[str, np.ndarray] = {}
    for flags in (cv2.CALIB_CB_ACCURACY, cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_EXHAUSTIVE):
        ok, corners = cv2.findChessboardCornersSB(gray, pattern, flags=flags)
        if ok and corners is not None and len(corners) == n:
            out["sb"] = corners.reshape(-1, 2).astype(np.float64)
            win = _subpix_window(out["sb"], pattern)
            refined = cv2.cornerSubPix(gray, corners.astype(np.float32).reshape(-1, 1, 2).copy(), (win, win),
                                       (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.01))
            out["sb+subpix"] = refined.reshape(-1, 2).astype(np.float64)
            break
    ok, corners = cv2.findChessboardCorners(
        gray, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok and corners is not None and len(corners) == n:
        win = _subpix_window(corners.reshape(-1, 2), pattern)
        corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1),
                                   (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.01))
        out["classic"] = corners.reshape(-1, 2).astype(np.float64)
    return out


def find_corners(gray: np.ndarray, inner_corners: tuple[int, int]) -> np.ndarray | None:
    """One detector's checkerboard corners ``(cols * rows, 2)`` in a grey image, or None (the
    sector-based one if it finds the board; calibration itself compares both per view)."""
    found = corner_candidates(gray, inner_corners)
    return found.get("sb", found.get("classic"))


@dataclass(frozen=True, slots=True)
class OpenCVBaseline:
    """Plain ``cv2.fisheye.calibrate`` on the views where a board is found, once per OpenCV
    detector: the reference the issue's real-lens target is measured against (``bench/calibration.py``
    and the tests). ``views_with_board``: views where either detector finds the board; ``sb`` /
    ``classic``: ``(rms_px, views kept)``, or None where OpenCV refuses the set."""

    views_with_board: int
    sb: tuple[float, int] | None
    classic: tuple[float, int] | None

    @property
    def best(self) -> tuple[float, int] | None:
        """The better of the two (lower RMS), or None when both failed."""
        return min((r for r in (self.sb, self.classic) if r is not None), key=lambda r: r[0], default=None)


def opencv_fisheye_rms(views: Sequence[np.ndarray], obj: np.ndarray, size: tuple[int, int]) -> tuple[float, int] | None:
    """``(rms, views kept)`` of ``cv2.fisheye.calibrate`` (flags RECOMPUTE_EXTRINSIC | FIX_SKEW |
    CHECK_COND) on ``views`` of the board points ``obj``, dropping the views it calls
    ill-conditioned one by one as a user would; None when fewer than 4 remain or it fails
    without naming a view."""
    views = list(views)
    obj = np.asarray(obj, np.float64).reshape(1, -1, 3)
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW | cv2.fisheye.CALIB_CHECK_COND
    while len(views) >= 4:
        try:
            rms, *_ = cv2.fisheye.calibrate([obj] * len(views), [np.asarray(v, np.float64).reshape(1, -1, 2)
                                                                 for v in views],
                                            size, np.eye(3), np.zeros((4, 1)), flags=flags,
                                            criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-10))
            return float(rms), len(views)
        except cv2.error as exc:
            m = re.search(r"input array (\d+)", str(exc))
            if not m:
                return None
            del views[int(m.group(1))]
    return None


def opencv_baseline(images: Sequence[np.ndarray], inner_corners: tuple[int, int], square_mm: float) -> OpenCVBaseline:
    """:class:`OpenCVBaseline` of ``images`` (grey or BGR, one size): each view's corners by
    :func:`corner_candidates`, then ``cv2.fisheye.calibrate`` on the ``"sb"`` corners and on the
    ``"classic"`` (+ ``cornerSubPix``) ones of every view that has them."""
    pattern = (int(inner_corners[0]), int(inner_corners[1]))
    grays = [img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) for img in images]
    h, w = grays[0].shape
    found = [corner_candidates(g, pattern) for g in grays]
    obj = board_points(pattern, square_mm)
    sb, classic = (opencv_fisheye_rms([f[name] for f in found if name in f], obj, (w, h)) for name in ("sb", "classic"))
    return OpenCVBaseline(sum(1 for f in found if f), sb, classic)


def _look_at(direction: np.ndarray) -> np.ndarray:
    """Rotation ``(3, 3)`` whose third column is ``direction``: a virtual camera looking there."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def rectified_candidates(gray: np.ndarray, camera: CameraModel, pattern: tuple[int, int],
                         others_median: np.ndarray) -> dict[str, np.ndarray]:
    """Corners of a board that neither detector finds in the fisheye image (near the lens' edge
    a board is squeezed to a sliver): find where this view differs from the others (the board
    moved there), look there with a virtual pinhole camera (the fisheye image remapped through
    ``camera``), detect the board in that view and map its corners back. The mapping back is
    exact whatever the lens model's error (a remapped pixel's fisheye position is where it was
    sampled); the model's error only bends the board a little in the virtual view."""
    diff = cv2.absdiff(gray, others_median)
    diff = cv2.GaussianBlur(diff, (0, 0), 2.0)
    _, blob = cv2.threshold(diff, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    blob = cv2.morphologyEx(blob, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(blob)
    if n < 2:
        return {}
    biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    ys, xs = np.nonzero(labels == biggest)
    pts = np.stack([xs, ys], axis=1).astype(np.float64)[:: max(1, xs.size // 4000)]
    rays = camera.unproject(pts)
    rays = rays[~np.isnan(rays[:, 0])]
    if rays.shape[0] < 10:
        return {}
    centre_ray = rays.mean(axis=0)
    rot = _look_at(centre_ray)
    local = rays @ rot
    spread = float(np.degrees(np.max(np.arctan2(np.hypot(local[:, 0], local[:, 1]), local[:, 2]))))
    h, w = gray.shape
    side = int(min(w, h))
    out: dict[str, np.ndarray] = {}
    for fov in (float(np.clip(2.4 * spread, 50.0, 130.0)), 110.0):
        f = side / 2 / math.tan(math.radians(fov / 2))
        u, v = np.meshgrid(np.arange(side, dtype=np.float64), np.arange(side, dtype=np.float64))
        vr = np.stack([(u - (side - 1) / 2) / f, (v - (side - 1) / 2) / f, np.ones_like(u)], axis=-1).reshape(-1, 3)
        cam_rays = vr @ rot.T
        px = camera.project(cam_rays).reshape(side, side, 2).astype(np.float32)
        view = cv2.remap(gray, px[..., 0], px[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        found = corner_candidates(view, pattern)
        for name, c in found.items():
            back_rays = np.stack([(c[:, 0] - (side - 1) / 2) / f, (c[:, 1] - (side - 1) / 2) / f,
                                  np.ones(c.shape[0])], axis=1) @ rot.T
            out[f"{name} (rectified)"] = camera.project(back_rays)
        if out:
            break
    return out


def _hull_mask(views: Sequence[np.ndarray], shape: tuple[int, int], step: int) -> np.ndarray:
    covered = np.zeros(shape, np.uint8)
    for pts in views:
        hull = cv2.convexHull((pts / step).astype(np.float32)).astype(np.int32)
        cv2.fillConvexPoly(covered, hull, 1)
    return covered.astype(bool)


def _coverage(camera: CameraModel, views: list[np.ndarray], circle: ImageCircle | None,
              mat_field_deg: float) -> tuple[float, float, int]:
    """(fraction of the image circle, fraction of the mat's field, mat sectors reached)."""
    w, h = camera.image_size
    step = max(1, int(round(max(w, h) / 640)))
    u, v = np.meshgrid(np.arange(0, w, step, dtype=np.float64), np.arange(0, h, step, dtype=np.float64))
    pix = np.stack([u.ravel(), v.ravel()], axis=1)
    angle = camera.off_axis_deg(pix).reshape(u.shape)
    if circle is not None:
        disk = np.hypot(u - circle.cx, v - circle.cy) <= circle.radius
    else:
        disk = ~np.isnan(angle)
    mat = np.nan_to_num(angle, nan=180.0) <= mat_field_deg
    covered = _hull_mask(views, u.shape, step)
    circle_cov = float(np.count_nonzero(covered & disk) / max(np.count_nonzero(disk), 1))
    mat_cov = float(np.count_nonzero(covered & mat) / max(np.count_nonzero(mat), 1))
    pts = np.concatenate(views)
    a = camera.off_axis_deg(pts)
    ring = (a >= MAT_RING_DEG) & (a <= mat_field_deg + EXTRAPOLATION_DEG)
    az = np.arctan2(pts[ring, 1] - camera.cy, pts[ring, 0] - camera.cx)
    sectors = np.unique(np.floor((az + math.pi) / (2 * math.pi) * MAT_SECTORS).astype(int) % MAT_SECTORS)
    return circle_cov, mat_cov, int(sectors.size)


def _unrefined(name: str) -> bool:
    """A corner set not refined by cornerSubPix: the sector detector's own ("sb", also found in
    a rectified view)."""
    return name.split(" ")[0] == "sb"


def _camera(fit: FisheyeFit, size: tuple[int, int], max_angle_deg: float = 179.0) -> CameraModel:
    fx, fy, cx, cy, k1, k2, k3, k4 = fit.intrinsics
    return CameraModel(fx, fy, cx, cy, k1, k2, k3, k4, image_size=size, max_angle_deg=max_angle_deg)


def _degenerate(corners: np.ndarray, pattern: tuple[int, int], size: tuple[int, int]) -> str | None:
    """Why a corner set cannot constrain a pose, or None: a board a few pixels across, or
    corners that collapse onto a line."""
    hull = cv2.convexHull(corners.astype(np.float32))
    area = float(cv2.contourArea(hull))
    min_area = 4.0 * pattern[0] * pattern[1]  # under ~2 px per square: no corner is measurable
    if area < min_area:
        return f"board covers only {area:.0f} px^2 of the image (degenerate geometry)"
    sv = np.linalg.svd(corners - corners.mean(axis=0), compute_uv=False)
    if sv[1] < 1e-3 * sv[0]:
        return "corners lie on a line (board seen edge-on: degenerate geometry)"
    return None


def _inside_circle(corners: np.ndarray, pattern: tuple[int, int], circle: ImageCircle | None) -> np.ndarray:
    """Which corners lie far enough inside the image circle to have been measured: a corner
    whose cornerSubPix window reaches the lens' edge sees the dark beyond it. All of them when
    the circle is not known well (its edge seen over less than half its length)."""
    if circle is None or circle.arc_fraction < 0.5:
        return np.ones(len(corners), bool)
    margin = _subpix_window(corners, pattern) + 3.0 * circle.sigma_radius_px
    return np.hypot(corners[:, 0] - circle.cx, corners[:, 1] - circle.cy) <= circle.radius - margin


def _lit(gray: np.ndarray, corners: np.ndarray, pattern: tuple[int, int]) -> np.ndarray:
    """Which corners show the board's contrast around them (in cornerSubPix's window): a board
    partly beyond the lens' edge has corners in the dark, where a detector that found the rest
    of the board places them by its grid, not by the image."""
    win = _subpix_window(corners, pattern)
    h, w = gray.shape
    contrast = np.zeros(len(corners))
    for k, (x, y) in enumerate(corners):
        xi, yi = int(round(x)), int(round(y))
        patch = gray[max(0, yi - win) : min(h, yi + win + 1), max(0, xi - win) : min(w, xi + win + 1)]
        if patch.size:
            lo, hi = np.percentile(patch, (5, 95))
            contrast[k] = hi - lo
    return contrast >= UNLIT_CONTRAST * float(np.median(contrast))


def _validity(camera: CameraModel, reached_deg: float, circle: ImageCircle | None) -> tuple[float, str]:
    """``max_angle_deg`` and what bounds it (see the module docstring)."""
    limits = {"the fitted lens curve stops rising": rising_limit_deg(camera.k1, camera.k2, camera.k3, camera.k4),
              f"the corners reached {reached_deg:.1f} deg (+{EXTRAPOLATION_DEG:g} deg)": reached_deg + EXTRAPOLATION_DEG}
    if circle is not None and circle.arc_fraction >= 0.5:
        edge = camera.off_axis_deg(np.array([[camera.cx + circle.radius, camera.cy]]))[0]
        if math.isfinite(edge):
            limits["the image circle's edge"] = float(edge)
    reason = min(limits, key=limits.get)
    return float(min(limits[reason], 179.0)), reason


def calibrate_camera(images: Sequence[np.ndarray], inner_corners: tuple[int, int], square_mm: float,
                     *, min_views: int = 4, mat_field_deg: float = MAT_FIELD_DEG) -> CameraCalibration:
    """Calibrate a fisheye camera from checkerboard views of any one image size.

    ``images``: grey ``(H, W)`` or BGR ``(H, W, 3)`` uint8 views of one board with
    ``inner_corners = (cols, rows)`` and squares of ``square_mm``. Every view with a board is
    used unless it is degenerate or its reprojection error is an outlier (the reason is
    reported). Raises ``ValueError`` when fewer than ``min_views`` views remain.
    """
    if len(images) == 0:
        raise ValueError("calibrate_camera: no images")
    cols, rows = (int(inner_corners[0]), int(inner_corners[1]))
    if cols < 2 or rows < 2:
        raise ValueError(f"calibrate_camera: inner_corners must be at least 2x2, got {inner_corners}")
    if not (math.isfinite(square_mm) and square_mm > 0):
        raise ValueError(f"calibrate_camera: square_mm must be positive, got {square_mm}")
    shape = images[0].shape[:2]
    for i, img in enumerate(images):
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.shape[:2] != shape:
            raise ValueError(f"calibrate_camera: image {i} is not a uint8 image of size {shape[::-1]}")
    h, w = shape
    size = (w, h)
    pattern = (cols, rows)
    obj = board_points(pattern, square_mm)
    skipped: list[tuple[int, str]] = []
    candidates: dict[int, dict[str, np.ndarray]] = {}
    grays = [img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) for img in images]
    for i, gray in enumerate(grays):
        found = corner_candidates(gray, pattern)
        if not found:
            skipped.append((i, "no checkerboard found"))
            continue
        why = {name: _degenerate(c, pattern, size) for name, c in found.items()}
        good = {name: c for name, c in found.items() if why[name] is None}
        if not good:
            skipped.append((i, next(iter(why.values())) or "degenerate"))
            continue
        candidates[i] = good

    def too_few(n: int) -> ValueError:
        reasons = "; ".join(f"{i}: {r}" for i, r in sorted(skipped)[:6])
        return ValueError(f"calibrate_camera: only {n} usable checkerboard views of "
                          f"{len(images)} (need {min_views}); skipped {reasons}")

    if len(candidates) < min_views:
        raise too_few(len(candidates))
    lit = np.concatenate([c for found in candidates.values() for c in found.values()])
    circle = find_image_circle(images, lit_points=lit)
    if circle is not None:
        centre, radius = (circle.cx, circle.cy), circle.radius
    else:
        centre, radius = ((w - 1) / 2.0, (h - 1) / 2.0), math.hypot(w, h) / 2.0
    # Robust loss scale: corners are good to a fraction of a pixel at any resolution we take.
    f_scale = 1.0

    # Per view and detector, the board points of the corners kept (all but those beyond the lens' edge,
    # in the dark).
    objs: dict[int, dict[str, np.ndarray]] = {}
    n_corners = cols * rows

    def keep_inside(i: int, found: dict[str, np.ndarray]) -> str | None:
        """Trim ``found`` to the corners lit and inside the image circle into ``candidates[i]``
        / ``objs[i]``; the reason the view is unusable, or None."""
        kept, kept_obj, why = {}, {}, None
        for name, c in found.items():
            inside = _inside_circle(c, pattern, circle) & _lit(grays[i], c, pattern)
            if inside.sum() < max(6, n_corners // 2):
                why = (f"board cut by the lens' edge: only {int(inside.sum())} of {n_corners} corners lit and "
                       "inside the image circle")
                continue
            why = _degenerate(c[inside], pattern, size)
            if why is None:
                kept[name], kept_obj[name] = c[inside], obj[inside]
        if not kept:
            return why or "degenerate"
        candidates[i], objs[i] = kept, kept_obj
        return None

    for i in sorted(candidates):
        why = keep_inside(i, dict(candidates[i]))
        if why is not None:
            del candidates[i]
            skipped.append((i, why))
    if len(candidates) < min_views:
        raise too_few(len(candidates))
    order = sorted(candidates)
    chosen = {i: next((n for n in ("sb", "classic") if n in candidates[i]), next(iter(candidates[i])))
              for i in order}
    fit = fit_fisheye([objs[i][chosen[i]] for i in order], [candidates[i][chosen[i]] for i in order], centre,
                      radius, f_scale=f_scale)
    poses = dict(zip(order, zip(fit.rvecs, fit.tvecs)))
    # Boards that neither detector finds in the fisheye image: look for them in rectified views
    # through the first fit (they are the ones near the edge the fit most needs).
    missing = [i for i, why in skipped if why == "no checkerboard found"]
    if missing:
        first = _camera(fit, size)
        median = np.median(np.stack(grays[:: max(1, len(grays) // 15)]), axis=0).astype(np.uint8)
        for i in missing:
            found = rectified_candidates(grays[i], first, pattern, median)
            found = {n: c for n, c in found.items() if np.isfinite(c).all()}
            if not found:
                continue
            skipped.remove((i, "no checkerboard found"))
            why = keep_inside(i, found)
            if why is not None:
                skipped.append((i, f"found in a rectified view, but {why}"))
                continue
            name = next(iter(candidates[i]))
            pose = fit_view_pose(fit.intrinsics, objs[i][name], candidates[i][name])
            order = sorted(candidates)
            chosen[i] = name
            poses[i] = (pose.rvecs[0], pose.tvecs[0])

    def choose_corners(unrefined: bool) -> tuple[dict[int, str], dict[int, tuple[np.ndarray, np.ndarray]]]:
        """Per view, the corner set this lens explains best (pose refitted alone), among the
        refined ones unless ``unrefined`` (or a view has no refined set)."""
        names, best_poses = dict(chosen), dict(poses)
        for i in order:
            sets = [n for n in candidates[i] if unrefined or not _unrefined(n)] or list(candidates[i])
            if len(sets) < 2 and sets[0] == chosen[i]:
                continue
            scores = {}
            for name in sets:
                c, o = candidates[i][name], objs[i][name]
                start = poses[i] if name == chosen[i] else initial_pose(fit.intrinsics, o, c)
                one = fit_view_pose(fit.intrinsics, o, c, start)
                scores[name] = (float(one.view_rms()[0]), (one.rvecs[0], one.tvecs[0]))
            names[i] = min(scores, key=lambda n: scores[n][0])
            best_poses[i] = scores[names[i]][1]
        return names, best_poses

    unrefined = False
    for _ in range(2 * (2 * len(images) + 4)):  # bounded: each round trims corners, drops one view or stops
        names, best_poses = choose_corners(unrefined)
        chosen.update(names)
        poses.update(best_poses)
        fit = refine(fit.intrinsics, [poses[i] for i in order], [objs[i][chosen[i]] for i in order],
                     [candidates[i][chosen[i]] for i in order], loss="soft_l1", f_scale=f_scale)
        poses = dict(zip(order, zip(fit.rvecs, fit.tvecs)))
        # A few corners far off in a view whose others fit (a board partly beyond the lens' edge,
        # found in a rectified view, has its corners in the dark placed by the detector's grid, not
        # measured: 2-9 px off on a simulated one) are left out, not the whole view.
        norms = [np.hypot(r[:, 0], r[:, 1]) for r in fit.residuals]
        corner_limit = max(CORNER_OUTLIER_FACTOR * 1.4826 * float(np.median(np.concatenate(norms))), OUTLIER_FLOOR_PX)
        trimmed = False
        for k, i in enumerate(order):
            off = norms[k] > corner_limit
            if off.any() and int((~off).sum()) >= max(6, n_corners // 2):
                name = chosen[i]
                candidates[i][name], objs[i][name] = candidates[i][name][~off], objs[i][name][~off]
                trimmed = True
        if trimmed:
            continue
        errors = fit.view_rms()
        limit = max(OUTLIER_FACTOR * float(np.median(errors)), OUTLIER_FLOOR_PX)
        worst = int(np.argmax(errors))
        if errors[worst] <= limit or len(order) <= min_views:
            if unrefined:
                break
            # Does cornerSubPix fit this lens? The refined sets' fit against every view's best.
            names, best_poses = choose_corners(True)
            if names == chosen:
                break
            alt = refine(fit.intrinsics, [best_poses[i] for i in order], [objs[i][names[i]] for i in order],
                         [candidates[i][names[i]] for i in order], loss="soft_l1", f_scale=f_scale)
            if fit.rms() <= REFINED_RMS_TOLERANCE * alt.rms():
                break
            unrefined = True
            continue
        bad = order[worst]
        skipped.append((bad, f"reprojection error {errors[worst]:.2f} px, above {limit:.2f} px "
                             f"({OUTLIER_FACTOR:g}x the views' median): an outlier (misdetected corners?)"))
        order = [i for i in order if i != bad]
        del poses[bad]
    # The reported criterion is plain least squares: refine without the robust loss.
    views = [candidates[i][chosen[i]] for i in order]
    fit = refine(fit.intrinsics, [poses[i] for i in order], [objs[i][chosen[i]] for i in order], views)
    errors = fit.view_rms()
    loose = _camera(fit, size)
    per_view_max = [float(np.nanmax(loose.off_axis_deg(c))) for c in views]
    reached = max(per_view_max)
    max_angle, reason = _validity(loose, reached, circle)
    camera = _camera(fit, size, max_angle)
    circle_cov, mat_cov, sectors = _coverage(camera, views, circle, mat_field_deg)
    warnings = []
    if reached < mat_field_deg:
        warnings.append(f"the boards reach only {reached:.0f} deg off-axis but the mat's field spans "
                        f"{mat_field_deg:g} deg: the lens is extrapolated there; add views with the board "
                        "near the edge of the image")
    if sectors < MAT_SECTORS - 2:
        warnings.append(f"only {sectors} of {MAT_SECTORS} directions of the mat's outer ring "
                        f"({MAT_RING_DEG:g}-{mat_field_deg:g} deg off-axis) hold board corners: add views "
                        "with the board all around the image")
    if fit.rms() > 1.0:
        warnings.append(f"RMS {fit.rms():.2f} px is high: check focus, motion blur and the board's flatness")
    if camera.max_angle_deg < mat_field_deg:
        warnings.append(f"the camera is valid only to {camera.max_angle_deg:.0f} deg off-axis ({reason}); "
                        "the mat beyond it will not be measured")
    return CameraCalibration(
        camera, fit.rms(), tuple(order), tuple(sorted(skipped)), tuple(float(e) for e in errors), reached,
        circle_cov, tuple(per_view_max), tuple(chosen[i] for i in order), mat_cov, sectors,
        mat_field_deg, circle, reason, tuple(warnings), tuple(views), fit.residuals,
        tuple(n_corners - len(v) for v in views))
