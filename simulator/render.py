"""The under-mat view: inverse mapping per pixel through the fisheye lens onto the deflected mat.

Per scene (once): ray tables, the static background (room, floor, frame, bungees, lens housing,
supersampled), the fabric texture, vignetting and a bank of noisy backgrounds. Per frame: only the
mat's region of interest, in float32: ray/membrane intersection by Newton's method on a
precomputed deflection grid, occlusion maps of the soles (sharp contacts, blurred hovering feet and
body), fabric texture, lens blur, shot + read noise from a bank of unit normals at random offsets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from simulator.lens import FisheyeCamera
from simulator.membrane import Load, Membrane, Sole, sole_outline
from simulator.room import fabric_texture, room_radiance, trampoline_structure
from simulator.scene import SceneParams

FINE_MM = 1.0  # occlusion / texture map resolution (the camera resolves ~2 mm at the mat centre)
COARSE_MM = 5.0  # deflection grid and soft-shadow map resolution
_SHIFT = 4  # fixed-point bits for sub-pixel polygon filling


@dataclass(frozen=True)
class Hover:
    """A sole above the mat: ``height_mm`` above the surface it would land on."""

    x_mm: float
    y_mm: float
    height_mm: float
    sole: Sole


@dataclass(frozen=True)
class BodyShadow:
    """The broad soft shadow of whatever stands above the mat (a body, a robot arm): a Gaussian
    of ``sigma_mm`` centred at (x, y), elongated ``elongation`` times along ``heading_rad``."""

    x_mm: float
    y_mm: float
    strength: float
    sigma_mm: float
    elongation: float = 1.0
    heading_rad: float = 0.0


@dataclass(frozen=True)
class View:
    """What is above the mat in one frame."""

    loads: tuple[Load, ...] = ()
    hovers: tuple[Hover, ...] = ()
    bodies: tuple[BodyShadow, ...] = ()


class Sensor:
    """Per-frame sensor state: the auto-exposure gain wanders (AR(1)); noise offsets are drawn."""

    def __init__(self, scene: SceneParams, rng: np.random.Generator):
        self.params = scene.sensor
        self.rng = rng
        self._g = 0.0

    def next_gain(self) -> float:
        p = self.params
        innov = math.sqrt(max(1 - p.exposure_correlation**2, 0.0)) * p.exposure_jitter
        self._g = p.exposure_correlation * self._g + innov * float(self.rng.standard_normal())
        return 1.0 + self._g


def _vignette(theta: np.ndarray, strength: float) -> np.ndarray:
    return (1.0 - strength * np.clip(theta / (math.pi / 2), 0, 1.3) ** 2.2).astype(np.float32)


class Renderer:
    """Renders frames (480, 640, 3) uint8 BGR of one scene. Build once (about a second); call
    `render` per frame. Not thread-safe (reuses buffers)."""

    def __init__(self, scene: SceneParams):
        self.scene = scene
        lens, tp = scene.lens, scene.trampoline
        self.camera = FisheyeCamera.from_params(lens, scene.mount)
        self.membrane = Membrane(tp)
        self.D = float(tp.mat_distance_mm)
        self.R = float(tp.mat_radius_mm)
        h, w = lens.height, lens.width
        rays, theta = self.camera.rays_nominal(self.camera.pixel_grid(1).reshape(-1, 2))
        rays = rays.reshape(h, w, 3)
        theta = theta.reshape(h, w)
        self.theta = theta
        self.vignette = _vignette(theta, scene.sensor.vignetting)
        self.background = self._background()  # float32 (h, w, 3), vignetted, blurred
        # Region of interest: rays that meet the resting plane within the mat plus a margin.
        dh = rays[..., 2]
        tx = np.where(dh > 1e-3, rays[..., 0] / np.maximum(dh, 1e-3), 1e6)
        ty = np.where(dh > 1e-3, rays[..., 1] / np.maximum(dh, 1e-3), 1e6)
        roi = (np.hypot(tx, ty) * self.D < self.R + 40.0) & (theta < math.radians(89.0))
        rows, cols = np.nonzero(roi)
        self.box = (int(rows.min()) - 3, int(rows.max()) + 4, int(cols.min()) - 3, int(cols.max()) + 4)
        r0, r1, c0, c1 = self.box
        self.tx = np.ascontiguousarray(tx[r0:r1, c0:c1], dtype=np.float32)
        self.ty = np.ascontiguousarray(ty[r0:r1, c0:c1], dtype=np.float32)
        self.box_vignette = self.vignette[r0:r1, c0:c1, None].copy()
        self.box_background = self._background_unblurred[r0:r1, c0:c1].copy()
        # Mat-coordinate maps.
        self.half = self.R + 30.0
        self.fine_n = int(round(2 * self.half / FINE_MM))
        self.coarse_n = int(round(2 * self.half / COARSE_MM))
        self.texture = fabric_texture(scene, FINE_MM, self.half)
        gc = -self.half + (np.arange(self.coarse_n) + 0.5) * COARSE_MM
        self.grid_x, self.grid_y = (a.astype(np.float32) for a in np.meshgrid(gc, gc))
        self.fine_light = np.ones((self.fine_n, self.fine_n), np.float32)
        self._dirty: list[tuple[int, int, int, int]] = []
        self.rest_xy = (self.tx * self.D, self.ty * self.D)
        # Sensor noise: a bank of unit normals larger than the box, and noisy full backgrounds.
        rng = np.random.default_rng(40_000 + scene.scene_seed)
        bh, bw = self.tx.shape
        self.noise_bank = [rng.standard_normal((bh + 64, bw + 64, 3)).astype(np.float32) for _ in range(max(1, scene.sensor.noise_bank_frames))]
        self.noisy_backgrounds = []
        for _ in range(max(1, scene.sensor.noise_bank_frames)):
            n = rng.standard_normal(self.background.shape).astype(np.float32)
            img = self.background + n * self._noise_sigma(self.background)
            self.noisy_backgrounds.append(np.clip(img + 0.5, 0, 255).astype(np.uint8))

    # -- per scene -------------------------------------------------------------------------
    def _noise_sigma(self, img: np.ndarray) -> np.ndarray:
        s = self.scene.sensor
        return np.sqrt(np.float32(s.read_noise_dn**2) + np.float32(s.shot_noise_gain) * np.maximum(img, 0))

    def _background(self) -> np.ndarray:
        """Static radiance of everything except the mat fabric, supersampled 2x per axis."""
        scene, lens, tp = self.scene, self.scene.lens, self.scene.trampoline
        ss = 2
        rays, theta = self.camera.rays_nominal(self.camera.pixel_grid(ss).reshape(-1, 2))
        col = room_radiance(rays, scene)
        covered, scol = trampoline_structure(rays, tp)
        col[covered] = scol[covered]
        dh = rays[:, 2]
        r_rest = np.hypot(rays[:, 0], rays[:, 1]) / np.maximum(dh, 1e-6) * tp.mat_distance_mm
        mat = (dh > 0) & (r_rest <= tp.mat_radius_mm)
        col[mat] = (11.0, 11.0, 16.0)  # the hem's colour, so the rim antialiases right
        # The lens barrel and the fixture plate beyond ~104 degrees; nothing beyond the image circle.
        housing = theta > math.radians(104.0)
        col[housing] = (np.array([13.0, 13.0, 15.0]) * (1 + 0.5 * np.cos(np.arctan2(rays[:, 1], rays[:, 0])))[:, None])[housing]
        edge = np.clip((math.radians(lens.max_theta_deg) - theta) / math.radians(0.8), 0, 1)
        col *= edge[:, None]
        col = col.reshape(lens.height * ss, lens.width * ss, 3).astype(np.float32)
        col = cv2.resize(col, (lens.width, lens.height), interpolation=cv2.INTER_AREA)
        col *= self.vignette[..., None]
        self._background_unblurred = col.copy()
        return cv2.GaussianBlur(col, (0, 0), scene.sensor.blur_sigma_px)

    # -- per frame -------------------------------------------------------------------------
    def mat_points(self, loads: Sequence[Load]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where each box pixel's ray meets the deflected mat: (x, y) mm and depth (box shape)."""
        if not loads:
            return self.rest_xy[0], self.rest_xy[1], np.zeros_like(self.tx)
        w = self.membrane.deflection(self.grid_x, self.grid_y, loads)
        gy, gx = np.gradient(w, COARSE_MM)
        field = cv2.merge([w, gx.astype(np.float32), gy.astype(np.float32)])
        h = np.full_like(self.tx, self.D)
        scale = np.float32(1.0 / COARSE_MM)
        off = np.float32(self.half / COARSE_MM - 0.5)
        for _ in range(3):
            x = self.tx * h
            y = self.ty * h
            s = cv2.remap(field, x * scale + off, y * scale + off, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            f = h - self.D + s[..., 0]
            df = 1.0 + self.tx * s[..., 1] + self.ty * s[..., 2]
            h = h - f / np.maximum(df, np.float32(0.25))
        h = np.clip(h, np.float32(self.D - self.scene.trampoline.max_depth_mm), np.float32(self.D))
        return self.tx * h, self.ty * h, self.D - h

    def _draw(self, canvas: np.ndarray, res_mm: float, outline: np.ndarray, sigma_mm: float, strength: float) -> tuple[int, int, int, int] | None:
        """Multiply ``canvas`` by (1 - strength * blurred filled outline) in a local crop."""
        n = canvas.shape[0]
        pad = 3.0 * sigma_mm + 2 * res_mm
        px = (outline + self.half) / res_mm - 0.5
        x0 = max(int(math.floor(px[:, 0].min() - pad / res_mm)), 0)
        y0 = max(int(math.floor(px[:, 1].min() - pad / res_mm)), 0)
        x1 = min(int(math.ceil(px[:, 0].max() + pad / res_mm)) + 1, n)
        y1 = min(int(math.ceil(px[:, 1].max() + pad / res_mm)) + 1, n)
        if x1 <= x0 or y1 <= y0:
            return None
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        pts = np.round((px - [x0, y0]) * (1 << _SHIFT)).astype(np.int32)
        cv2.fillPoly(mask, [pts], 255, lineType=cv2.LINE_AA, shift=_SHIFT)
        m = mask.astype(np.float32) * np.float32(strength / 255.0)
        sig = sigma_mm / res_mm
        if sig > 0.3:
            m = cv2.GaussianBlur(m, (0, 0), sig)
        crop = canvas[y0:y1, x0:x1]
        crop *= 1.0 - m
        return (y0, y1, x0, x1)

    def render(self, view: View, gain: float, rng: np.random.Generator) -> np.ndarray:
        """One frame (480, 640, 3) uint8 BGR of ``view`` at exposure ``gain``, noise from ``rng``."""
        light = self.scene.light
        for y0, y1, x0, x1 in self._dirty:
            self.fine_light[y0:y1, x0:x1] = 1.0
        self._dirty = []
        loads = tuple(view.loads)
        x, y, _depth = self.mat_points(loads)
        for ld in loads:
            box = self._draw(self.fine_light, FINE_MM, sole_outline(ld.sole, ld.x_mm, ld.y_mm), 0.5 * light.penumbra_mm, 1.0 - light.contact_transmission)
            if box:
                self._dirty.append(box)
        coarse = np.ones((self.coarse_n, self.coarse_n), np.float32)
        ga = math.radians(light.gradient_azimuth_deg)
        for hv in view.hovers:
            h = max(hv.height_mm, 0.0)
            strength = light.hover_strength * math.exp(-h / light.hover_fade_mm)
            if strength < 0.01:
                continue
            # Light comes mostly from the bright side: a raised foot's shadow slides away from it.
            sx, sy = hv.x_mm - 0.25 * h * math.cos(ga), hv.y_mm - 0.25 * h * math.sin(ga)
            grow = 1.0 + h / 900.0
            outline = (sole_outline(hv.sole, 0.0, 0.0) * grow) + (sx, sy)
            self._draw(coarse, COARSE_MM, outline, 2.0 + light.hover_blur_per_mm * h, strength)
        for b in view.bodies:
            c, s = math.cos(b.heading_rad), math.sin(b.heading_rad)
            du = (self.grid_x - b.x_mm) * c + (self.grid_y - b.y_mm) * s
            dv = (self.grid_y - b.y_mm) * c - (self.grid_x - b.x_mm) * s
            q = (du / (b.sigma_mm * b.elongation)) ** 2 + (dv / b.sigma_mm) ** 2
            coarse *= 1.0 - np.float32(b.strength) * np.exp(np.float32(-0.5) * q)
        fs = np.float32(1.0 / FINE_MM)
        fo = np.float32(self.half / FINE_MM - 0.5)
        mxf, myf = x * fs + fo, y * fs + fo
        tex = cv2.remap(self.texture, mxf, myf, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        lf = cv2.remap(self.fine_light, mxf, myf, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=1.0)
        cs = np.float32(1.0 / COARSE_MM)
        co = np.float32(self.half / COARSE_MM - 0.5)
        lc = cv2.remap(coarse, x * cs + co, y * cs + co, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=1.0)
        lt = lf * lc
        val = tex * lt[..., None] + np.asarray(light.under_bgr, np.float32)
        on_mat = (x * x + y * y) <= np.float32(self.R * self.R)
        val = np.where(on_mat[..., None], val * self.box_vignette, self.box_background)
        val = cv2.GaussianBlur(val, (0, 0), self.scene.sensor.blur_sigma_px)
        # Sensor: gain, then shot + read noise (std from the signal) from the unit-normal bank.
        val *= np.float32(gain)
        bank = self.noise_bank[int(rng.integers(len(self.noise_bank)))]
        oy, ox = (int(v) for v in rng.integers(0, 64, size=2))
        bh, bw = self.tx.shape
        val += bank[oy : oy + bh, ox : ox + bw] * self._noise_sigma(val)
        frame = cv2.convertScaleAbs(self.noisy_backgrounds[int(rng.integers(len(self.noisy_backgrounds)))], alpha=gain)
        r0, r1, c0, c1 = self.box
        frame[r0:r1, c0:c1] = cv2.convertScaleAbs(val)
        return frame


    def fork(self) -> "Renderer":
        """A renderer sharing this one's read-only tables, with its own per-frame buffers."""
        other = object.__new__(Renderer)
        other.__dict__.update(self.__dict__)
        other.fine_light = np.ones_like(self.fine_light)
        other._dirty = []
        return other


@lru_cache(maxsize=4)
def _shared(scene: SceneParams) -> Renderer:
    return Renderer(scene)


def renderer_for(scene: SceneParams) -> Renderer:
    """A renderer of ``scene``; the static tables are built once per scene and shared (building
    them takes about a second), the per-frame buffers are the caller's own."""
    return _shared(scene).fork()
