"""The default mode's geometry: shadow outlines back-projected through the calibrated camera.

A flat contact (a jig, a sole) of real size ``L`` lying at height ``h`` above the camera, parallel
to the mat, is seen along rays that meet the plane ``z = 1`` of the mat frame in a figure of size
``L / h`` (exact perspective). So ``h = L / size``, the depth is ``Z = D - h`` and the centre of
the figure times ``h`` is ``(X, Y)``, up to the camera's offset from the mat's axis. The camera's
mounting rotation (tilt and yaw) is undone first: mat-frame rays are ``R @ camera_rays``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from estimator.ellipse import EllipseFits, fit_ellipses

MIN_RAY_Z = 0.05  # rays this close to the mat plane carry no usable geometry


def rotation_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rodrigues: the 3x3 rotation of the rotation vector ``rotvec (3,)`` (radians)."""
    r = np.asarray(rotvec, dtype=np.float64).ravel()
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * (kx @ kx)


@dataclass(frozen=True, slots=True)
class MatPose:
    """How the camera sits under the mat: ``rotvec (3,)`` camera-to-mat rotation, ``offset_mm
    (2,)`` the camera's position in mat X, Y, ``mat_distance_mm`` from the camera to the resting
    mat along the mat's normal, and ``contact_size_mm`` the effective size of the contact
    (the real size plus however far the 50 % edge sits into the penumbra)."""

    rotvec: tuple[float, float, float]
    offset_mm: tuple[float, float]
    mat_distance_mm: float
    contact_size_mm: float


def plane_points(rays: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rays ``(M, 3)`` rotated into the mat frame and met with the plane z = 1: ``(M, 2)`` points
    and the ``(M,)`` bool mask of rays that point up enough to meet it."""
    rm = np.asarray(rays, dtype=np.float64) @ rotation.T
    ok = rm[:, 2] > MIN_RAY_Z
    z = np.where(ok, rm[:, 2], 1.0)
    return rm[:, :2] / z[:, None], ok


FEW_OUTLINES = 8  # up to this many, OpenCV's direct fit one by one beats the batched numpy fit


def _few_ellipses(pts: np.ndarray, starts: np.ndarray) -> EllipseFits:
    """Fitzgibbon's direct fit (``cv2.fitEllipseDirect``) per segment; ``rms`` is not computed
    (NaN) on this per-frame path."""
    n = starts.size
    ends = np.append(starts[1:], pts.shape[0])
    centre = np.zeros((n, 2))
    major, minor, angle = np.zeros(n), np.zeros(n), np.zeros(n)
    ok = np.zeros(n, bool)
    for i in range(n):
        seg = pts[starts[i] : ends[i]]
        if seg.shape[0] < 5:
            continue
        mean = seg.mean(axis=0)
        scale = 1000.0 / max(float(np.abs(seg - mean).max()), 1e-12)
        (cx, cy), (a, b), deg = cv2.fitEllipseDirect(((seg - mean) * scale).astype(np.float32))
        if not (np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0):
            continue
        ang = np.radians(deg)
        if b > a:
            a, b, ang = b, a, ang + np.pi / 2
        centre[i] = mean + np.array([cx, cy]) / scale
        major[i], minor[i], angle[i], ok[i] = a / scale, b / scale, ang, True
    return EllipseFits(centre, major, minor, angle, np.full(n, np.nan), ok)


def plane_ellipses(rays: np.ndarray, starts: np.ndarray, rotation: np.ndarray) -> EllipseFits:
    """One ellipse in the z = 1 mat plane per outline ``rays[starts[i]:starts[i+1]]``."""
    pts, ok = plane_points(rays, rotation)
    if not ok.all():
        # Rays grazing the plane: keep them out, keeping every segment non-empty.
        seg = np.repeat(np.arange(starts.size), np.diff(np.append(starts, rays.shape[0])))
        keep = ok.copy()
        counts = np.bincount(seg[keep], minlength=starts.size)
        empty = counts == 0
        if empty.any():
            keep |= np.isin(seg, np.flatnonzero(empty))
            counts = np.bincount(seg[keep], minlength=starts.size)
        pts = pts[keep]
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    if starts.size <= FEW_OUTLINES:
        return _few_ellipses(pts, starts)
    return fit_ellipses(pts, starts)


def contacts_from_ellipses(fits: EllipseFits, pose: MatPose) -> np.ndarray:
    """``(F, 3)`` contact positions X, Y, Z (mm) from plane ellipses under ``pose``."""
    h = pose.contact_size_mm / np.where(fits.major > 1e-9, fits.major, np.nan)
    out = np.empty((fits.major.size, 3))
    out[:, 0] = fits.centre[:, 0] * h + pose.offset_mm[0]
    out[:, 1] = fits.centre[:, 1] * h + pose.offset_mm[1]
    out[:, 2] = pose.mat_distance_mm - h
    out[~fits.ok] = np.nan
    return out


def locate_contacts(rays: np.ndarray, starts: np.ndarray, pose: MatPose) -> tuple[np.ndarray, EllipseFits]:
    """``(F, 3)`` X, Y, Z of the outlines ``rays (M, 3)`` split at ``starts (F,)`` and the fits."""
    fits = plane_ellipses(rays, np.asarray(starts, dtype=np.int64), rotation_matrix(pose.rotvec))
    return contacts_from_ellipses(fits, pose), fits
