"""Fisheye camera calibration from checkerboard views (Kannala-Brandt, via ``cv2.fisheye``).

Why this model: the LS-32220 class of lenses is close to equidistant (r ~ f * theta) and the
Kannala-Brandt polynomial in theta represents that and its deviations smoothly, at any angle,
including beyond 90 degrees. OpenCV's solver, though, projects through x/z, which breaks for
corners at or beyond 90 degrees off-axis (z <= 0) and is ill-conditioned near it. So every view
is first checked against an equidistant guess built from the image circle, and views with a
corner beyond ``safe_angle_deg`` are skipped, with the reason. The fitted model itself is valid
out to ``max_angle_deg`` (110 degrees for a 220 degree lens).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from estimator.camera import CameraModel


@dataclass(frozen=True, slots=True)
class CameraCalibration:
    """The result of :func:`calibrate_camera`.

    ``rms_px`` reprojection RMS over the used views; ``used`` indices of the views used;
    ``skipped`` ``(index, reason)`` of the others; ``per_view_rms_px`` aligned with ``used``;
    ``max_off_axis_deg`` the largest off-axis angle a used corner reached; ``circle_coverage``
    the fraction of the image circle (the field of view as imaged) covered by the used boards.
    """

    camera: CameraModel
    rms_px: float
    used: tuple[int, ...]
    skipped: tuple[tuple[int, str], ...]
    per_view_rms_px: tuple[float, ...]
    max_off_axis_deg: float
    circle_coverage: float

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready report (the camera itself is ``camera.to_dict()``)."""
        return {
            "rms_px": self.rms_px,
            "used": list(self.used),
            "skipped": [{"index": i, "reason": r} for i, r in self.skipped],
            "per_view_rms_px": list(self.per_view_rms_px),
            "max_off_axis_deg": self.max_off_axis_deg,
            "circle_coverage": self.circle_coverage,
        }


def board_points(inner_corners: tuple[int, int], square_mm: float) -> np.ndarray:
    """``(cols * rows, 3)`` corner positions on the board plane (z = 0), row by row."""
    cols, rows = inner_corners
    grid = np.zeros((rows * cols, 3))
    grid[:, 0] = np.tile(np.arange(cols), rows) * square_mm
    grid[:, 1] = np.repeat(np.arange(rows), cols) * square_mm
    return grid


def find_corners(gray: np.ndarray, inner_corners: tuple[int, int]) -> np.ndarray | None:
    """Checkerboard corners ``(cols * rows, 2)`` in a grey image, or None. The sector-based
    detector copes better with fisheye-bent boards; the classic one is the fallback."""
    pattern = (int(inner_corners[0]), int(inner_corners[1]))
    ok, corners = cv2.findChessboardCornersSB(gray, pattern, flags=cv2.CALIB_CB_ACCURACY)
    if not ok:
        ok, corners = cv2.findChessboardCornersSB(gray, pattern, flags=cv2.CALIB_CB_EXHAUSTIVE)
    if not ok:
        ok, corners = cv2.findChessboardCorners(
            gray, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1),
                                       (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.01))
    if not ok or corners is None or len(corners) != pattern[0] * pattern[1]:
        return None
    return corners.reshape(-1, 2).astype(np.float64)


