"""Fisheye undistortion to a virtual pinhole view (the paper's "distortion-free image").

The paper-literal path remaps the whole binary image each frame; the per-frame paths in this
package undistort only contour points, which is the same geometry at a fraction of the cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from estimator.camera import CameraModel


@dataclass(frozen=True, slots=True)
class PinholeView:
    """A virtual distortion-free camera looking along the fisheye's axis: focal ``f`` pixels,
    principal point ``(cu, cv)``, ``size = (width, height)``."""

    f: float
    cu: float
    cv: float
    size: tuple[int, int]

    @classmethod
    def for_camera(cls, camera: CameraModel) -> PinholeView:
        """Same size and centre scale as the fisheye image (focal = fx), which keeps the
        central region at its native resolution and the mat's useful part in view."""
        w, h = camera.image_size
        return cls(float(camera.fx), (w - 1) / 2.0, (h - 1) / 2.0, (int(w), int(h)))

    def pixels_from_rays(self, rays: np.ndarray) -> np.ndarray:
        """Pinhole pixels ``(N, 2)`` of camera rays ``(N, 3)`` (rays must point forward, z > 0)."""
        r = np.asarray(rays, dtype=np.float64).reshape(-1, 3)
        z = np.maximum(r[:, 2], 1e-9)
        return np.stack([self.f * r[:, 0] / z + self.cu, self.f * r[:, 1] / z + self.cv], axis=1)


def undistort_points(camera: CameraModel, view: PinholeView, pixels: np.ndarray) -> np.ndarray:
    """Fisheye pixels ``(N, 2)`` to pixels ``(N, 2)`` of the distortion-free view."""
    return view.pixels_from_rays(camera.unproject(pixels))


def undistort_maps(camera: CameraModel, view: PinholeView) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` maps ``(H, W)`` float32 from the distortion-free view into the fisheye image."""
    w, h = view.size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays = np.stack([(u - view.cu) / view.f, (v - view.cv) / view.f, np.ones_like(u)], axis=-1)
    px = camera.project(rays.reshape(-1, 3)).reshape(h, w, 2)
    return px[..., 0].astype(np.float32), px[..., 1].astype(np.float32)


def undistort_image(
    image: np.ndarray, maps: tuple[np.ndarray, np.ndarray], dst: np.ndarray | None = None
) -> np.ndarray:
    """Remap a single-channel image (the binary ``Dst``) into the distortion-free view."""
    return cv2.remap(image, maps[0], maps[1], cv2.INTER_NEAREST, dst=dst,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=0)
