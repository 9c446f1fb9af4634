"""The default mode's shadow finder: contact shadows relative to the lit mat, with sub-pixel
outlines, inside a mat region found once.

Why this shape:
- Light through the mat varies smoothly (room lamps, vignetting); a contact blocks most of it
  locally. So a pixel is "contact" when its red level is below ``contact_ratio`` times the lit
  mat's level *around it*. The lit level is a grey-level closing of the red channel at low
  resolution (an upper envelope that fills dark blobs narrower than the kernel), recomputed
  every frame: it follows lighting changes at once and, unlike a temporal background, needs no
  empty frame to start from (a capture set has a contact in every frame).
- A hovering foot's shadow is lighter and blurred: the darkest part of a blob (its core) must
  reach ``max_core_ratio`` to count as contact.
- The outline is placed at the level halfway between the blob's core and the lit mat around it,
  found by linear interpolation along rays from the blob centre: the 50 % point of a blurred
  edge, so the outline and the size do not move with contrast, exposure or blur.
- Everything runs inside the bounding box of the mat region into preallocated buffers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from estimator.masks import bgr_to_yuv, trampoline_mask


@dataclass(frozen=True, slots=True)
class ShadowParams:
    """Tunables of the shadow finder (all have a physical reading, see the module docstring)."""

    contact_ratio: float = 0.55      # candidate pixel: red < ratio * lit level
    max_core_ratio: float = 0.30     # a contact transmits <= ~0.2 of the light; a shadow above it more
    min_area_px: float = 40.0        # smaller blobs are noise or a toe at the rim
    min_lit_level: float = 30.0      # below this the mat is not lit: nothing can be seen
    envelope_kernel_px: int = 120    # wider than any contact's width in the image
    downscale: int = 4               # resolution step of the lit-level envelope
    rim_margin_px: int = 4           # the mat's rim (frame, springs) is left out
    max_contacts: int = 4

    def __post_init__(self) -> None:
        if not 0 < self.max_core_ratio <= self.contact_ratio < 1:
            raise ValueError("ShadowParams: need 0 < max_core_ratio <= contact_ratio < 1")
        if self.downscale < 1 or self.envelope_kernel_px < self.downscale:
            raise ValueError("ShadowParams: bad downscale / envelope_kernel_px")


@dataclass(frozen=True, slots=True)
class MatRegion:
    """Where the mat is: the bounding box ``(x0, y0, x1, y1)`` and the mask inside it
    ``(y1-y0, x1-x0)`` uint8 0/255."""

    box: tuple[int, int, int, int]
    mask: np.ndarray

    @property
    def empty(self) -> bool:
        return self.mask.size == 0


def find_mat_region(frame_bgr: np.ndarray, rim_margin_px: int = 4) -> MatRegion:
    """The mat from one frame: the paper's trampoline mask (Otsu on V), made convex so that a
    foot shadow at the rim cannot cut a notch into it, shrunk by ``rim_margin_px``. An empty
    region when no red mat is in view."""
    v = bgr_to_yuv(frame_bgr)[:, :, 2].copy()
    mask = trampoline_mask(v, rim_margin_px=0)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return MatRegion((0, 0, 0, 0), np.zeros((0, 0), np.uint8))
    hull = cv2.convexHull(max(contours, key=cv2.contourArea))
    full = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(full, [hull], -1, 255, thickness=cv2.FILLED)
    if rim_margin_px > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * rim_margin_px + 1,) * 2)
        full = cv2.erode(full, k)
    x, y, w, h = cv2.boundingRect(full)
    if w == 0 or h == 0:
        return MatRegion((0, 0, 0, 0), np.zeros((0, 0), np.uint8))
    return MatRegion((x, y, x + w, y + h), np.ascontiguousarray(full[y : y + h, x : x + w]))


@dataclass(frozen=True, slots=True)
class Shadow:
    """One contact shadow. ``outline (M, 2)`` sub-pixel points (column, row) in full-frame
    pixels; ``area_px``; ``core``/``lit`` ratio levels; ``confidence`` in [0, 1]; the image
    ellipse fitted to the outline as ``(cx, cy, major, minor, angle_rad)``."""

    outline: np.ndarray
    area_px: float
    core: float
    lit: float
    confidence: float
    ellipse: tuple[float, float, float, float, float]


_OFFSETS = np.arange(-3.0, 4.0)  # samples along each ray, pixels from the contour point
_OFFSETS_F32 = _OFFSETS.astype(np.float32)
_MAX_OUTLINE_POINTS = 96  # enough for a sub-pixel ellipse; more only costs time


class ShadowFinder:
    """Finds contact shadows in frames, reusing its buffers (one instance per stream).

    Detection runs on a subsampled grid of the mat's red channel (every ``downscale``-th pixel):
    lit envelope, candidate mask and blobs. Only each blob's neighbourhood is then looked at in
    full resolution for the sub-pixel outline, so the per-frame cost hardly depends on the
    frame size.
    """

    def __init__(self, region: MatRegion, params: ShadowParams | None = None) -> None:
        if region.empty:
            raise ValueError("ShadowFinder: empty mat region")
        self.region = region
        self.params = params or ShadowParams()
        p = self.params
        d = p.downscale
        mask = region.mask
        self._small_mask = np.ascontiguousarray(mask[::d, ::d])
        sh, sw = self._small_mask.shape
        self._outside_small = cv2.bitwise_not(self._small_mask)
        self._small = np.zeros((sh, sw), np.uint8)
        self._tmp = np.zeros_like(self._small)
        self._env_small = np.zeros_like(self._small)
        self._env_f32 = np.zeros((sh, sw), np.float32)
        self._thr_small = np.zeros_like(self._small)
        self._cand_small = np.zeros_like(self._small)
        k = max(3, int(round(p.envelope_kernel_px / d)) | 1)
        self._kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
        self._ring_inner = cv2.getStructuringElement(cv2.MORPH_RECT, (9, 9))
        # The 19x19 outer dilation as 11x11 applied to the 9x9 one (rectangles compose exactly).
        self._ring_step = cv2.getStructuringElement(cv2.MORPH_RECT, (11, 11))

    def find(self, frame_bgr: np.ndarray) -> list[Shadow]:
        """Contact shadows of ``frame_bgr (H, W, 3)`` uint8, largest first (maybe none)."""
        p = self.params
        d = p.downscale
        x0, y0, x1, y1 = self.region.box
        np.copyto(self._small, frame_bgr[y0:y1:d, x0:x1:d, 2])
        # A closing restricted to the mat: the dark outside must not enter the max, nor the
        # bright fill the min (else the lit level near the rim is wrong).
        cv2.bitwise_and(self._small, self._small_mask, dst=self._tmp)
        cv2.dilate(self._tmp, self._kernel, dst=self._tmp)
        cv2.max(self._tmp, self._outside_small, dst=self._tmp)
        cv2.erode(self._tmp, self._kernel, dst=self._env_small)
        cv2.threshold(self._env_small, p.min_lit_level, 0, cv2.THRESH_TOZERO, dst=self._thr_small)
        cv2.convertScaleAbs(self._thr_small, dst=self._thr_small, alpha=p.contact_ratio)
        cv2.compare(self._small, self._thr_small, cv2.CMP_LT, dst=self._cand_small)
        cv2.bitwise_and(self._cand_small, self._small_mask, dst=self._cand_small)
        min_small = p.min_area_px / (d * d)
        if cv2.countNonZero(self._cand_small) < min_small:
            return []
        n, _, stats, centroids = cv2.connectedComponentsWithStats(self._cand_small, connectivity=8)
        areas = stats[:, cv2.CC_STAT_AREA].tolist()  # plain ints: no numpy scalar per blob
        blobs = [i for i in range(1, n) if areas[i] >= min_small]
        if not blobs:
            return []
        blobs.sort(key=lambda i: -areas[i])
        env_small = self._env_f32
        np.copyto(env_small, self._env_small)
        shadows = []
        for i in blobs[: p.max_contacts]:
            shadow = self._blob(frame_bgr, stats[i].tolist(), centroids[i].tolist(), env_small)
            if shadow is not None:
                shadows.append(shadow)
        shadows.sort(key=lambda s: -s.area_px)
        return shadows

    def _blob(self, frame_bgr: np.ndarray, stat: list[int], centroid: list[float],
              env_small: np.ndarray) -> Shadow | None:
        """The full-resolution look at one blob found on the subsampled grid (``stat``: its row
        of ``connectedComponentsWithStats``' stats, ``centroid``: column, row)."""
        p = self.params
        d = p.downscale
        x0, y0, x1, y1 = self.region.box
        h, w = self.region.mask.shape
        margin = 3 * d
        bx, by = stat[cv2.CC_STAT_LEFT] * d, stat[cv2.CC_STAT_TOP] * d
        bw, bh = stat[cv2.CC_STAT_WIDTH] * d, stat[cv2.CC_STAT_HEIGHT] * d
        xa, ya = max(bx - margin, 0), max(by - margin, 0)
        xb, yb = min(bx + bw + margin, w), min(by + bh + margin, h)
        crop = frame_bgr[y0 + ya : y0 + yb, x0 + xa : x0 + xb]
        # The lit level at full resolution: bilinear from the subsampled grid, whose sample
        # (i, j) sits at full-resolution pixel (d * i, d * j).
        to_small = np.array([[1.0 / d, 0.0, xa / d], [0.0, 1.0 / d, ya / d]])
        env = cv2.warpAffine(env_small, to_small, (xb - xa, yb - ya),
                             flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                             borderMode=cv2.BORDER_REPLICATE)
        cv2.max(env, p.min_lit_level * 0.5, dst=env)  # the unlit rim: no division by ~0
        # The red channel divided straight from uint8 (no float copy of it first).
        ratio = cv2.divide(cv2.extractChannel(crop, 2), env, dtype=cv2.CV_32F)
        mat = self.region.mask[ya:yb, xa:xb]
        cand = cv2.bitwise_and(cv2.compare(ratio, p.contact_ratio, cv2.CMP_LT), mat)
        contours, _ = cv2.findContours(cand, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None
        # The contour of this blob: the one nearest the subsampled blob's centroid.
        cx_s, cy_s = centroid[0] * d - xa, centroid[1] * d - ya
        best, best_d, mom = None, np.inf, None
        for c in contours:
            if len(c) < 8:
                continue
            m = cv2.moments(c)
            if m["m00"] <= 0:
                continue
            dist = (m["m10"] / m["m00"] - cx_s) ** 2 + (m["m01"] / m["m00"] - cy_s) ** 2
            if dist < best_d:
                best, best_d, mom = c, dist, m
        if best is None or mom["m00"] < p.min_area_px:
            return None
        area = mom["m00"]
        centre = np.array([mom["m10"] / area, mom["m01"] / area])
        levels = self._levels(ratio, cand, mat, area)
        if levels is None:
            return None
        core, lit = levels
        if lit - core < 0.2:
            return None
        outline, valid_fraction = _iso_outline(best, centre, ratio, mat, 0.5 * (core + lit))
        if outline.shape[0] < 8:
            return None
        (ecx, ecy), (ea, eb), edeg = cv2.fitEllipseDirect(outline)
        ang = math.radians(edeg)
        if eb > ea:
            ea, eb, ang = eb, ea, ang + math.pi / 2
        # Confidence: edge contrast, how much of the outline was found, and how well the blob
        # fills its ellipse (a disk or a sole nearly does; a ragged lighting artefact does not).
        fill = area / max(math.pi / 4 * ea * eb, 1e-9)
        shape = max(0.0, 1.0 - 2.0 * abs(1.0 - fill))
        contrast = min(1.0, (lit - core) / 0.5)
        confidence = contrast * valid_fraction * shape
        outline = outline.astype(np.float64) + (x0 + xa, y0 + ya)
        return Shadow(outline, float(area), core, lit, min(max(float(confidence), 0.0), 1.0),
                      (float(ecx + x0 + xa), float(ecy + y0 + ya), float(ea), float(eb), float(ang)))

    def _levels(self, ratio: np.ndarray, cand: np.ndarray, mat: np.ndarray,
                area: float) -> tuple[float, float] | None:
        """(core, lit) ratio levels around one blob: the mean of its darkest tenth (the darkest
        pixels of the crop are the blob's) and the mean of a ring of mat 5 to 9 px out (beyond
        the penumbra, still close). None when the ring is too thin to measure or the core is
        lighter than ``max_core_ratio`` (a hovering foot: not a contact)."""
        flat = ratio[::2, ::2].ravel()  # every 4th pixel is plenty for a decile
        k = int(min(max(area // 40, 1), flat.size))
        core = float(np.partition(flat, k - 1)[:k].sum()) / k
        if core > self.params.max_core_ratio:
            return None  # decided before the ring's dilations, which cost more
        inner = cv2.dilate(cand, self._ring_inner)
        ring = cv2.dilate(inner, self._ring_step)
        cv2.subtract(ring, inner, dst=ring)
        cv2.bitwise_and(ring, mat, dst=ring)
        if cv2.countNonZero(ring) < 8:
            return None
        lit = cv2.mean(ratio, mask=ring)[0]
        return core, lit


def _iso_outline(contour: np.ndarray, centre: np.ndarray, ratio: np.ndarray, mat: np.ndarray,
                 level: float) -> tuple[np.ndarray, float]:
    """Sub-pixel points ``(M, 2)`` where ``ratio`` crosses ``level``, searched along rays from
    ``centre`` through (up to ``_MAX_OUTLINE_POINTS``) contour pixels, and the fraction of rays
    that found a crossing inside the mat."""
    pts = contour.reshape(-1, 2)
    if pts.shape[0] > _MAX_OUTLINE_POINTS:
        pts = pts[:: -(-pts.shape[0] // _MAX_OUTLINE_POINTS)]
    pts = pts.astype(np.float32)
    dvec = pts - centre.astype(np.float32)
    norm = np.hypot(dvec[:, 0], dvec[:, 1])
    keep = norm > 1.0
    if not keep.all():
        pts, dvec, norm = pts[keep], dvec[keep], norm[keep]
    if pts.shape[0] == 0:
        return np.zeros((0, 2)), 0.0
    n = dvec / norm[:, None]
    # Bilinear samples along every ray in one call (the crop's margin keeps them inside), from
    # one (M, offsets, 2) map of sample points.
    xy = pts[:, None, :] + n[:, None, :] * _OFFSETS_F32[None, :, None]
    s = cv2.remap(ratio, xy, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    below = s < level
    cross = below[:, :-1] > below[:, 1:]  # below here, not below at the next sample
    first = np.argmax(cross, axis=1)  # the first crossing going outward
    at = first + np.arange(0, s.size, s.shape[1])  # flat index of each ray's crossing
    ok = cross.ravel()[at - np.arange(s.shape[0])] & below[:, 0]
    flat = s.ravel()
    s0, s1 = flat[at], flat[at + 1]
    gap = np.maximum(s1 - s0, 1e-9)
    frac = np.minimum(np.maximum((level - s0) / gap, 0.0), 1.0)
    t = _OFFSETS_F32[first] + frac.astype(np.float32, copy=False)
    out = pts + n * t[:, None]
    # Points whose edge lies on the mat's rim are the mask's edge, not the shadow's.
    on_mat = cv2.remap(mat, out.reshape(-1, 1, 2), None, cv2.INTER_NEAREST,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    ok &= on_mat.ravel() > 0
    return out[ok], float(np.count_nonzero(ok)) / ok.size
