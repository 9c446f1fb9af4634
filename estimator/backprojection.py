"""The default mode's geometry: shadow outlines back-projected through the calibrated camera.

A flat contact (a jig, a sole) of real size ``L`` lying at height ``h`` above the camera, parallel
to the mat, is seen along rays that meet the plane ``z = 1`` of the mat frame in a figure of size
``L / h`` (exact perspective). So ``h = L / size``, the depth is ``Z = D - h`` and the centroid of
the figure times ``h`` is ``(X, Y)``, up to the camera's offset from the mat's axis. The camera's
mounting rotation (tilt and yaw) is undone first: mat-frame rays are ``R @ camera_rays``.

The figure is measured as a polygon (the outline points in order): its area centroid, and its
length along its principal axis. For an elongated figure (a sole) the length is the extent of
the points along that axis, the heel-to-toe length the user gives whatever the sole's shape (a
fitted ellipse's major axis differs from it by a shape factor). For a round figure (the jig)
the extent is decided by the few points at the ends, so the least-squares ellipse's major axis
(which uses every point) is the better estimate of the diameter; between the two (aspect ratio
from 0.6 to 0.9) the length blends from one to the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from estimator.camera import CameraModel
from estimator.ellipse import EllipseFits, fit_ellipses

MIN_RAY_Z = 0.05  # rays this close to the mat plane carry no usable geometry


def rotation_matrix(rotvec: np.ndarray) -> np.ndarray:
    """The 3x3 rotation of the rotation vector ``rotvec (3,)`` (radians): OpenCV's Rodrigues,
    the one implementation the estimator, its calibration and the simulator share."""
    return cv2.Rodrigues(np.asarray(rotvec, dtype=np.float64).reshape(3, 1))[0]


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


FEW_OUTLINES = 8  # up to this many (a frame's contacts), OpenCV one by one beats batched numpy
ROUND_ASPECT = (0.6, 0.9)  # minor/major: below, the extent; above, the ellipse's major axis


@dataclass(frozen=True, slots=True)
class OutlineShapes:
    """Plane measures, one row per outline: ``centre (F, 2)`` area centroid, ``length (F,)``
    (see the module docstring), ``axis_rad (F,)`` principal axis direction, ``ok (F,)`` and
    ``width (F,)``, the extent across that axis (length / width does not change with depth, so a
    partial contact, a toe or a heel, shows as a change of it)."""

    centre: np.ndarray
    length: np.ndarray
    axis_rad: np.ndarray
    ok: np.ndarray
    width: np.ndarray | None = None
    ends: np.ndarray | None = None  # (F, 2): extent from the centroid to the +axis and the -axis end


def _first_where(hit: np.ndarray, seg: np.ndarray, n_sets: int) -> np.ndarray:
    """The first index of each set (``seg (M,)`` its set per point) where ``hit (M,)``."""
    first = np.full(n_sets, hit.size, np.int64)
    where = np.flatnonzero(hit)
    np.minimum.at(first, seg[where], where)
    return first


def polygon_moments(points: np.ndarray, starts: np.ndarray, refine_within: float = math.inf) -> OutlineShapes:
    """Area centroid, principal axis and extent along it of each closed polygon
    ``points[starts[i]:starts[i+1]]`` (points in order along the outline), batched; the ends
    refined between samples (:func:`end_vertex`) where they lie within ``refine_within`` of the
    origin."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    starts = np.asarray(starts, dtype=np.int64).ravel()
    n_sets = starts.size
    counts = np.diff(np.append(starts, pts.shape[0]))
    seg = np.repeat(np.arange(n_sets), counts)
    mean = np.add.reduceat(pts, starts, axis=0) / counts[:, None]
    q = pts - mean[seg]
    nxt = np.arange(pts.shape[0]) + 1
    nxt[starts + counts - 1] = starts  # close each polygon
    x, y = q[:, 0], q[:, 1]
    xn, yn = x[nxt], y[nxt]
    cross = x * yn - xn * y
    area2 = np.add.reduceat(cross, starts)  # twice the signed area
    sign = np.where(area2 < 0, -1.0, 1.0)
    ok = (counts >= 3) & (np.abs(area2) > 1e-18)
    safe = np.where(ok, area2, 1.0)
    cx = np.add.reduceat((x + xn) * cross, starts) / (3.0 * safe)
    cy = np.add.reduceat((y + yn) * cross, starts) / (3.0 * safe)
    ixx = np.add.reduceat((x * x + x * xn + xn * xn) * cross, starts) / 12.0
    iyy = np.add.reduceat((y * y + y * yn + yn * yn) * cross, starts) / 12.0
    ixy = np.add.reduceat((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * cross, starts) / 24.0
    half_area = 0.5 * safe
    cxx = (ixx - half_area * cx * cx) * sign
    cyy = (iyy - half_area * cy * cy) * sign
    cxy = (ixy - half_area * cx * cy) * sign
    axis = 0.5 * np.arctan2(2.0 * cxy, cxx - cyy)
    proj = x * np.cos(axis)[seg] + y * np.sin(axis)[seg]
    across = y * np.cos(axis)[seg] - x * np.sin(axis)[seg]
    width = np.maximum.reduceat(across, starts) - np.minimum.reduceat(across, starts)
    # Each outline's farthest sample either way along the axis (the first of equals), refined
    # between the samples (end_vertex).
    hi_i = _first_where(proj == np.maximum.reduceat(proj, starts)[seg], seg, n_sets).tolist()
    lo_i = _first_where(proj == np.minimum.reduceat(proj, starts)[seg], seg, n_sets).tolist()
    radius = np.hypot(pts[:, 0], pts[:, 1]).tolist()
    bounds = list(zip(starts.tolist(), (starts + counts).tolist()))
    hi = np.array([_end_reach(proj[a:b], across[a:b], i - a) if radius[i] < refine_within
                   else float(proj[i]) for (a, b), i in zip(bounds, hi_i)])
    lo = np.array([_end_reach(proj[a:b], across[a:b], i - a, -1.0) if radius[i] < refine_within
                   else float(proj[i]) for (a, b), i in zip(bounds, lo_i)])
    length = hi - lo
    along = cx * np.cos(axis) + cy * np.sin(axis)
    ends = np.stack([hi - along, along - lo], axis=1)
    centre = mean + np.stack([cx, cy], axis=1)
    ok &= np.isfinite(length) & (length > 0) & np.isfinite(centre).all(axis=1)
    return OutlineShapes(centre, length, axis, ok, width, ends)


def end_vertex(p0: float, p1: float, p2: float, q0: float, q1: float, q2: float) -> float:
    """How far an outline reaches along its axis at its farthest sample (``p1`` along the axis,
    ``q1`` across it), refined between the samples: the vertex of the parabola through it and its
    two neighbours on the outline (``p0, q0`` and ``p2, q2``). A smooth convex end is locally a
    parabola across the axis, and the outline is sampled every few pixels: the farthest sample
    falls short of the end by up to spacing^2 / (8 r) (r the end's radius), more for a narrow end
    (a toe) than a broad one (the jig), and by how much depends on where the samples fall. Where
    the three do not bracket a convex end (a flat or cut end, a corner), the sample itself; the
    step out is bounded by the neighbours' own spread. Plain floats: two ends per contact per
    frame, where numpy's per-call cost would be most of it."""
    if not (q0 - q1) * (q2 - q1) < 0.0:
        return p1
    d01 = (p1 - p0) / (q1 - q0)
    a = ((p2 - p1) / (q2 - q1) - d01) / (q2 - q0)
    if not a < 0.0:
        return p1
    b = d01 - a * (q0 + q1)
    qv = -b / (2.0 * a)
    if (qv - q0) * (qv - q2) > 0.0:
        return p1
    step = min(p0 - a * q0 * q0 - b * q0 - b * b / (4.0 * a) - p1, p1 - min(p0, p2))
    return p1 + step if step > 0.0 and math.isfinite(step) else p1


def _within(points: np.ndarray, i: int, radius: float) -> bool:
    return math.hypot(float(points[i, 0]), float(points[i, 1])) < radius


def _end_reach(along: np.ndarray, across: np.ndarray, i: int, sign: float = 1.0) -> float:
    """:func:`end_vertex` at sample ``i`` of the closed outline ``along``/``across`` (M,): its
    reach along ``sign`` times the axis."""
    m = along.shape[0]
    j, k = (i - 1) % m, (i + 1) % m
    return sign * end_vertex(sign * float(along[j]), sign * float(along[i]), sign * float(along[k]),
                             float(across[j]), float(across[i]), float(across[k]))


def _blend_length(extent: np.ndarray, fits: EllipseFits) -> np.ndarray:
    major = np.where(fits.ok, fits.major, 0.0)
    aspect = np.where(major > 0, fits.minor / np.where(major > 0, major, 1.0), 0.0)
    w = np.clip((aspect - ROUND_ASPECT[0]) / (ROUND_ASPECT[1] - ROUND_ASPECT[0]), 0.0, 1.0)
    return w * major + (1.0 - w) * extent


def _shapes_one_by_one(pts: np.ndarray, starts: np.ndarray, refine_within: float = math.inf) -> OutlineShapes:
    """The same measures with OpenCV per outline (``cv2.moments`` of the polygon,
    ``cv2.fitEllipseDirect``): the per-frame path."""
    n = starts.size
    begins = starts.tolist()
    ends = begins[1:] + [pts.shape[0]]
    # One array for the float measures (columns: centre, length, axis, width): fewer calls.
    table = np.zeros((n, 5))
    centre, length, axis, width = table[:, 0:2], table[:, 2], table[:, 3], table[:, 4]
    reach = np.full((n, 2), np.nan)
    ok = np.zeros(n, bool)
    lo, hi = ROUND_ASPECT
    for i in range(n):
        seg = pts[begins[i] : ends[i]]
        if seg.shape[0] < 5:
            continue
        mean = np.add.reduce(seg, axis=0) / seg.shape[0]  # ndarray.sum without its Python wrapper
        q = seg - mean
        scale = 1000.0 / max(cv2.norm(q, cv2.NORM_INF), 1e-12)  # max |q|, one call
        q32 = (q * scale).astype(np.float32)
        m = cv2.moments(q32)
        (_, _), (a, b), _ = cv2.fitEllipseDirect(q32)
        if abs(m["m00"]) < 1e-9 or not (math.isfinite(a) and math.isfinite(b) and a > 0 and b > 0):
            continue
        ang = 0.5 * math.atan2(2.0 * m["mu11"], m["mu20"] - m["mu02"])
        ca, sa = math.cos(ang), math.sin(ang)
        proj = q @ np.array([[ca, -sa], [sa, ca]])
        along_p, across_p = proj[:, 0], proj[:, 1]
        _, _, (i_lo, _), (i_hi, _) = cv2.minMaxLoc(along_p)  # a 1-D array: locations (index, 0)
        hi_p = (_end_reach(along_p, across_p, i_hi) if _within(seg, i_hi, refine_within)
                else float(along_p[i_hi]))
        lo_p = (_end_reach(along_p, across_p, i_lo, -1.0) if _within(seg, i_lo, refine_within)
                else float(along_p[i_lo]))
        lo_w, hi_w, _, _ = cv2.minMaxLoc(across_p)
        extent = hi_p - lo_p
        width[i] = hi_w - lo_w
        major, minor = max(a, b) / scale, min(a, b) / scale
        w = min(max((minor / major - lo) / (hi - lo), 0.0), 1.0)
        centre[i, 0] = mean[0] + m["m10"] / (m["m00"] * scale)
        centre[i, 1] = mean[1] + m["m01"] / (m["m00"] * scale)
        along = (m["m10"] * ca + m["m01"] * sa) / (m["m00"] * scale)
        reach[i, 0], reach[i, 1] = hi_p - along, along - lo_p
        length[i] = w * major + (1.0 - w) * extent
        axis[i], ok[i] = ang, True
    return OutlineShapes(centre, length, axis, ok, width, reach)


def plane_map(camera: CameraModel, rotation: np.ndarray) -> np.ndarray:
    """:func:`plane_points` of every pixel's ray, as an image ``(H, W, 2)`` float32 (NaN where
    the ray does not meet the plane): the per-frame path looks outline points up in it with
    bilinear interpolation instead of unprojecting them one frame at a time. The mapping is
    smooth within a pixel; a lookup through ``cv2.remap`` is off by up to ~1e-4 plane units
    (its 1/32-pixel interpolation grid: ~0.03 mm at the mat, unbiased), which moves a contact
    by a few hundredths of a millimetre. ``cv2.remap`` takes at most 32767 points a side."""
    w, h = camera.image_size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pts, hit = plane_points(camera.unproject(np.stack([u.ravel(), v.ravel()], axis=1)), rotation)
    pts[~hit] = np.nan
    return np.ascontiguousarray(pts.reshape(h, w, 2), dtype=np.float32)


def plane_shapes(rays: np.ndarray, starts: np.ndarray, rotation: np.ndarray) -> OutlineShapes:
    """The outlines ``rays[starts[i]:starts[i+1]]`` (in order along each outline) met with the
    z = 1 mat plane and measured: centroid, principal axis, length (module docstring)."""
    pts, hit = plane_points(rays, rotation)
    return shapes_on_plane(pts, hit, starts)


def shapes_on_plane(pts: np.ndarray, hit: np.ndarray, starts: np.ndarray,
                    refine_within: float = math.inf) -> OutlineShapes:
    """:func:`plane_shapes` of outlines already on the plane: points ``pts (M, 2)``, ``hit
    (M,)`` whether each ray met it, split at ``starts``."""
    starts = np.asarray(starts, dtype=np.int64)
    bounds = starts.tolist() + [pts.shape[0]]  # plain ints: np.diff costs more than a frame's few
    if (0 < starts.size <= FEW_OUTLINES and hit.all()
            and min(b - a for a, b in zip(bounds, bounds[1:])) >= 5):
        return _shapes_one_by_one(pts, starts, refine_within)  # the usual per-frame case, kept lean
    counts = np.diff(np.append(starts, pts.shape[0]))
    if not hit.all():
        # Rays grazing the plane carry no geometry: leave them out.
        seg = np.repeat(np.arange(starts.size), counts)
        counts = np.bincount(seg[hit], minlength=starts.size)
        pts = pts[hit]
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    usable = counts >= 5
    if not usable.all():
        out = OutlineShapes(np.full((starts.size, 2), np.nan), np.full(starts.size, np.nan),
                            np.zeros(starts.size), np.zeros(starts.size, bool),
                            np.full(starts.size, np.nan), np.full((starts.size, 2), np.nan))
        if usable.any():
            seg = np.repeat(np.arange(starts.size), counts)
            sub_counts = counts[usable]
            sub = plane_shapes_of_points(pts[usable[seg]], np.concatenate(
                [[0], np.cumsum(sub_counts)[:-1]]).astype(np.int64), refine_within)
            out.centre[usable], out.length[usable] = sub.centre, sub.length
            out.axis_rad[usable], out.ok[usable] = sub.axis_rad, sub.ok
            out.width[usable] = sub.width
            out.ends[usable] = sub.ends
        return out
    return plane_shapes_of_points(pts, starts, refine_within)


def plane_shapes_of_points(pts: np.ndarray, starts: np.ndarray,
                           refine_within: float = math.inf) -> OutlineShapes:
    """Measures of plane outlines ``pts (P, 2)`` split at ``starts`` (each >= 5 points)."""
    if starts.size <= FEW_OUTLINES:
        return _shapes_one_by_one(pts, starts, refine_within)
    poly = polygon_moments(pts, starts, refine_within)
    fits = fit_ellipses(pts, starts)
    return OutlineShapes(poly.centre, _blend_length(poly.length, fits), poly.axis_rad,
                         poly.ok & fits.ok, poly.width, poly.ends)


def contacts_from_shapes(shapes: OutlineShapes, pose: MatPose,
                         contact_size_mm: float | None = None) -> np.ndarray:
    """``(F, 3)`` contact positions X, Y, Z (mm) from plane outline shapes under ``pose``
    (NaN rows where a shape could not be measured). ``contact_size_mm``: the effective contact
    size to use instead of the pose's."""
    good = shapes.ok & (shapes.length > 1e-12)
    size = pose.contact_size_mm if contact_size_mm is None else contact_size_mm
    h = size / np.where(good, shapes.length, 1.0)
    out = np.empty((shapes.length.size, 3))
    out[:, 0] = shapes.centre[:, 0] * h + pose.offset_mm[0]
    out[:, 1] = shapes.centre[:, 1] * h + pose.offset_mm[1]
    out[:, 2] = pose.mat_distance_mm - h
    out[~good] = np.nan
    return out


def locate_contacts(rays: np.ndarray, starts: np.ndarray, pose: MatPose,
                    rotation: np.ndarray | None = None) -> tuple[np.ndarray, OutlineShapes]:
    """``(F, 3)`` X, Y, Z of the outlines ``rays (M, 3)`` (points in order along each outline)
    split at ``starts (F,)``, and the plane shapes they came from. ``rotation`` is
    ``rotation_matrix(pose.rotvec)``, passed in to save recomputing it per frame."""
    rot = rotation_matrix(pose.rotvec) if rotation is None else rotation
    shapes = plane_shapes(rays, np.asarray(starts, dtype=np.int64), rot)
    return contacts_from_shapes(shapes, pose), shapes
