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

from dataclasses import dataclass

import cv2
import numpy as np

from estimator.ellipse import fit_ellipse
from estimator.masks import bgr_to_yuv, trampoline_mask


@dataclass(frozen=True, slots=True)
class ShadowParams:
    """Tunables of the shadow finder (all have a physical reading, see the module docstring)."""

    contact_ratio: float = 0.55      # candidate pixel: red < ratio * lit level
    max_core_ratio: float = 0.40     # a contact's core is at least this dark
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


class ShadowFinder:
    """Finds contact shadows in frames, reusing its buffers (one instance per stream)."""

    def __init__(self, region: MatRegion, params: ShadowParams | None = None) -> None:
        if region.empty:
            raise ValueError("ShadowFinder: empty mat region")
        self.region = region
        self.params = params or ShadowParams()
        p = self.params
        h, w = region.mask.shape
        self._red = np.zeros((h, w), np.uint8)
        self._sw, self._sh = max(w // p.downscale, 1), max(h // p.downscale, 1)
        small_mask = cv2.resize(region.mask, (self._sw, self._sh), interpolation=cv2.INTER_NEAREST)
        self._inside_small = small_mask
        self._outside_small = cv2.bitwise_not(small_mask)
        self._small = np.zeros((self._sh, self._sw), np.uint8)
        self._tmp = np.zeros_like(self._small)
        self._env_small = np.zeros_like(self._small)
        self._thr_small = np.zeros_like(self._small)
        k = max(3, int(round(p.envelope_kernel_px / p.downscale)) | 1)
        self._kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
        self._thr = np.zeros((h, w), np.uint8)
        self._env = np.zeros((h, w), np.uint8)
        self._cand = np.zeros((h, w), np.uint8)
        self._ring_k1 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9))
        self._ring_k2 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (19, 19))

    def find(self, frame_bgr: np.ndarray) -> list[Shadow]:
        """Contact shadows of ``frame_bgr (H, W, 3)`` uint8, largest first (maybe none)."""
        p = self.params
        x0, y0, x1, y1 = self.region.box
        roi = frame_bgr[y0:y1, x0:x1]
        cv2.extractChannel(roi, 2, dst=self._red)
        cv2.resize(self._red, (self._sw, self._sh), dst=self._small, interpolation=cv2.INTER_AREA)
        # A closing restricted to the mat: the dark outside must not enter the max, nor the
        # bright fill the min (else the lit level near the rim is wrong).
        cv2.bitwise_and(self._small, self._inside_small, dst=self._small)
        cv2.dilate(self._small, self._kernel, dst=self._tmp)
        cv2.max(self._tmp, self._outside_small, dst=self._tmp)
        cv2.erode(self._tmp, self._kernel, dst=self._env_small)
        cv2.threshold(self._env_small, p.min_lit_level, 0, cv2.THRESH_TOZERO, dst=self._thr_small)
        cv2.convertScaleAbs(self._thr_small, dst=self._thr_small, alpha=p.contact_ratio)
        cv2.resize(self._thr_small, (self._red.shape[1], self._red.shape[0]), dst=self._thr,
                   interpolation=cv2.INTER_LINEAR)
        cv2.compare(self._red, self._thr, cv2.CMP_LT, dst=self._cand)
        cv2.bitwise_and(self._cand, self.region.mask, dst=self._cand)
        if cv2.countNonZero(self._cand) < p.min_area_px:
            return []
        contours, _ = cv2.findContours(self._cand, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        blobs = [(cv2.contourArea(c), c) for c in contours if len(c) >= 8]
        blobs = [b for b in blobs if b[0] >= p.min_area_px]
        if not blobs:
            return []
        blobs.sort(key=lambda b: -b[0])
        cv2.resize(self._env_small, (self._red.shape[1], self._red.shape[0]), dst=self._env,
                   interpolation=cv2.INTER_LINEAR)
        shadows = []
        for area, contour in blobs[: p.max_contacts]:
            shadow = self._outline(contour, area)
            if shadow is not None:
                shadows.append(shadow)
        return shadows

    def _levels(self, contour: np.ndarray) -> tuple[float, float] | None:
        """(core, lit) ratio levels of one blob: its darkest decile and the lit ring around it."""
        h, w = self._red.shape
        bx, by, bw, bh = cv2.boundingRect(contour)
        m = 12
        xa, ya, xb, yb = max(bx - m, 0), max(by - m, 0), min(bx + bw + m, w), min(by + bh + m, h)
        blob = np.zeros((yb - ya, xb - xa), np.uint8)
        cv2.drawContours(blob, [contour], -1, 255, thickness=cv2.FILLED, offset=(-xa, -ya))
        red = self._red[ya:yb, xa:xb]
        env = self._env[ya:yb, xa:xb]
        inside = blob > 0
        ring = (cv2.dilate(blob, self._ring_k2) > 0) & ~(cv2.dilate(blob, self._ring_k1) > 0)
        ring &= self.region.mask[ya:yb, xa:xb] > 0
        ring &= self._cand[ya:yb, xa:xb] == 0
        env_in = env[inside].astype(np.float32)
        if env_in.size == 0 or np.count_nonzero(ring) < 8 or env_in.min() <= 0:
            return None
        ratio_in = red[inside].astype(np.float32) / env_in
        env_ring = np.maximum(env[ring].astype(np.float32), 1.0)
        ratio_ring = red[ring].astype(np.float32) / env_ring
        k = max(ratio_in.size // 10, 1)
        core = float(np.partition(ratio_in, k - 1)[:k].mean())
        lit = float(np.median(ratio_ring))
        return core, lit

    def _outline(self, contour: np.ndarray, area: float) -> Shadow | None:
        p = self.params
        levels = self._levels(contour)
        if levels is None:
            return None
        core, lit = levels
        if core > p.max_core_ratio or lit - core < 0.2:
            return None
        level = 0.5 * (core + lit)
        pts = contour.reshape(-1, 2).astype(np.float64)
        centre = pts.mean(axis=0)
        d = pts - centre
        norm = np.hypot(d[:, 0], d[:, 1])
        keep = norm > 1.0
        pts, d, norm = pts[keep], d[keep], norm[keep]
        if pts.shape[0] < 8:
            return None
        n = d / norm[:, None]
        sx = pts[:, 0:1] + n[:, 0:1] * _OFFSETS
        sy = pts[:, 1:2] + n[:, 1:2] * _OFFSETS
        h, w = self._red.shape
        inside_img = (sx >= 0) & (sx <= w - 1) & (sy >= 0) & (sy <= h - 1)
        sxc = np.clip(sx, 0, w - 1.001)
        syc = np.clip(sy, 0, h - 1.001)
        red = _bilinear(self._red, sxc, syc)
        env = np.maximum(_bilinear(self._env, sxc, syc), 1.0)
        s = red / env
        below = s < level
        cross = below[:, :-1] & ~below[:, 1:]
        # The crossing nearest the contour point (offset index 3), scanning outward from inside.
        has = cross.any(axis=1)
        first = np.argmax(cross, axis=1)
        rows = np.arange(s.shape[0])
        ok = has & below[:, 0] & inside_img.all(axis=1)
        s0, s1 = s[rows, first], s[rows, first + 1]
        frac = np.clip((level - s0) / np.where(s1 - s0 > 1e-9, s1 - s0, 1e-9), 0.0, 1.0)
        t = _OFFSETS[first] + frac
        out = np.stack([pts[:, 0] + n[:, 0] * t, pts[:, 1] + n[:, 1] * t], axis=1)
        # Points whose edge lies on the mat's rim are the mask's edge, not the shadow's.
        ix = np.clip(np.rint(out[:, 0]).astype(int), 0, w - 1)
        iy = np.clip(np.rint(out[:, 1]).astype(int), 0, h - 1)
        ok &= self.region.mask[iy, ix] > 0
        valid_fraction = float(ok.mean())
        out = out[ok]
        if out.shape[0] < 8:
            return None
        fit = fit_ellipse(out)
        if not fit.ok[0]:
            return None
        x0, y0 = self.region.box[0], self.region.box[1]
        out[:, 0] += x0
        out[:, 1] += y0
        cx, cy = fit.centre[0] + (x0, y0)
        rms = float(fit.rms[0])
        contrast = min(1.0, (lit - core) / 0.5)
        confidence = contrast * valid_fraction * float(np.exp(-rms / 1.5))
        return Shadow(out, float(area), core, lit, float(np.clip(confidence, 0.0, 1.0)),
                      (float(cx), float(cy), float(fit.major[0]), float(fit.minor[0]),
                       float(fit.angle_rad[0])))


def _bilinear(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``img (H, W)`` at float coordinates (inside the image)."""
    x0 = x.astype(np.intp)
    y0 = y.astype(np.intp)
    fx = x - x0
    fy = y - y0
    a = img[y0, x0].astype(np.float64)
    b = img[y0, x0 + 1].astype(np.float64)
    c = img[y0 + 1, x0].astype(np.float64)
    d = img[y0 + 1, x0 + 1].astype(np.float64)
    top = a + (b - a) * fx
    bottom = c + (d - c) * fx
    return top + (bottom - top) * fy
