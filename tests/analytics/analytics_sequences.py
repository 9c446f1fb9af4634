from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from analytics import JumpAnalyzer, Landing
from analytics.settings import AnalyticsSettings
from estimator.contact import Contact, Ellipse

FPS = 90.0
E = Ellipse(320.0, 240.0, 60.0, 30.0, 0.0)


def c(x: float, y: float, z: float, conf: float = 0.9) -> Contact:
    return Contact(float(x), float(y), float(z), 2000.0 + 20.0 * z, conf, E)


def bounce(peak_mm: float, frames: int) -> list[float]:
    """Depths of one contact phase: half a sine sampled on ``frames`` frames (no zero ends)."""
    return [peak_mm * math.sin(math.pi * (k + 0.5) / frames) for k in range(frames)]


def run(frames: Iterable[Sequence[Contact]], settings: AnalyticsSettings | None = None) -> list[tuple[int, Landing]]:
    """Feed frames 0.. at FPS; returns (frame emitted in, landing)."""
    a = JumpAnalyzer(FPS, settings)
    out = []
    for k, contacts in enumerate(frames):
        for landing in a.update(k, k / FPS, tuple(contacts)).landings:
            out.append((k, landing))
    return out


def two_feet(depths: Iterable[float], x: float = 0.0, y: float = 0.0, spread: float = 180.0) -> list[tuple[Contact, ...]]:
    return [(c(x - spread / 2, y, z), c(x + spread / 2, y, z)) if z > 0 else () for z in depths]


def hops(n: int, peak: float = 120.0, contact_frames: int = 22, flight_frames: int = 36) -> list[float]:
    """Standing, a push-off, then ``n`` bounces, landing into standing; body depth per frame."""
    d = [35.0] * 30 + [35.0 + 40.0 * math.sin(math.pi * k / 20) for k in range(10)]
    d += [75.0 * math.cos(math.pi / 2 * k / 10) for k in range(10)]
    for _ in range(n):
        d += [0.0] * flight_frames
        d += bounce(peak, contact_frames)
    d += [0.0] * flight_frames + bounce(peak, contact_frames)[: contact_frames // 2] + [35.0] * 40
    return d
