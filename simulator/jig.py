"""The paper's robot experiment (Section III-A): a 100 mm round jig on a manipulator pressing the
mat at a planar position (X, Y) to a depth Z, seen by the under-mat camera.

Per frame the robot's position wanders by a fraction of a millimetre (the KUKA LBR iiwa's
repeatability is +-0.1 mm; we use a 0.15 mm std per axis), the exposure drifts and the sensor noise
is new. The arm above the jig casts a broad soft shadow toward the robot's base beside the trampoline.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from simulator.membrane import Load, Sole
from simulator.render import BodyShadow, Renderer, Sensor, View, renderer_for
from simulator.scene import SceneParams, other_lighting

__all__ = ["JigFrame", "RobotJig", "other_lighting"]


@dataclass(frozen=True, slots=True)
class JigFrame:
    """One frame of the jig: ``image`` (480, 640, 3) uint8 BGR; ``commanded`` the robot's target
    (x, y, z) mm (the paper's reference); ``actual`` where the jig really was in this frame."""

    image: np.ndarray
    commanded: tuple[float, float, float]
    actual: tuple[float, float, float]


class RobotJig:
    """Renders the round jig at commanded positions with per-frame variation.

    Parameters
    ----------
    scene : the scene (camera, mat, light, sensor); `other_lighting(scene)` gives the second
        lighting for generalisation checks.
    seed : per-frame variation (robot jitter, exposure, noise). Same seed, same frames.
    diameter_mm : the jig's diameter (the paper's: 100 mm).
    jitter_mm : std of the robot's position error per axis and frame.
    robot_base_deg : direction of the robot's base from the mat centre (its arm's shadow).
    """

    def __init__(self, scene: SceneParams | None = None, seed: int = 0, *, diameter_mm: float = 100.0, jitter_mm: float = 0.15, robot_base_deg: float = 200.0, renderer: Renderer | None = None):
        if not diameter_mm > 0:
            raise ValueError(f"diameter_mm must be positive, got {diameter_mm!r}")
        if not jitter_mm >= 0:
            raise ValueError(f"jitter_mm must be >= 0, got {jitter_mm!r}")
        self.scene = scene or SceneParams()
        self.renderer = renderer or renderer_for(self.scene)
        self.sole = Sole("disk", diameter_mm, diameter_mm)
        self.jitter_mm = jitter_mm
        self.robot_base = math.radians(robot_base_deg)
        self._rng = np.random.default_rng([seed, 11])
        self.sensor = Sensor(self.scene, np.random.default_rng([seed, 12]))

    @property
    def mat_distance_mm(self) -> float:
        return self.scene.trampoline.mat_distance_mm

    def render(self, x_mm: float, y_mm: float, z_mm: float) -> JigFrame:
        """One frame with the jig commanded to (x, y, z) (z >= 0: depth below the resting mat)."""
        limit = self.scene.trampoline.mat_radius_mm - 0.5 * self.sole.length_mm
        if not (math.hypot(x_mm, y_mm) <= limit and 0 <= z_mm <= self.scene.trampoline.max_depth_mm):
            raise ValueError(f"jig position ({x_mm}, {y_mm}, {z_mm}) is off the mat or out of depth range")
        j = self._rng.normal(0.0, self.jitter_mm, size=3) if self.jitter_mm else np.zeros(3)
        ax, ay, az = x_mm + j[0], y_mm + j[1], max(z_mm + j[2], 0.0)
        c, s = math.cos(self.robot_base), math.sin(self.robot_base)
        arm = BodyShadow(ax + 260 * c, ay + 260 * s, 0.6 * self.scene.light.body_shadow_strength, 110.0, 2.6, self.robot_base)
        view = View((Load(ax, ay, az, self.sole),), (), (arm,))
        image = self.renderer.render(view, self.sensor.next_gain(), self._rng)
        self.sensor.observe(self.renderer.last_level)
        return JigFrame(image, (float(x_mm), float(y_mm), float(z_mm)), (float(ax), float(ay), float(az)))

    def frames(self, positions: Sequence[Sequence[float]], frames_per_position: int) -> Iterator[JigFrame]:
        """``frames_per_position`` frames at each commanded (x, y, z) of ``positions`` (N, 3), in order."""
        if frames_per_position < 1:
            raise ValueError(f"frames_per_position must be >= 1, got {frames_per_position!r}")
        for p in positions:
            x, y, z = (float(v) for v in p)
            for _ in range(frames_per_position):
                yield self.render(x, y, z)
