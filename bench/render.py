"""Rendering speed of the simulator: the product's renderer against a naive one, same run.

The naive renderer does what a first attempt would: per frame, unproject every pixel again,
evaluate the membrane analytically at every pixel (fixed-point iterations), shade the whole frame
in float64 and draw 921,600 fresh normals for the sensor noise. The product's renderer
(simulator.render) uses precomputed ray tables and background, renders only the mat's region of
interest in float32, reads the deflection from a 5 mm grid (Newton steps) and takes noise from a
bank at random offsets. Both render the same jumper frames.

    .venv/bin/python bench/render.py [--frames 300] [--naive-frames 20] [--threads N]

Prints medians (ms per frame, fps) and the ratio. Timings are wall-clock on a possibly shared
machine: read the ratio, and the fps as a lower bound.
"""

from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np

from simulator.live import SimulatedTrampoline, view_of_feet
from simulator.render import FINE_MM


def naive_render(r, view, rng):
    cam = r.camera
    h, w = r.scene.lens.height, r.scene.lens.width
    rays, _ = cam.rays_nominal(cam.pixel_grid(1).reshape(-1, 2))
    rays = rays.reshape(h, w, 3)
    dh = np.where(rays[..., 2] > 1e-3, rays[..., 2], np.nan)
    tx, ty = rays[..., 0] / dh, rays[..., 1] / dh
    o = r.origin.astype(float)
    hgt = np.full((h, w), r.D)
    for _ in range(4):
        x = o[0] + tx * (hgt - o[2])
        y = o[1] + ty * (hgt - o[2])
        wz = r.membrane.deflection(np.nan_to_num(x), np.nan_to_num(y), list(view.loads)) if view.loads else np.zeros((h, w))
        hgt = r.D - wz
    x = np.nan_to_num(o[0] + tx * (hgt - o[2]), nan=1e4)
    y = np.nan_to_num(o[1] + ty * (hgt - o[2]), nan=1e4)
    work = r.texture.astype(np.float64)
    from simulator.membrane import sole_outline

    for ld in view.loads:
        r._draw(work, FINE_MM, sole_outline(ld.sole, ld.x_mm, ld.y_mm), 0.5 * r.scene.light.penumbra_mm, 1 - r.scene.light.contact_transmission)
    tex = cv2.remap(work.astype(np.float32), ((x + r.half) / FINE_MM - 0.5).astype(np.float32), ((y + r.half) / FINE_MM - 0.5).astype(np.float32), cv2.INTER_LINEAR)
    on = (x * x + y * y) <= r.R * r.R
    img = np.where(on[..., None], tex.astype(np.float64) * r.vignette[..., None], r._background_unblurred)
    img = cv2.GaussianBlur(img, (0, 0), r.scene.sensor.blur_sigma_px)
    s = r.scene.sensor
    img = img + rng.standard_normal(img.shape) * np.sqrt(s.read_noise_dn**2 + s.shot_noise_gain * np.maximum(img, 0))
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--naive-frames", type=int, default=20)
    ap.add_argument("--threads", type=int, default=0, help="cv2.setNumThreads (0: OpenCV's default)")
    a = ap.parse_args()
    if a.threads:
        cv2.setNumThreads(a.threads)
    sim = SimulatedTrampoline(seed=3)
    sim.index = 200  # into the first jump set: feet on and above the mat
    fast, cpu, views = [], [], []
    for _ in range(a.frames):
        t, c = time.perf_counter(), time.process_time()
        f = sim.next_frame()
        fast.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        views.append(view_of_feet(sim.jumper.state(f.t_s), sim.scene))
    naive = []
    rng = np.random.default_rng(0)
    step = max(1, len(views) // a.naive_frames)
    for v in views[::step][: a.naive_frames]:
        t = time.perf_counter()
        naive_render(sim.renderer, v, rng)
        naive.append(time.perf_counter() - t)
    mf, mn = statistics.median(fast), statistics.median(naive)
    loaded = sum(1 for v in views if v.loads) / len(views)
    print(f"frames: {len(fast)} product, {len(naive)} naive (feet on the mat in {100 * loaded:.0f}% of them)")
    print(f"product renderer (incl. jumper): median {1000 * mf:.2f} ms/frame = {1 / mf:.0f} fps; p90 {1000 * float(np.percentile(fast, 90)):.2f} ms")
    mc = statistics.median(cpu)
    print(f"product renderer CPU time:       median {1000 * mc:.2f} ms/frame = {1 / mc:.0f} fps of one core's work (what an idle machine gives with --threads 1)")
    print(f"naive renderer:                  median {1000 * mn:.2f} ms/frame = {1 / mn:.1f} fps")
    print(f"speed-up (naive / product medians): {mn / mf:.1f}x")


if __name__ == "__main__":
    main()
