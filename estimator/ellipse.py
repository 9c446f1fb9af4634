"""Least-squares ellipse fitting (Halir-Flusser's stable form of Fitzgibbon's direct fit),
batched over many point sets at once, and conversion to the shared image ``Ellipse`` type."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimator.contact import Ellipse


@dataclass(frozen=True, slots=True)
class EllipseFits:
    """Fitted ellipses, one row per point set. ``centre (F, 2)``, ``major``/``minor`` ``(F,)``
    full axis lengths, ``angle_rad (F,)`` direction of the major axis as ``atan2(dy, dx)`` in the
    points' own frame, ``rms (F,)`` approximate geometric residual, ``ok (F,)`` bool."""

    centre: np.ndarray
    major: np.ndarray
    minor: np.ndarray
    angle_rad: np.ndarray
    rms: np.ndarray
    ok: np.ndarray


def fit_ellipses(points: np.ndarray, starts: np.ndarray) -> EllipseFits:
    """Fit one ellipse to each segment ``points[starts[i]:starts[i+1]]`` of ``points (P, 2)``.

    Segments need at least 5 points; a segment that cannot be fitted gets ``ok = False``.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    starts = np.asarray(starts, dtype=np.int64).ravel()
    n_sets = starts.size
    counts = np.diff(np.append(starts, pts.shape[0]))
    if n_sets == 0:
        empty = np.zeros(0)
        return EllipseFits(np.zeros((0, 2)), empty, empty, empty, empty, np.zeros(0, bool))
    if np.any(counts < 1):
        raise ValueError("fit_ellipses: empty segment")
    seg = np.repeat(np.arange(n_sets), counts)
    mean = np.add.reduceat(pts, starts, axis=0) / counts[:, None]
    centred = pts - mean[seg]
    scale = np.sqrt(np.add.reduceat((centred**2).sum(axis=1), starts) / counts)
    scale = np.where(scale > 1e-12, scale, 1.0)
    q = centred / scale[seg, None]
    x, y = q[:, 0], q[:, 1]
    d1 = np.stack([x * x, x * y, y * y], axis=1)
    d2 = np.stack([x, y, np.ones_like(x)], axis=1)
    s1 = np.add.reduceat(d1[:, :, None] * d1[:, None, :], starts, axis=0)
    s2 = np.add.reduceat(d1[:, :, None] * d2[:, None, :], starts, axis=0)
    s3 = np.add.reduceat(d2[:, :, None] * d2[:, None, :], starts, axis=0)
    ok = counts >= 5
    det3 = np.linalg.det(s3)
    ok &= np.abs(det3) > 1e-12
    s3 = np.where(ok[:, None, None], s3, np.eye(3))
    t = -np.linalg.solve(s3, np.transpose(s2, (0, 2, 1)))
    m = s1 + s2 @ t
    m = np.stack([m[:, 2] / 2.0, -m[:, 1], m[:, 0] / 2.0], axis=1)
    m = np.where(np.isfinite(m), m, 0.0)
    _, vecs = np.linalg.eig(m)
    vecs = vecs.real
    cond = 4.0 * vecs[:, 0, :] * vecs[:, 2, :] - vecs[:, 1, :] ** 2
    pick = np.argmax(cond, axis=1)
    ok &= cond[np.arange(n_sets), pick] > 0
    a1 = vecs[np.arange(n_sets), :, pick]
    a2 = np.einsum("fij,fj->fi", t, a1)
    A, B, C = a1[:, 0], a1[:, 1], a1[:, 2]
    D, E, F = a2[:, 0], a2[:, 1], a2[:, 2]
    den = B * B - 4 * A * C
    ok &= den < 0
    den = np.where(ok, den, -1.0)
    x0 = (2 * C * D - B * E) / den
    y0 = (2 * A * E - B * D) / den
    fc = A * x0 * x0 + B * x0 * y0 + C * y0 * y0 + D * x0 + E * y0 + F
    # Eigen-decomposition of the quadratic form [[A, B/2], [B/2, C]].
    tr = A + C
    diff = np.sqrt((A - C) ** 2 + B * B)
    lam_small = (tr - diff) / 2.0
    lam_big = (tr + diff) / 2.0
    # Orient so that the form is positive definite (the conic is defined up to sign).
    sign = np.where(lam_big > 0, 1.0, -1.0)
    lam1 = np.where(sign > 0, lam_small, -lam_big)  # smaller positive eigenvalue -> major axis
    lam2 = np.where(sign > 0, lam_big, -lam_small)
    rhs = -fc * sign
    ok &= (lam1 > 0) & (lam2 > 0) & (rhs > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        semi_major = np.sqrt(np.where(ok, rhs / lam1, 1.0))
        semi_minor = np.sqrt(np.where(ok, rhs / lam2, 1.0))
    # Major-axis direction: eigenvector of the smaller eigenvalue of sign*[[A,B/2],[B/2,C]].
    a_s, b_s, c_s = A * sign, B * sign, C * sign
    angle = 0.5 * np.arctan2(-b_s, c_s - a_s)
    # arctan2 form above gives the direction of the smallest-eigenvalue eigenvector.
    centre = mean + np.stack([x0, y0], axis=1) * scale[:, None]
    # Approximate geometric residual: radial misfit scaled by the mean radius.
    cosa, sina = np.cos(angle), np.sin(angle)
    dx = q[:, 0] - x0[seg]
    dy = q[:, 1] - y0[seg]
    u = (dx * cosa[seg] + dy * sina[seg]) / semi_major[seg]
    v = (-dx * sina[seg] + dy * cosa[seg]) / semi_minor[seg]
    r = np.sqrt(u * u + v * v)
    mean_radius = np.sqrt(semi_major * semi_minor)
    res = (r - 1.0) * mean_radius[seg]
    rms = np.sqrt(np.add.reduceat(res * res, starts) / counts) * scale
    ok &= np.isfinite(semi_major) & np.isfinite(semi_minor) & np.isfinite(centre).all(axis=1)
    return EllipseFits(centre, 2 * semi_major * scale, 2 * semi_minor * scale, angle, rms, ok)


def fit_ellipse(points: np.ndarray) -> EllipseFits:
    """Fit one ellipse to ``points (N, 2)`` (N >= 5); fields are length-1 arrays."""
    return fit_ellipses(points, np.zeros(1, dtype=np.int64))


def image_ellipse(cx: float, cy: float, major: float, minor: float, angle_rad: float) -> Ellipse:
    """The shared ``Ellipse`` for an ellipse in pixel coordinates (column, row) whose major axis
    points along ``atan2(d_row, d_col) = angle_rad``; the shared type counts the angle
    counter-clockwise as seen (rows grow downward), in [0, 180)."""
    angle_deg = math.degrees(-angle_rad) % 180.0
    if angle_deg >= 180.0:
        angle_deg = 0.0
    return Ellipse(float(cx), float(cy), float(major), float(minor), angle_deg)