def image_circle(images: Sequence[np.ndarray]) -> tuple[float, float, float] | None:
    """``(cx, cy, radius)`` of the fisheye's image circle (the lit disk beyond which the sensor
    sees nothing), from the brightest value each pixel reaches over the views; None if unclear."""
    peak = None
    for img in images:
        g = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        peak = g.copy() if peak is None else cv2.max(peak, g)
    if peak is None:
        return None
    _, lit = cv2.threshold(peak, 20, 255, cv2.THRESH_BINARY)
    contours, _ = cv2.findContours(lit, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    (cx, cy), r = cv2.minEnclosingCircle(max(contours, key=cv2.contourArea))
    h, w = peak.shape
    if not 0.2 * min(w, h) < r < 0.75 * math.hypot(w, h):
        return None
    return float(cx), float(cy), float(r)


def _coverage(camera: CameraModel, views: list[np.ndarray]) -> float:
    w, h = camera.image_size
    step = 2
    u, v = np.meshgrid(np.arange(0, w, step, dtype=np.float64), np.arange(0, h, step, dtype=np.float64))
    angle = camera.off_axis_deg(np.stack([u.ravel(), v.ravel()], axis=1)).reshape(u.shape)
    circle = angle <= camera.max_angle_deg * 0.999
    covered = np.zeros(u.shape, np.uint8)
    for pts in views:
        hull = cv2.convexHull((pts / step).astype(np.float32)).astype(np.int32)
        cv2.fillConvexPoly(covered, hull, 1)
    return float(np.count_nonzero(covered.astype(bool) & circle) / max(np.count_nonzero(circle), 1))


def calibrate_camera(images: Sequence[np.ndarray], inner_corners: tuple[int, int], square_mm: float,
                     *, fov_deg: float = 220.0, safe_angle_deg: float = 85.0,
                     min_views: int = 4) -> CameraCalibration:
    """Calibrate a fisheye camera from checkerboard views.

    ``images``: grey ``(H, W)`` or BGR ``(H, W, 3)`` uint8 views of one board with
    ``inner_corners = (cols, rows)`` and squares of ``square_mm``. Views without a board, with
    corners beyond ``safe_angle_deg`` off-axis, or with outlying reprojection error are skipped
    (with the reason). Raises ``ValueError`` when fewer than ``min_views`` views remain.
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
    circle = image_circle(images)
    guess = CameraModel.equidistant((w, h), None if circle is None else circle[2], fov_deg)
    if circle is not None:
        guess = CameraModel(guess.fx, guess.fy, circle[0], circle[1], image_size=(w, h),
                            max_angle_deg=guess.max_angle_deg)
    obj = board_points((cols, rows), square_mm)
    skipped: list[tuple[int, str]] = []
    views: dict[int, np.ndarray] = {}
    for i, img in enumerate(images):
        gray = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        corners = find_corners(gray, (cols, rows))
        if corners is None:
            skipped.append((i, "no checkerboard found"))
            continue
        worst = float(guess.off_axis_deg(corners).max())
        if worst > safe_angle_deg:
            skipped.append((i, f"corners reach {worst:.0f} deg off-axis, beyond the {safe_angle_deg:.0f} deg "
                               "the fisheye solver can take (x/z projection)"))
            continue
        views[i] = corners

    camera, rms, per_view = guess, float("nan"), {}
    for _ in range(len(images) + 2):  # bounded: each round drops at least one view or stops
        if len(views) < min_views:
            reasons = "; ".join(f"{i}: {r}" for i, r in skipped[:6])
            raise ValueError(f"calibrate_camera: only {len(views)} usable checkerboard views of "
                             f"{len(images)} (need {min_views}); skipped {reasons}")
        order = sorted(views)
        try:
            camera, per_view = _solve(guess, [views[i] for i in order], obj, order)
        except _BadView as bad:
            skipped.append((bad.index, "ill-conditioned in the solver (board too oblique or too small)"))
            del views[bad.index]
            continue
        errors = np.array([per_view[i] for i in order])
        limit = max(3.0 * float(np.median(errors)), 1.0)
        outliers = [i for i in order if per_view[i] > limit]
        if not outliers:
            break
        for i in outliers:
            skipped.append((i, f"reprojection error {per_view[i]:.2f} px, an outlier (misdetected corners?)"))
            del views[i]
    order = sorted(views)
    n_pts = len(order) * obj.shape[0]
    rms = float(math.sqrt(sum(per_view[i] ** 2 * obj.shape[0] for i in order) / n_pts))
    max_angle = float(max(camera.off_axis_deg(views[i]).max() for i in order))
    return CameraCalibration(camera, rms, tuple(order), tuple(sorted(skipped)),
                             tuple(float(per_view[i]) for i in order), max_angle,
                             _coverage(camera, [views[i] for i in order]))


class _BadView(Exception):
    def __init__(self, index: int) -> None:
        super().__init__(index)
        self.index = index


def _solve(guess: CameraModel, corners: list[np.ndarray], obj: np.ndarray,
           order: list[int]) -> tuple[CameraModel, dict[int, float]]:
    objs = [obj.reshape(1, -1, 3).astype(np.float64) for _ in corners]
    imgs = [c.reshape(1, -1, 2).astype(np.float64) for c in corners]
    flags = (cv2.fisheye.CALIB_USE_INTRINSIC_GUESS | cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC
             | cv2.fisheye.CALIB_FIX_SKEW | cv2.fisheye.CALIB_CHECK_COND)
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-10)
    try:
        _, k, d, rvecs, tvecs = cv2.fisheye.calibrate(
            objs, imgs, guess.image_size, guess.matrix.copy(), np.zeros((4, 1)), flags=flags,
            criteria=criteria)
    except cv2.error as exc:
        match = re.search(r"input array (\d+)", str(exc))
        if match and int(match.group(1)) < len(order):
            raise _BadView(order[int(match.group(1))]) from None
        raise ValueError(f"calibrate_camera: the fisheye solver failed: {str(exc).strip()[:200]}") from None
    d = np.asarray(d).ravel()
    camera = CameraModel(float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]),
                         *map(float, d), image_size=guess.image_size,
                         max_angle_deg=guess.max_angle_deg)
    per_view = {}
    for i, o, c, r, t in zip(order, objs, corners, rvecs, tvecs, strict=True):
        rot, _ = cv2.Rodrigues(r)
        cam_pts = o.reshape(-1, 3) @ rot.T + np.asarray(t).reshape(1, 3)
        err = camera.project(cam_pts) - c
        per_view[i] = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    return camera, per_view
