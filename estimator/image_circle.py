"""The fisheye's image circle, found in the images themselves.

A brightness threshold fails as soon as the surround of the circle is not black (sensor
pedestal, stray light, text burnt in by the camera, a grey letterbox): it then takes the whole
frame, or a circle too large. What every fisheye image does have is an edge along a circle:
the lit disk meets the unlit surround. So the views are averaged (boards move between views,
the circle does not), every ray out of a centre guess is searched for its strongest radial
edges (smoothed over a small wedge, so texture averages out while the coherent circle does
not; drops outward, and separately edges of either sign, the circle seen in more directions
kept), and a circle is fitted to those edge points robustly: RANSAC, then geometric least
squares on the inliers. The uncertainty is the largest of: the inliers' scatter, their
resampling by whole arcs (a bootstrap: edge errors run along the edge, and a circle cut by the
frame is pinned only by its visible arcs), the circles other RANSAC runs find nearly as strong,
and how well an edge is located at all. Rays that leave the frame (or
reach a letterbox's padding) before meeting the circle contribute nothing: a circle cut by
the frame is fitted to the arcs that are visible. Board corners found in the views are light
through the lens: the circle must enclose them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

N_RAYS = 360
WEDGE_DEG = 3.0
BOOTSTRAP_ARC_DEG = 10.0  # the uncertainty resamples the edge by arcs this long
BOOTSTRAP_REPLICATES = 100
EDGE_FLOOR_PX = 0.2  # how well a blurred edge is located at best (sub-pixel peak of the profile)


@dataclass(frozen=True, slots=True)
class ImageCircle:
    """``cx, cy, radius`` in pixels and their 1-sigma uncertainties; ``arc_fraction`` the
    fraction of directions in which the edge was seen (the rest left the frame or were unclear);
    ``inside_frame`` whether the whole circle lies within the image."""

    cx: float
    cy: float
    radius: float
    sigma_centre_px: float
    sigma_radius_px: float
    arc_fraction: float
    inside_frame: bool

    def to_dict(self) -> dict[str, float | bool]:
        return {"cx": self.cx, "cy": self.cy, "radius_px": self.radius,
                "sigma_centre_px": self.sigma_centre_px, "sigma_radius_px": self.sigma_radius_px,
                "arc_fraction": self.arc_fraction, "inside_frame": self.inside_frame}


def content_box(images: Sequence[np.ndarray]) -> tuple[int, int, int, int]:
    """``(x0, y0, x1, y1)`` (exclusive ends) of the image without letterbox padding: the border
    rows and columns that are one constant value in every view are padding, not picture."""
    stack = np.stack([_gray(i) for i in images[:8]]).astype(np.int16)
    lo, hi = stack.min(axis=0), stack.max(axis=0)
    h, w = lo.shape

    def const_line(line_lo: np.ndarray, line_hi: np.ndarray) -> bool:
        return int(line_hi.max()) - int(line_lo.min()) <= 2

    y0 = 0
    while y0 < h // 4 and const_line(lo[y0], hi[y0]):
        y0 += 1
    y1 = h
    while y1 > 3 * h // 4 and const_line(lo[y1 - 1], hi[y1 - 1]):
        y1 -= 1
    x0 = 0
    while x0 < w // 4 and const_line(lo[:, x0], hi[:, x0]):
        x0 += 1
    x1 = w
    while x1 > 3 * w // 4 and const_line(lo[:, x1 - 1], hi[:, x1 - 1]):
        x1 -= 1
    return x0, y0, x1, y1


def _gray(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def _edge_points(mean: np.ndarray, centre: tuple[float, float], box: tuple[int, int, int, int],
                 per_ray: int = 6, both_signs: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Candidate edge points ``(M, 2)``, the ray each is on and its strength, a few per ray."""
    h, w = mean.shape
    x0, y0, x1, y1 = box
    cx, cy = centre
    max_r = math.hypot(max(cx - x0, x1 - cx), max(cy - y0, y1 - cy))
    n_r = int(max_r)
    polar = cv2.warpPolar(mean, (n_r, N_RAYS), (cx, cy), max_r,
                          cv2.INTER_LINEAR | cv2.WARP_FILL_OUTLIERS | cv2.WARP_POLAR_LINEAR)
    wedge = max(1, int(round(WEDGE_DEG / 360.0 * N_RAYS)))
    # Smooth along the angle (a wedge) and lightly along the radius; wrap around the circle.
    padded = np.concatenate([polar[-wedge:], polar, polar[:wedge]])
    padded = cv2.blur(padded, (1, 2 * wedge + 1))[wedge:-wedge]
    padded = cv2.GaussianBlur(padded, (0, 0), sigmaX=1.5, sigmaY=0.1)
    # The lens' edge is usually lit inside, unlit outside: drops in brightness outward. Where
    # the scene is dark at the rim and the surround bright, it is a rise (``both_signs``).
    grad = np.abs(np.diff(padded, axis=1)) if both_signs else np.maximum(-np.diff(padded, axis=1), 0.0)
    radii = np.arange(grad.shape[1]) + 0.5 * max_r / n_r
    radii = radii * (max_r / n_r)
    angles = np.arange(N_RAYS) * (2 * math.pi / N_RAYS)
    ca, sa = np.cos(angles)[:, None], np.sin(angles)[:, None]
    px, py = cx + radii[None, :] * ca, cy + radii[None, :] * sa
    margin = 4.0
    inside = (px > x0 + margin) & (px < x1 - 1 - margin) & (py > y0 + margin) & (py < y1 - 1 - margin)
    inside &= radii[None, :] > 0.2 * min(x1 - x0, y1 - y0)
    grad = np.where(inside, grad, 0.0)
    pts, on_ray, strength = [], [], []
    for a in range(N_RAYS):
        g = grad[a]
        if not g.any():
            continue
        for _ in range(per_ray):
            j = int(np.argmax(g))
            if g[j] <= 0:
                break
            # Sub-sample peak by a parabola through the neighbours.
            off = 0.0
            if 0 < j < g.size - 1:
                den = g[j - 1] - 2 * g[j] + g[j + 1]
                off = 0.5 * (g[j - 1] - g[j + 1]) / den if den < 0 else 0.0
            r = (j + 0.5 + off) * (max_r / n_r)
            pts.append((cx + r * ca[a, 0], cy + r * sa[a, 0]))
            on_ray.append(a)
            strength.append(float(g[j]))
            g = g.copy()
            g[max(0, j - 6) : j + 7] = 0.0
    return np.array(pts, dtype=np.float64).reshape(-1, 2), np.array(on_ray, dtype=np.int64), np.array(strength)


