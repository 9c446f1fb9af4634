"""The default mode's shadow finder: contact shadows relative to the lit mat, with sub-pixel
outlines, inside a mat region found once.

Why this shape:
- Light through the mat varies smoothly (room lamps, vignetting); a contact blocks most of it
  locally. So a pixel is "contact" when its red level is below ``contact_ratio`` times the lit
  mat's level *around it*. The lit level is a grey-level closing of the red channel at low
  resolution (an upper envelope that fills dark blobs narrower than the kernel), recomputed
  every frame: it follows lighting changes at once and, unlike a temporal background, needs no
  empty frame to start from (a capture set has a contact in every frame).
- A hovering foot's shadow is lighter and blurred: the darkest part of a blob (its core, the
  mean of its own darkest tenth, other blobs nearby left out) must reach ``max_core_ratio`` to
  count as contact. This is decided on the subsampled grid, before any full-resolution work.
- The outline is placed at the level halfway between the blob's core and the lit mat just
  beyond its edge, found by linear interpolation along rays from the blob centre through its
  coarse outline: the 50 % point of a blurred edge, so the outline and the size do not move
  with contrast or exposure, nor with blur but for its curvature term (a blurred disk's 50 %
  contour shrinks by ~sigma^2 / (2 r): ~1 mm of depth from 1.2 to 2 px of blur at 40 mm deep),
  which the correction's size scale absorbs for a given camera.
- Speed: the subsampled grid (every ``downscale``-th pixel of the mat's bounding box, into
  preallocated buffers) finds the blobs, their cores and coarse outlines; the full-resolution
  frame is only sampled along the rays, every blob of a frame in one compiled call
  (:mod:`estimator.rays`). Per-call overhead, not pixels, is what costs here, so the code
  counts calls.
"""

from __future__ import annotations

import math
from itertools import accumulate
from dataclasses import dataclass

import cv2
import numpy as np

from estimator.masks import bgr_to_yuv, ellipse_morphology, mask_runs, trampoline_outline
from estimator.rays import follow_fabric, trace_rays
from estimator.settings import ShadowParams


# The deflected mat sags toward the lens inside its fixed rim, so a deep press near the edge is
# seen beyond the resting mat's outline (a sole 130 mm deep with its toe 275 mm out at ~4 degrees
# beyond a rim seen at 61 degrees). The region carries a band this share of its equivalent radius
# wide beyond the resting outline, where fabric is told from frame and springs by its colour.
BEYOND_RIM_SHARE = 0.15
# Red and darker than the lit mat is not only a shadow on fabric: a dark red object in the room
# behind the springs (a sofa under dim light) is too, and the band beyond the rim takes it in.
# Its blobs lie mostly beyond the resting outline with a weak, ragged edge (seed 5's unseen jig
# set: 0-29 % of the ellipse on the resting mat, confidence 0.00-0.38). A sole at the rim may lie
# mostly beyond it too (a simulated jumper's, seed 12: down to 15 %), but its edge is clear
# (confidence 0.56-0.87 there; 0.77-0.97 on 27 rendered presses 90-160 mm deep, 170-230 mm out).
# So a blob is no contact only when both say so.
BEYOND_RIM_MAX_SHARE = 0.5  # of the shadow's area on the resting mat
BEYOND_RIM_MIN_CONFIDENCE = 0.42


@dataclass(frozen=True, slots=True)
class MatRegion:
    """Where the mat is: the bounding box ``(x0, y0, x1, y1)`` and the mask inside it
    ``(y1-y0, x1-x0)`` uint8 0/255 of the mat at rest; ``beyond`` (same shape, or None) the
    band outside the resting mat's outline where a deeply pressed mat may show, fabric there
    told per frame by its colour (``FABRIC_RED_OVER_GREEN``)."""

    box: tuple[int, int, int, int]
    mask: np.ndarray
    beyond: np.ndarray | None = None

    @property
    def empty(self) -> bool:
        return self.mask.size == 0


