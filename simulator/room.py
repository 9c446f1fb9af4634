"""The static world around the mat: room, floor, frame, legs, bungees, lens housing, and the
fabric's own texture and light field. Everything here is computed once per scene.

Radiance values are display-referred 8-bit BGR levels before vignetting and sensor noise.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from simulator.scene import LightParams, SceneParams, TrampolineParams

# Room furniture as (azimuth from, azimuth to, elevation from, elevation to) in degrees and a BGR
# colour under daylight. Warm and red objects on purpose: they trip naive red thresholds.
_OBJECTS = (
    ("window", 10, 55, 3, 32, (238, 242, 246)),
    ("red sofa", 120, 172, -0.5, 7, (38, 42, 168)),
    ("wood cabinet", 198, 236, -0.5, 15, (62, 112, 172)),
    ("poster", 258, 282, 8, 19, (60, 120, 215)),
    ("plant", 288, 300, -0.5, 12, (52, 118, 62)),
    ("door", 318, 344, -0.5, 26, (204, 208, 212)),
    ("gym ball", 78, 94, -0.5, 4, (40, 95, 222)),
    ("lamp", 236, 246, 12, 20, (235, 245, 252)),
)
# Evening: curtains drawn (dark red), lamps on.
_OTHER = {"window": (40, 36, 120)}


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma_px: float) -> np.ndarray:
    n = rng.standard_normal(shape).astype(np.float32)
    n = cv2.GaussianBlur(n, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT)
    return n / max(float(n.std()), 1e-6)


def room_radiance(d: np.ndarray, scene: SceneParams) -> np.ndarray:
    """Radiance (N, 3) BGR of the room seen along nominal-frame unit rays d (N, 3) from the lens,
    ignoring the trampoline (walls and furniture far away; the floor near)."""
    light = scene.light
    rng = np.random.default_rng(10_000 + scene.scene_seed)
    az_offset = float(rng.uniform(-30, 30)) + (70.0 if light.variant == "other" else 0.0)
    dx, dy, dh = d[:, 0], d[:, 1], d[:, 2]
    az = (np.degrees(np.arctan2(dy, dx)) - az_offset) % 360.0
    el = np.degrees(np.arcsin(np.clip(dh, -1, 1)))
    # Walls: warm off-white, brighter toward the ceiling; a few soft colour patches.
    base = np.array([168, 180, 192], dtype=np.float32)
    wall = base[None, :] * (0.78 + 0.22 * np.clip(el / 30.0, 0, 1))[:, None]
    wall *= (1.0 + 0.06 * np.sin(np.radians(az) * 3 + rng.uniform(0, 6.28)))[:, None]
    out = wall.astype(np.float32)
    for name, a0, a1, e0, e1, bgr in _OBJECTS:
        colour = np.array(_OTHER.get(name, bgr) if light.variant == "other" else bgr, dtype=np.float32)
        jitter = rng.uniform(-4, 4)
        inside = ((az - a0 - jitter) % 360.0 < (a1 - a0)) & (el >= e0) & (el < e1)
        if name == "window" and light.variant != "other":
            # Mullions: the window is not a uniform bright patch.
            mull = (np.abs(((az[inside] - a0) % 360.0) - (a1 - a0) / 2) < 0.8) | (np.abs(el[inside] - (e0 + e1) / 2) < 0.6)
            shade = np.where(mull, 0.35, 1.0)[:, None]
        else:
            shade = (0.85 + 0.15 * np.clip((el[inside] - e0) / max(e1 - e0, 1e-6), 0, 1))[:, None]
        # Cloth, wood and paint are not flat colours: a little texture along the wall.
        tex = 1.0 + 0.06 * np.sin(az[inside] * 2.3 + el[inside] * 1.7)[:, None] * np.sin(az[inside] * 0.7 - el[inside] * 3.1)[:, None]
        out[inside] = colour[None, :] * shade * tex
    # Ceiling lights seen through the gaps high up.
    out += (np.clip((el - 24.0) / 8.0, 0, 1) * 40.0)[:, None]
    # Floor: wooden planks; in the trampoline's shade below it.
    floor = dh < -1e-4
    h = scene.trampoline.lens_above_floor_mm
    t = np.where(floor, h / np.maximum(-dh, 1e-4), 0.0)
    fx, fy = dx * t, dy * t
    dist = np.hypot(fx, fy)
    plank = np.floor(fx / 140.0).astype(np.int64)
    prng = np.random.default_rng(20_000 + scene.scene_seed)
    tint = prng.uniform(0.82, 1.12, size=4096).astype(np.float32)
    grain = 1.0 + 0.05 * np.sin(fy / 23.0 + plank * 1.7)
    wood = np.array([78, 122, 160], dtype=np.float32)[None, :] * (tint[plank % 4096] * grain)[:, None]
    lit = np.clip((dist - scene.trampoline.frame_radius_mm * 0.85) / 400.0, 0, 1) * 0.75 + 0.2
    out = np.where(floor[:, None], wood * lit[:, None], out)
    out *= light.room_brightness
    if light.warmth:
        out *= np.array([1 - 0.28 * light.warmth, 1 - 0.08 * light.warmth, 1 + 0.04 * light.warmth], dtype=np.float32)
    return out.astype(np.float32)


def trampoline_structure(d: np.ndarray, tp: TrampolineParams) -> tuple[np.ndarray, np.ndarray]:
    """Bungees, frame tube and legs along nominal rays d (N, 3).

    Returns (covered (N,) bool, radiance (N, 3)): where the ray meets the structure and what it shows
    (dark rubber and powder-coated metal in the shade of the mat)."""
    dx, dy, dh = d[:, 0], d[:, 1], d[:, 2]
    horiz = np.hypot(dx, dy)
    az = np.arctan2(dy, dx)
    covered = np.zeros(len(d), dtype=bool)
    col = np.zeros((len(d), 3), dtype=np.float32)
    # Bungees: radial cords from the fabric rim up to the frame, read on the mid-height plane.
    hb = tp.mat_distance_mm + 0.5 * tp.frame_above_mat_mm
    up = dh > 1e-4
    t = np.where(up, hb / np.maximum(dh, 1e-4), np.inf)
    r = horiz * t
    in_zone = up & (r >= tp.mat_radius_mm) & (r <= tp.frame_radius_mm - 0.5 * tp.frame_tube_mm)
    step = 2 * math.pi / tp.bungee_count
    # Each bungee is a loop: two strands a little apart.
    phase = (az + 0.5 * step) % step - 0.5 * step
    lateral = np.abs(np.abs(r * np.sin(phase)) - 0.9 * tp.bungee_width_mm)
    cord = in_zone & (lateral < 0.5 * tp.bungee_width_mm)
    shade = 18.0 + 10.0 * (1 - lateral / (0.5 * tp.bungee_width_mm))
    covered |= cord
    col[cord] = np.stack([shade, shade, shade * 1.1], axis=1)[cord]
    # Frame tube (a torus): distance from the tube's centre to the ray in its vertical half-plane.
    rf, hf = tp.frame_radius_mm, tp.mat_distance_mm + tp.frame_above_mat_mm
    dist = np.abs(rf * dh - hf * horiz)
    tube = ~covered & (dist < 0.5 * tp.frame_tube_mm) & (horiz > 0.2)
    n_up = np.clip(dist / (0.5 * tp.frame_tube_mm), 0, 1)
    tube_col = 22.0 + 30.0 * (1 - n_up) ** 2
    covered |= tube
    col[tube] = np.stack([tube_col, tube_col, tube_col * 1.05], axis=1)[tube]
    # Legs: vertical tubes from the floor to the frame.
    for k in range(tp.leg_count):
        a = 2 * math.pi * (k + 0.5) / tp.leg_count
        rel = az - a
        lat = tp.leg_radius_mm * np.sin(rel)
        along = tp.leg_radius_mm * np.cos(rel)
        height = along * dh / np.maximum(horiz, 1e-6)
        leg = ~covered & (along > 0) & (np.abs(lat) < 0.5 * tp.leg_tube_mm) & (height > -tp.lens_above_floor_mm) & (height < hf)
        lc = 20.0 + 18.0 * (1 - np.abs(lat) / (0.5 * tp.leg_tube_mm))
        covered |= leg
        col[leg] = np.stack([lc, lc, lc * 1.05], axis=1)[leg]
    return covered, col


def fabric_texture(scene: SceneParams, resolution_mm: float, half_extent_mm: float) -> np.ndarray:
    """Transmitted colour of the unloaded fabric in mat coordinates: (S, S, 3) float32 BGR, pixel
    (i, j) centred at (x, y) = (-half + (j + 0.5) res, -half + (i + 0.5) res)."""
    light: LightParams = scene.light
    tp = scene.trampoline
    rng = np.random.default_rng(30_000 + scene.scene_seed)
    n = int(round(2 * half_extent_mm / resolution_mm))
    c = -half_extent_mm + (np.arange(n) + 0.5) * resolution_mm
    x, y = np.meshgrid(c.astype(np.float32), c.astype(np.float32))
    r = np.hypot(x, y)
    # Light reaching the top of the mat: a gradient from the window side, broad lamp pools, and
    # the shade of the frame toward the rim.
    ga = math.radians(light.gradient_azimuth_deg)
    toward = (x * math.cos(ga) + y * math.sin(ga)) / tp.mat_radius_mm
    e = 1.0 + 0.5 * light.gradient_strength * np.clip(toward, -1.2, 1.2)
    for _ in range(3):
        px, py = rng.uniform(-350, 350, size=2)
        e += rng.uniform(0.04, 0.10) * np.exp(-((x - px) ** 2 + (y - py) ** 2) / (2 * rng.uniform(180, 320) ** 2))
    e *= 1.0 - 0.18 * np.clip(r / tp.mat_radius_mm, 0, 1) ** 3
    e *= light.room_brightness
    # Weave: warp and weft threads of slightly different thickness (streaks), the thread pattern
    # itself (below the camera's resolution, it aliases into a faint moire), and blotchy density.
    warp = _smooth_noise(rng, (1, n), 0.8)
    weft = _smooth_noise(rng, (n, 1), 0.8)
    k = 2 * math.pi / light.weave_pitch_mm
    threads = np.sin(k * x) * np.sin(k * y)
    blotch = _smooth_noise(rng, (n, n), 25.0 / resolution_mm)
    wv = 1.0 + light.weave_contrast * (0.55 * warp + 0.55 * weft + 0.5 * threads) + 0.035 * blotch
    tex = np.empty((n, n, 3), dtype=np.float32)
    for ch in range(3):
        tex[..., ch] = light.mat_bgr[ch] * e * wv
    if light.warmth:
        tex *= np.array([1 - 0.25 * light.warmth, 1 - 0.06 * light.warmth, 1.0], dtype=np.float32)
    # Hem: the black webbing band sewn along the edge, with a stitch line inside it.
    hem = (r > tp.mat_radius_mm - tp.hem_width_mm) & (r <= tp.mat_radius_mm + 1)
    tex[hem] = np.array([9.0, 9.0, 14.0], dtype=np.float32) * (0.8 + 0.4 * e[hem, None])
    stitch = np.abs(r - (tp.mat_radius_mm - tp.hem_width_mm - 6.0)) < 0.8
    tex[stitch] *= 0.55
    return cv2.GaussianBlur(tex, (0, 0), 0.6)