def _circle_from_3(p: np.ndarray) -> tuple[float, float, float] | None:
    (x1, y1), (x2, y2), (x3, y3) = p
    d = 2 * (x1 * (y2 - y3) + x2 * (y3 - y1) + x3 * (y1 - y2))
    if abs(d) < 1e-9:
        return None
    s1, s2, s3 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2, x3 * x3 + y3 * y3
    ux = (s1 * (y2 - y3) + s2 * (y3 - y1) + s3 * (y1 - y2)) / d
    uy = (s1 * (x3 - x2) + s2 * (x1 - x3) + s3 * (x2 - x1)) / d
    return ux, uy, math.hypot(x1 - ux, y1 - uy)


def _ransac(pts: np.ndarray, ray: np.ndarray, weight: np.ndarray, tol: float, rng: np.random.Generator,
            r_range: tuple[float, float], lit: np.ndarray, iterations: int = 800) -> tuple[np.ndarray, float]:
    """Inliers of the circle with the most edge strength on it that encloses every ``lit``
    point, and how many rays it is seen on."""
    best, best_score = np.zeros(len(pts), bool), 0.0
    if len(pts) < 3:
        return best, 0.0
    for _ in range(iterations):
        c = _circle_from_3(pts[rng.choice(len(pts), 3, replace=False)])
        if c is None or not r_range[0] < c[2] < r_range[1]:
            continue
        if lit.size and float(np.max(np.hypot(lit[:, 0] - c[0], lit[:, 1] - c[1]))) > c[2]:
            continue
        inl = np.abs(np.hypot(pts[:, 0] - c[0], pts[:, 1] - c[1]) - c[2]) < tol
        score = float(weight[inl].sum())
        if score > best_score:
            best, best_score = inl, score
    return best, float(np.unique(ray[best]).size)


