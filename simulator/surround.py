"""A bright, textured surround painted outside a lens' image circle: what fools a brightness
threshold (a camera's overlay text, stray light, a grey letterbox). Used by the calibration bench
and the lens tests to try the image-circle finder on real photos."""

from __future__ import annotations

import cv2
import numpy as np


def textured_surround(images: list[np.ndarray], circle: tuple[float, float, float], seed: int = 0, *,
                      blur_sigma: float = 0.0, labels: int = 4, label_scale: float = 0.6,
                      label_origin: tuple[int, int] = (6, 20), label_step: tuple[int, int] = (25, 120)) -> list[np.ndarray]:
    """The grey ``images`` with everything outside ``circle`` (cx, cy, r px) replaced by one static
    texture, the same in every view: blotches (``blur_sigma`` softens them), vertical stripes and
    ``labels`` lines of overlay text."""
    h, w = images[0].shape
    rng = np.random.default_rng(seed)
    blotches = rng.uniform(40, 200, (h // 8 + 1, w // 8 + 1)).astype(np.float32)
    if blur_sigma > 0:
        blotches = cv2.GaussianBlur(blotches, (0, 0), blur_sigma)
    tex = cv2.resize(blotches, (w, h), interpolation=cv2.INTER_CUBIC) + 30 * np.sin(np.arange(w) / 7.0)[None, :]
    tex = np.clip(tex, 0, 255).astype(np.uint8)
    thickness = 2 if label_scale >= 1.0 else 1
    for k in range(labels):
        org = (label_origin[0] + label_step[0] * k, label_origin[1] + label_step[1] * k)
        cv2.putText(tex, "CAM 01  0.000 fps", org, cv2.FONT_HERSHEY_SIMPLEX, label_scale, 255, thickness)
    yy, xx = np.mgrid[0:h, 0:w]
    outside = np.hypot(xx - circle[0], yy - circle[1]) > circle[2]
    return [np.where(outside, tex, img) for img in images]