def find_mat_region(frame_bgr: np.ndarray, rim_margin_px: int = 4,
                    within: np.ndarray | None = None) -> MatRegion:
    """The mat from one frame: the paper's trampoline mask (Otsu on V), made convex so that a
    foot shadow at the rim cannot cut a notch into it, shrunk by ``rim_margin_px``, and kept
    ``within`` a ``(H, W)`` uint8 mask if given (the camera's valid field: beyond it there is
    no ray to measure with). An empty region when no red mat is in view."""
    v = bgr_to_yuv(frame_bgr)[:, :, 2].copy()
    # The hull of the contour the mask is filled from: the same as of the filled mask's own.
    mask, outline = trampoline_outline(v)
    if outline is None:
        return MatRegion((0, 0, 0, 0), np.zeros((0, 0), np.uint8))
    hull = cv2.convexHull(outline)
    hull_mask = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(hull_mask, [hull], -1, 255, thickness=cv2.FILLED)
    # The filled hull has one run per row: its morphology by rows (estimator.masks), the same
    # pixels as OpenCV's in ~1/10 of the time (the band's 41 px kernel: ~10 ms per region).
    runs = mask_runs(hull_mask)
    full = ellipse_morphology(hull_mask, rim_margin_px, False, runs) if rim_margin_px > 0 else hull_mask
    if within is not None:
        full = cv2.bitwise_and(full, within)
    x, y, w, h = cv2.boundingRect(full)
    if w == 0 or h == 0:
        return MatRegion((0, 0, 0, 0), np.zeros((0, 0), np.uint8))
    band_px = int(math.ceil(BEYOND_RIM_SHARE * math.sqrt(cv2.countNonZero(full) / math.pi)))
    reach = ellipse_morphology(hull_mask, band_px, True, runs)
    if within is not None:
        reach = cv2.bitwise_and(reach, within)
    # The box grows by multiples of 8 px, so the shadow finder's subsampled grid (every 1st, 2nd,
    # 4th or 8th pixel) samples the same pixels as in the resting mat's own box.
    rx, ry, rw, rh = cv2.boundingRect(reach)
    fh, fw = full.shape
    left = min(8 * math.ceil(max(x - rx, 0) / 8), 8 * (x // 8))
    top = min(8 * math.ceil(max(y - ry, 0) / 8), 8 * (y // 8))
    x0, y0 = x - left, y - top
    x1, y1 = min(max(x + w, rx + rw), fw), min(max(y + h, ry + rh), fh)
    # 2 beyond the hull by more than the rim margin, 1 in the rim margin either side of it
    # (pixels mixing mat, hem and springs: fabric there only next to fabric further out).
    in_margin = ellipse_morphology(hull_mask, max(rim_margin_px, 1), True, runs)[y0:y1, x0:x1]
    beyond = np.where(in_margin > 0, np.uint8(1), np.uint8(2))
    beyond[(reach[y0:y1, x0:x1] == 0) | (full[y0:y1, x0:x1] > 0)] = 0
    return MatRegion((x0, y0, x1, y1), np.ascontiguousarray(full[y0:y1, x0:x1]), beyond)


@dataclass(frozen=True, slots=True)
class Shadow:
    """One contact shadow. ``outline (M, 2)`` float32 sub-pixel points (column, row) in
    full-frame pixels, in order along the outline; ``area_px``; ``core``/``lit`` ratio levels; ``confidence`` in [0, 1]; the image
    ellipse fitted to the outline as ``(cx, cy, major, minor, angle_rad)``."""

    outline: np.ndarray
    area_px: float
    core: float
    lit: float
    confidence: float
    ellipse: tuple[float, float, float, float, float]


def ray_offsets(downscale: int) -> tuple[np.ndarray, int]:
    """Where each ray is sampled, in pixels from a point of the subsampled blob's outline, and
    how many of those samples search the edge. That point is inside the blob and the contact's
    edge lies 0 to ``downscale * sqrt(2)`` px beyond it, so the edge is searched from 3 px
    inside to 1 px past that; the lit mat is read 3, 5 and 7 px further out (beyond the
    penumbra, still close). For ``downscale`` 4: -3..+7, then +10, +12, +14."""
    edge = np.arange(-3, math.ceil(downscale * math.sqrt(2)) + 2, dtype=np.float32)
    return np.concatenate([edge, edge[-1] + np.array([3, 5, 7], np.float32)]), edge.size


_MIN_LIT_SAMPLES = 8


def contact_level_table(min_lit_level: float, contact_ratio: float) -> np.ndarray:
    """``(1, 256)`` uint8: the candidate threshold of each lit level, 0 where the mat is not
    lit (at or below ``min_lit_level``), else ``contact_ratio`` times the level, rounded: OpenCV's
    ``threshold(TOZERO)`` then ``convertScaleAbs`` of every value, one table lookup per frame
    instead of the two calls."""
    levels = np.arange(256, dtype=np.uint8).reshape(1, 256)
    _, lit = cv2.threshold(levels, min_lit_level, 0, cv2.THRESH_TOZERO)
    return cv2.convertScaleAbs(lit, alpha=contact_ratio)


@dataclass(frozen=True, slots=True)
class Blobs:
    """Contact blobs found on the subsampled grid: their outer ``contours`` (grid points),
    ``centres (B, 2)`` in frame pixels and core levels, largest first."""

    contours: list[np.ndarray]
    centres: np.ndarray
    cores: list[float]


class ShadowFinder:
    """Finds contact shadows in frames, reusing its buffers (one instance per stream).

    Detection runs on a subsampled grid of the mat's red channel (every ``downscale``-th pixel):
    lit envelope, candidate mask, blobs, each blob's core level (a hovering shadow is refused
    here, before any full-resolution work) and its coarse outline. The full-resolution frame is
    then only sampled along rays through those outlines, every blob of the frame in the same
    few calls, so the per-frame cost hardly depends on the frame or the blob size.
    """

    def __init__(self, region: MatRegion, params: ShadowParams | None = None) -> None:
        if region.empty:
            raise ValueError("ShadowFinder: empty mat region")
        self.region = region
        self.params = params or ShadowParams()
        p = self.params
        d = p.downscale
        mask = region.mask
        self._rest_small = np.ascontiguousarray(mask[::d, ::d])
        self._small_mask = self._rest_small.copy()
        sh, sw = self._small_mask.shape
        self._outside_small = cv2.bitwise_not(self._small_mask)
        beyond = region.beyond
        # The resting mat 255, the band beyond it 1 (find_mat_region's two are disjoint), else 0.
        self._mat_code = (None if beyond is None else
                          np.where(mask > 0, np.uint8(255), (beyond > 0).view(np.uint8)))
        self._beyond_small = (np.ascontiguousarray(beyond[::d, ::d])
                              if beyond is not None and cv2.countNonZero(beyond) else None)
        self._grown = False  # this frame's mat reaches beyond the resting outline
        self.rim_shadow = False
        # The resting mat's outermost two grid steps: fabric beyond the outline shows only where
        # a deep press is, and its shadow reaches there first (the frame's check is this band).
        self._rim_small = None
        if self._beyond_small is not None:
            edge = cv2.dilate((self._beyond_small > 0).view(np.uint8), np.ones((3, 3), np.uint8), iterations=2)
            self._rim_small = np.where(edge > 0, self._rest_small, np.uint8(0))
            self._band = np.flatnonzero(self._beyond_small).astype(np.int64)
        m = 2 * (2 * max(p.rim_margin_px, 1) // d + 1) + 1
        # The rim margin's dilation, as offsets from its centre (follow_fabric).
        kernel_dy, kernel_dx = np.nonzero(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (m, m)))
        self._kernel_dy, self._kernel_dx = kernel_dy.astype(np.int64) - m // 2, kernel_dx.astype(np.int64) - m // 2
        self._small = np.zeros((sh, sw), np.uint8)
        self._tmp = np.zeros_like(self._small)
        self._env_small = np.zeros_like(self._small)
        self._env_f32 = np.zeros((sh, sw), np.float32)
        self._ratio_small = np.zeros((sh, sw), np.float32)
        self._thr_small = np.zeros_like(self._small)
        self._thr_lut = contact_level_table(p.min_lit_level, p.contact_ratio)
        self._lit_floor = np.float32(p.min_lit_level * 0.5)
        self._cand_small = np.zeros_like(self._small)
        self._labels = np.zeros((sh, sw), np.int32)
        gy, gx = np.mgrid[0:sh, 0:sw]  # each grid point's column and row, flat (centroids)
        self._grid_x, self._grid_y = gx.ravel().astype(np.float64), gy.ravel().astype(np.float64)
        k = max(3, int(round(p.envelope_kernel_px / d)) | 1)
        self._kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
        self._origin = np.array(region.box[:2], np.float32)
        self._offsets, self._edge = ray_offsets(d)

    def find(self, frame_bgr: np.ndarray) -> list[Shadow]:
        """Contact shadows of ``frame_bgr (H, W, 3)`` uint8, largest first (maybe none)."""
        blobs = self.blobs(frame_bgr)
        return self.edges(frame_bgr, blobs) if blobs is not None else []

    def blobs(self, frame_bgr: np.ndarray) -> Blobs | None:
        """The subsampled grid's part of :meth:`find`: the contact blobs of a frame (hovering
        shadows refused), or None when there are none."""
        p = self.params
        d = p.downscale
        x0, y0, x1, y1 = self.region.box
        np.copyto(self._small, frame_bgr[y0:y1:d, x0:x1:d, 2])
        if self._grown:
            np.copyto(self._small_mask, self._rest_small)
            cv2.bitwise_not(self._small_mask, dst=self._outside_small)
            self._grown = False
        self._candidates()
        self.rim_shadow = False  # a candidate reaches the resting rim this frame
        if self._rim_small is not None:
            # Any candidate in the band: the largest one there, one call.
            self.rim_shadow = cv2.norm(self._cand_small, cv2.NORM_INF, mask=self._rim_small) > 0
        if self.rim_shadow and self._follow_fabric(frame_bgr):
            self._candidates()
        min_small = p.min_area_px / (d * d)
        if cv2.countNonZero(self._cand_small) < min_small:
            return None
        # The labels alone, their areas counted over the labelled points only, and the chosen
        # blobs' centroids from their own points: OpenCV's stats cost ~4x the labelling on this
        # small grid, a bincount over the whole grid ~2x (the same integer sums, the same double
        # divisions).
        n, labels = cv2.connectedComponents(self._cand_small, labels=self._labels, connectivity=8)
        flat = labels.ravel()
        areas = np.bincount(flat[flat > 0], minlength=n).tolist()  # plain ints: no numpy scalar per blob
        blobs = [i for i in range(1, n) if areas[i] >= min_small]
        if not blobs:
            return None
        blobs.sort(key=lambda i: -areas[i])
        # The lit level, kept away from ~0 on the unlit rim (no division blow-up there).
        np.maximum(self._env_small, self._lit_floor, out=self._env_f32)
        cv2.divide(self._small, self._env_f32, dst=self._ratio_small, dtype=cv2.CV_32F)
        # Hovering shadows are refused on the subsampled grid, before any full-resolution work;
        # a frame has a few contacts, so a few more candidates than that are looked at.
        chosen, cores, points = [], [], []
        for i in blobs:
            blob = flat == i
            core = self._core(blob)
            if core <= p.max_core_ratio:
                chosen.append(i)
                cores.append(core)
                points.append(blob)
                if len(chosen) == 2 * p.max_contacts:
                    break
        if not chosen:
            return None
        # Outer boundaries only, but of every blob: also of one lying in another's hole (which
        # RETR_EXTERNAL would leave out). Each blob has exactly one (both are 8-connected).
        contours, tree = cv2.findContours(self._cand_small, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
        outline_of = {}
        for c, (_, _, _, parent) in zip(contours, tree[0].tolist()):
            if parent < 0:
                cx, cy = c[0, 0].tolist()
                outline_of[int(labels[cy, cx])] = c
        # In Python floats: the same doubles as numpy's, without its per-call cost on 1-8 rows
        # (sums of whole numbers: exact in any order).
        bx, by = self.region.box[:2]
        add = np.add.reduce  # (ndarray.sum without its Python wrapper: the same reduction)
        centres = np.array([(float(add(self._grid_x[blob])) / areas[i] * d + bx,
                             float(add(self._grid_y[blob])) / areas[i] * d + by)
                            for i, blob in zip(chosen, points, strict=True)], np.float32)
        return Blobs([outline_of[i] for i in chosen], centres, cores)

    def _candidates(self) -> None:
        """Lit envelope and candidate contact pixels of the subsampled grid inside this frame's
        mat (``_small_mask``)."""
        # A closing restricted to the mat: the dark outside must not enter the max, nor the
        # bright fill the min (else the lit level near the rim is wrong).
        cv2.bitwise_and(self._small, self._small_mask, dst=self._tmp)
        cv2.dilate(self._tmp, self._kernel, dst=self._tmp)
        cv2.max(self._tmp, self._outside_small, dst=self._tmp)
        cv2.erode(self._tmp, self._kernel, dst=self._env_small)
        cv2.LUT(self._env_small, self._thr_lut, dst=self._thr_small)
        cv2.compare(self._small, self._thr_small, cv2.CMP_LT, dst=self._cand_small)
        cv2.bitwise_and(self._cand_small, self._small_mask, dst=self._cand_small)

    def _follow_fabric(self, frame_bgr: np.ndarray) -> bool:
        """Grow this frame's mat (subsampled grid) beyond the resting outline where a deep press
        pulls fabric into view: lit fabric beyond the rim's margin, and a contact's shadow (dark
        fabric) that continues from a candidate on the resting mat. True when it grew.

        Told by colour (red over green), and a shadow only where it continues one on the mat:
        the margin's own pixels (lit mat mixed with the dark hem) are red and darker too."""
        x0, y0 = self.region.box[:2]
        grown = follow_fabric(frame_bgr, x0, y0, self.params.downscale, self._small, self._thr_small,
                              self._cand_small, self._beyond_small, self._band, self._rest_small, self._kernel_dy,
                              self._kernel_dx, self._small_mask, self._outside_small)
        self._grown = grown
        return grown

    def edges(self, frame_bgr: np.ndarray, blobs: Blobs) -> list[Shadow]:
        """The full-resolution part of :meth:`find`: the shadows of ``blobs``, largest first."""
        shadows = self._measure(frame_bgr, blobs.contours, blobs.centres, blobs.cores)
        if self._grown:
            shadows = [s for s in shadows
                       if s.confidence >= BEYOND_RIM_MIN_CONFIDENCE or self._rest_share(s.outline) >= BEYOND_RIM_MAX_SHARE]
        shadows.sort(key=lambda s: -s.area_px)
        return shadows[: self.params.max_contacts]

    def _rest_share(self, outline: np.ndarray) -> float:
        """The share of the area inside ``outline`` (frame pixels) that lies on the resting mat."""
        x0, y0 = self.region.box[:2]
        pts = np.round(outline - np.float32((x0, y0))).astype(np.int32)
        bx, by, bw, bh = cv2.boundingRect(pts)
        inside = np.zeros((bh, bw), np.uint8)
        cv2.fillPoly(inside, [pts - np.int32((bx, by))], 255)
        total = cv2.countNonZero(inside)
        mh, mw = self.region.mask.shape
        cx0, cy0, cx1, cy1 = max(bx, 0), max(by, 0), min(bx + bw, mw), min(by + bh, mh)
        if total == 0 or cx1 <= cx0 or cy1 <= cy0:
            return 0.0
        on = cv2.bitwise_and(inside[cy0 - by : cy1 - by, cx0 - bx : cx1 - bx], self.region.mask[cy0:cy1, cx0:cx1])
        return cv2.countNonZero(on) / total

    def _core(self, blob: np.ndarray) -> float:
        """A blob's core level: the mean ratio of its darkest tenth, on the subsampled grid
        (``blob``: which grid points, flat, are the blob's)."""
        inside = self._ratio_small.ravel()[blob]
        k = max(inside.size // 10, 1)
        inside.partition(k - 1)  # in place: the mask's gather is a copy already
        return float(np.add.reduce(inside[:k])) / k

    def _measure(self, frame_bgr: np.ndarray, contours: list[np.ndarray], centres: np.ndarray,
                 cores: list[float]) -> list[Shadow]:
        """The full-resolution look at blobs of the subsampled grid (their outer ``contours``,
        ``centres (B, 2)`` in frame pixels and ``cores`` levels): the frame sampled along rays
        from each blob's centre through its densified outline, the lit level beyond the edge,
        the sub-pixel edge at the level halfway between core and lit (:func:`trace_rays`, every
        blob's rays in one call)."""
        p = self.params
        points = np.concatenate(contours) if len(contours) > 1 else contours[0]
        lengths = np.array([c.shape[0] for c in contours], np.int64)
        mat = self._mat_code if self._grown else self.region.mask
        outline, ok, sizes, n_lit, lits = trace_rays(
            frame_bgr, self._env_f32, mat, self._grown, points.reshape(-1, 2), lengths, centres,
            np.array(cores, np.float64), self._origin, p.downscale, self._offsets, self._edge,
            p.contact_ratio)
        sizes, n_lit, lits = sizes.tolist(), n_lit.tolist(), lits.tolist()
        starts = [0, *accumulate(sizes[:-1])]
        shadows = []
        for a, size, core, lit, n in zip(starts, sizes, cores, lits, n_lit, strict=True):
            if n < _MIN_LIT_SAMPLES or lit - core < 0.2:
                continue
            sel = ok[a : a + size]
            found = int(np.count_nonzero(sel))
            if found < 8:
                continue
            shadow = _shadow(outline[a : a + size][sel], core, lit, found / size, p.min_area_px)
            if shadow is not None:
                shadows.append(shadow)
        return shadows


def _shadow(outline: np.ndarray, core: float, lit: float, valid_fraction: float,
            min_area_px: float) -> Shadow | None:
    """A shadow from its sub-pixel outline ``(M, 2)`` (frame pixels, in order), or None when it
    is smaller than ``min_area_px``."""
    area = abs(cv2.contourArea(outline))
    if area < min_area_px:
        return None
    (ecx, ecy), (ea, eb), edeg = cv2.fitEllipseDirect(outline)
    ang = math.radians(edeg)
    if eb > ea:
        ea, eb, ang = eb, ea, ang + math.pi / 2
    # Confidence: edge contrast, how much of the outline was found, and how well the blob fills
    # its ellipse (a disk or a sole nearly does; a ragged lighting artefact does not).
    fill = area / max(math.pi / 4 * ea * eb, 1e-9)
    shape = max(0.0, 1.0 - 2.0 * abs(1.0 - fill))
    contrast = min(1.0, (lit - core) / 0.5)
    confidence = min(max(contrast * valid_fraction * shape, 0.0), 1.0)
    return Shadow(outline, float(area), core, lit, float(confidence),
                  (float(ecx), float(ecy), float(ea), float(eb), float(ang)))