def _fit(p: np.ndarray, tol: float) -> tuple[float, float, float]:
    """Geometric least-squares circle (robust loss) through points ``(N, 2)``."""
    a = np.stack([p[:, 0], p[:, 1], np.ones(len(p))], axis=1)
    b = p[:, 0] ** 2 + p[:, 1] ** 2
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)  # Kasa's algebraic fit as the start
    cx, cy = sol[0] / 2, sol[1] / 2
    r = math.sqrt(max(sol[2] + cx * cx + cy * cy, 1e-9))
    fit = least_squares(lambda q: np.hypot(p[:, 0] - q[0], p[:, 1] - q[1]) - q[2], np.array([cx, cy, r]),
                        loss="soft_l1", f_scale=tol / 2)
    return float(fit.x[0]), float(fit.x[1]), float(fit.x[2])


def _block_bootstrap(p: np.ndarray, cx: float, cy: float, tol: float, rng: np.random.Generator,
                     replicates: int = BOOTSTRAP_REPLICATES) -> tuple[float, float]:
    """Spread (1 sigma) of the circle's centre and radius when the edge points ``p`` are
    resampled by arcs of ``BOOTSTRAP_ARC_DEG`` (whole arcs, with replacement): the edge's errors
    are correlated along it (texture, vignetting, a board at the rim), and a circle seen over
    part of its length is pinned only by the arcs that are in the frame; iid residuals say
    neither."""
    arc = (np.degrees(np.arctan2(p[:, 1] - cy, p[:, 0] - cx)) % 360.0 // BOOTSTRAP_ARC_DEG).astype(int)
    arcs = [np.flatnonzero(arc == a) for a in np.unique(arc)]
    if len(arcs) < 3:
        return math.inf, math.inf
    fits = []
    for _ in range(replicates):
        idx = np.concatenate([arcs[k] for k in rng.integers(0, len(arcs), len(arcs))])
        if np.unique(arc[idx]).size >= 3:
            fits.append(_fit(p[idx], tol))
    if len(fits) < replicates // 2:
        return math.inf, math.inf
    f = np.array(fits)
    return float(max(np.std(f[:, 0]), np.std(f[:, 1]))), float(np.std(f[:, 2]))


def find_image_circle(images: Sequence[np.ndarray], *, lit_points: np.ndarray | None = None,
                      seed: int = 0) -> ImageCircle | None:
    """The image circle of a set of views of one fisheye camera, or None when no circle is
    clear enough (fewer than a sixth of the directions show a consistent edge).

    ``lit_points (N, 2)``: pixels known to receive light through the lens (e.g. detected board
    corners): the circle encloses them. A scene has circles of its own (a ceiling's rim, a
    lamp's glow), which can be stronger edges than the lens' own; a board seen beyond one
    proves it is not the lens' edge."""
    if len(images) == 0:
        return None
    grays = [_gray(i).astype(np.float32) for i in images]
    mean = np.mean(grays, axis=0).astype(np.float32)
    box = content_box(images)
    # Drops outward first (a lit disk in a dark surround); then edges of either sign (a dark rim
    # in a bright surround: a letterbox, stray light, a camera's overlay). The lens' circle is the
    # one seen in more directions: on a simulated 200 degree lens in a bright textured surround,
    # drops alone found r 409 +-80 px over 35 % of the circle, either sign r 433 (true 432) over all of it.
    found = [_find(mean, box, lit_points, seed, both) for both in (False, True)]
    found = [c for c in found if c is not None]
    return max(found, key=lambda c: c.arc_fraction, default=None)


def _find(mean: np.ndarray, box: tuple[int, int, int, int], lit_points: np.ndarray | None, seed: int,
          both_signs: bool) -> ImageCircle | None:
    h, w = mean.shape
    x0, y0, x1, y1 = box
    rng = np.random.default_rng(seed)
    centre = ((x0 + x1 - 1) / 2.0, (y0 + y1 - 1) / 2.0)
    r_range = (0.2 * min(x1 - x0, y1 - y0), 1.2 * math.hypot(x1 - x0, y1 - y0) / 2)
    result = None
    for _ in range(3):  # re-cast the rays from the fitted centre: they then meet the edge square on
        pts, ray, strength = _edge_points(mean, centre, box, both_signs=both_signs)
        tol = max(1.5, 0.006 * min(w, h))
        lit = np.zeros((0, 2)) if lit_points is None else np.asarray(lit_points, dtype=np.float64).reshape(-1, 2)
        # Several RANSAC runs, the one with the most edge strength on its circle kept: one run
        # alone can settle on a different arc of a partly visible circle.
        runs = [_ransac(pts, ray, strength, tol, rng, r_range, lit)[0] for _ in range(4)]
        inl = max(runs, key=lambda m: float(strength[m].sum()))
        if inl.sum() < N_RAYS / 6:
            break
        p = pts[inl]
        cx, cy, r = _fit(p, tol)
        resid = np.hypot(p[:, 0] - cx, p[:, 1] - cy) - r
        keep = np.abs(resid) < 3 * max(float(np.std(resid)), 0.3)
        p, resid = p[keep], resid[keep]
        sigma = float(np.std(resid)) if len(resid) > 3 else tol
        jac = np.stack([(cx - p[:, 0]) / np.maximum(r + resid, 1e-9), (cy - p[:, 1]) / np.maximum(r + resid, 1e-9),
                        -np.ones(len(p))], axis=1)
        try:
            cov = np.linalg.inv(jac.T @ jac) * sigma**2
            # Neighbouring rays share their smoothing wedge: about one independent point per wedge.
            cov *= max(1.0, WEDGE_DEG * 2 / (360.0 / N_RAYS))
        except np.linalg.LinAlgError:
            break
        angles = np.unique(np.round(np.degrees(np.arctan2(p[:, 1] - cy, p[:, 0] - cx))).astype(int) % 360)
        inside_frame = cx - r >= x0 - 1 and cy - r >= y0 - 1 and cx + r <= x1 and cy + r <= y1
        # A partly visible circle can be fitted about as well through other arcs: the other runs'
        # circles (those nearly as strong) widen the uncertainty to what the data really pins down.
        best = float(strength[inl].sum())
        alts = [_fit(pts[m], tol) for m in runs if m.sum() >= N_RAYS / 6 and float(strength[m].sum()) >= 0.8 * best]
        spread_c = max((math.hypot(a[0] - cx, a[1] - cy) for a in alts), default=0.0)
        spread_r = max((abs(a[2] - r) for a in alts), default=0.0)
        result = ImageCircle(cx, cy, r,
                             max(float(math.sqrt(max(cov[0, 0], cov[1, 1]))), spread_c, EDGE_FLOOR_PX),
                             max(float(math.sqrt(cov[2, 2])), spread_r, EDGE_FLOOR_PX),
                             float(len(angles) / 360.0), bool(inside_frame))
        inliers = (p, tol)
        if math.hypot(cx - centre[0], cy - centre[1]) < 0.5:
            break
        centre = (cx, cy)
    if result is None:
        return None
    boot_c, boot_r = _block_bootstrap(inliers[0], result.cx, result.cy, inliers[1], rng)
    return dataclasses.replace(result, sigma_centre_px=max(result.sigma_centre_px, boot_c),
                               sigma_radius_px=max(result.sigma_radius_px, boot_r))
