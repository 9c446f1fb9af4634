"""Synthetic contact streams with truth, from a spring-mass jump model: the reference input of
the analytics tests and of bench/analytics.py where no rendered session is at hand.

Each foot's stance is a list of intervals with a depth profile. A bounce is half a sine of the
contact time T_c whose amplitude matches the touchdown speed of the flight before it
(v = g T_f / 2, A = v T_c / pi: a linear spring-mass contact); standing is a constant depth.
Noise: depth and position jitter, lost contacts, lost frames, false blips and the faint shadow
of a foot hovering just above the mat.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from estimator.contact import Contact, Ellipse

G = 9.80665
_ELLIPSE = Ellipse(320.0, 240.0, 60.0, 30.0, 0.0)


@dataclass(frozen=True, slots=True)
class Noise:
    z_sd_mm: float = 1.5
    xy_sd_mm: float = 3.0
    p_lost_contact: float = 0.01  # per foot per frame
    p_lost_frame: float = 0.003  # the whole frame comes out empty
    p_blip: float = 0.002  # a false contact somewhere, per frame
    hover_mm: float = 15.0  # a foot this close above the mat casts a faint shadow (z ~ 0)
    p_outlier: float = 0.0  # per foot per frame: a failed fit, depth off by 20-60 mm, low confidence

    @classmethod
    def none(cls) -> Noise:
        return cls(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class TruthLanding:
    frame: int
    t_s: float  # continuous time of maximum deflection
    x_mm: float
    y_mm: float
    depth_mm: float
    feet: int
    flight_time_s: float
    contact_time_s: float | None  # of the contact that launched the jump
    jump_height_mm: float


@dataclass(frozen=True, slots=True)
class Stream:
    fps: float
    frames: tuple[tuple[int, float, tuple[Contact, ...]], ...]
    landings: tuple[TruthLanding, ...]


@dataclass(slots=True)
class _Interval:
    t0: float
    t1: float
    depth: Callable[[float], float]
    x: float
    y: float


@dataclass(slots=True)
class _Jump:
    touchdown: float
    peak: float
    x: float
    y: float
    feet: int
    flight: float
    contact: float | None


@dataclass
class StreamBuilder:
    """Builds a session segment by segment: ``stand``, ``jumps``, ``walk``, ``shift``, ``empty``."""

    fps: float = 90.0
    seed: int = 0
    stand_depth_mm: float = 35.0
    foot_spread_mm: float = 180.0
    t: float = 0.0
    cx: float = 0.0
    cy: float = 0.0
    feet: dict[str, list[_Interval]] = field(default_factory=lambda: {"left": [], "right": []})
    jumps_truth: list[_Jump] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def _foot_xy(self, side: str) -> tuple[float, float]:
        half = self.foot_spread_mm / 2
        return (self.cx - half if side == "left" else self.cx + half), self.cy

    def _stand_interval(self, side: str, t0: float, t1: float, depth: float) -> None:
        x, y = self._foot_xy(side)
        self.feet[side].append(_Interval(t0, t1, lambda _t, d=depth: d, x, y))

    def empty(self, seconds: float) -> StreamBuilder:
        """Nobody on the mat."""
        self.t += seconds
        return self

    def stand(self, seconds: float) -> StreamBuilder:
        for side in ("left", "right"):
            self._stand_interval(side, self.t, self.t + seconds, self.stand_depth_mm)
        self.t += seconds
        return self

    def shift(self, seconds: float, period_s: float = 2.0, amount: float = 0.8) -> StreamBuilder:
        """Both feet down, weight rocking from one to the other."""
        t0 = self.t
        for sign, side in ((1, "left"), (-1, "right")):
            x, y = self._foot_xy(side)
            self.feet[side].append(
                _Interval(
                    t0,
                    t0 + seconds,
                    lambda t, s=sign: self.stand_depth_mm * (1 + s * amount * math.sin(2 * math.pi * (t - t0) / period_s)),
                    x,
                    y,
                )
            )
        self.t += seconds
        return self

    def walk(self, steps: int, step_s: float = 0.55, double_s: float = 0.12) -> StreamBuilder:
        """Walking on the spot with a double-support phase each step (no flight)."""
        side = "left"
        t = self.t
        for _ in range(steps):
            x, y = self._foot_xy(side)
            x += float(self.rng.normal(0, 20))
            t0, t1 = t, t + step_s + double_s
            d = self.stand_depth_mm

            def depth(tt: float, t0: float = t0, t1: float = t1, d: float = d) -> float:
                u = (tt - t0) / (t1 - t0)
                return d * (0.4 + 0.9 * math.sin(math.pi * u))

            self.feet[side].append(_Interval(t0, t1, depth, x, y))
            t += step_s
            side = "right" if side == "left" else "left"
        self.t = t + double_s
        for s in ("left", "right"):
            self._stand_interval(s, self.t - double_s if s == side else self.t, self.t, self.stand_depth_mm)
        return self

    def jumps(
        self,
        n: int,
        flight_s: float = 0.4,
        contact_s: float = 0.25,
        feet: int = 2,
        side: str = "left",
        sd: float = 0.03,
        stagger_s: float = 0.012,
        asym: float = 0.05,
        drift_mm: float = 6.0,
        scatter_mm: float = 10.0,
    ) -> StreamBuilder:
        """``n`` landings (after a push-off from standing), the last one settling into standing."""
        rng = self.rng
        sides = ("left", "right") if feet == 2 else (side,)
        # push-off: a countermovement from standing depth down and back to zero
        t0, tp = self.t, 0.32
        peak = self.stand_depth_mm + 60.0
        for s in ("left", "right"):
            x, y = self._foot_xy(s)

            def push(tt: float, t0: float = t0) -> float:
                u = (tt - t0) / tp
                if u < 0.5:
                    return self.stand_depth_mm + (peak - self.stand_depth_mm) * math.sin(math.pi * u)
                return peak * math.sin(math.pi * u)

            self.feet[s].append(_Interval(t0, t0 + tp, push, x, y))
        takeoff = t0 + tp
        contact_before: float | None = None  # the push-off is the end of standing: no bounce contact
        for i in range(n):
            tf = max(0.12, float(rng.normal(flight_s, sd)))
            tc = max(0.15, float(rng.normal(contact_s, sd / 2)))
            td = takeoff + tf
            v = G * tf / 2
            amp = 1000.0 * v * tc / math.pi
            self.cx += float(rng.normal(0, drift_mm))
            self.cy += float(rng.normal(0, drift_mm))
            jx, jy = self.cx + float(rng.normal(0, scatter_mm)), self.cy + float(rng.normal(0, scatter_mm))
            last = i == n - 1
            lag = {s: 0.0 for s in sides}
            if len(sides) == 2:
                lag[sides[int(rng.integers(2))]] = float(rng.uniform(0, stagger_s))
            for k, s in enumerate(sides):
                half = self.foot_spread_mm / 2
                fx = (jx - half if s == "left" else jx + half) if len(sides) == 2 else jx
                scale = 1.0 + (asym if k == 0 else -asym) if len(sides) == 2 else 1.0
                a, l0 = amp * scale, td + lag[s]

                def bounce(tt: float, a: float = a, l0: float = l0, tc: float = tc, last: bool = last) -> float:
                    u = (tt - l0) / tc
                    if u < 0:
                        return 0.0
                    if last and u > 0.5:
                        w = min(1.0, (u - 0.5) / 0.5)
                        return self.stand_depth_mm + (a - self.stand_depth_mm) * 0.5 * (1 + math.cos(math.pi * w))
                    return a * math.sin(math.pi * u)

                end = l0 + tc
                self.feet[s].append(_Interval(l0, end, bounce, fx, jy))
            self.jumps_truth.append(_Jump(td, td + tc / 2, jx, jy, len(sides), tf, contact_before))
            # the body leaves the mat with its last foot
            contact_before = tc + max(lag.values())
            takeoff = td + contact_before
        self.t = takeoff
        self.cx, self.cy = float(np.clip(self.cx, -250, 250)), float(np.clip(self.cy, -250, 250))
        return self

    def _foot_at(self, side: str, t: float) -> tuple[float, float, float] | None:
        for iv in reversed(self.feet[side]):
            if iv.t0 <= t < iv.t1:
                return iv.depth(t), iv.x, iv.y
        return None

    def build(self, noise: Noise | None = None, tail_s: float = 0.5) -> Stream:
        """Sample the session at ``fps`` with ``noise`` (default :class:`Noise`)."""
        noise = Noise() if noise is None else noise
        rng = np.random.default_rng(self.seed + 1)
        n_frames = int(math.ceil((self.t + tail_s) * self.fps))
        frames = []
        body = np.zeros(n_frames)
        for k in range(n_frames):
            t = k / self.fps
            contacts: list[Contact] = []
            for side in ("left", "right"):
                got = self._foot_at(side, t)
                if got is None or got[0] <= 0:
                    continue
                z, x, y = got
                body[k] = max(body[k], z)
                if rng.random() < noise.p_lost_contact:
                    continue
                zm, conf = z + float(rng.normal(0, noise.z_sd_mm)), 0.9
                if noise.p_outlier and rng.random() < noise.p_outlier:
                    zm, conf = z + float(rng.choice([-1, 1])) * float(rng.uniform(20, 60)), 0.05
                contacts.append(
                    Contact(
                        x + float(rng.normal(0, noise.xy_sd_mm)),
                        y + float(rng.normal(0, noise.xy_sd_mm)),
                        max(0.0, zm),
                        2000.0 + 20.0 * z,
                        conf,
                        _ELLIPSE,
                    )
                )
            if noise.hover_mm > 0 and not contacts and self._near_touchdown(t, noise.hover_mm):
                x, y = self.cx, self.cy
                contacts.append(Contact(x, y, abs(float(rng.normal(0, 1.0))), 900.0, 0.4, _ELLIPSE))
            if rng.random() < noise.p_blip:
                contacts.append(
                    Contact(
                        float(rng.uniform(-400, 400)),
                        float(rng.uniform(-400, 400)),
                        float(rng.uniform(0, 30)),
                        300.0,
                        0.3,
                        _ELLIPSE,
                    )
                )
            if rng.random() < noise.p_lost_frame:
                contacts = []
            contacts.sort(key=lambda c: -c.area_px)
            frames.append((k, t, tuple(contacts)))
        truth = []
        for j in self.jumps_truth:
            k0 = int(math.ceil(j.touchdown * self.fps))
            k1 = int(math.floor((j.touchdown + 2 * (j.peak - j.touchdown)) * self.fps))
            k1 = min(max(k1, k0), n_frames - 1)
            seg = body[k0 : k1 + 1]
            kp = k0 + int(np.argmax(seg))
            # the continuous instant of maximum deflection, on a fine grid around the sampled one
            fine = np.linspace((kp - 1) / self.fps, (kp + 1) / self.fps, 201)
            depth = [max((got[0] for side in ("left", "right") if (got := self._foot_at(side, t))), default=0.0) for t in fine]
            t_peak = float(fine[int(np.argmax(depth))])
            truth.append(
                TruthLanding(
                    kp, t_peak, j.x, j.y, float(body[kp]), j.feet, j.flight, j.contact, 1000.0 * G * j.flight**2 / 8
                )
            )
        return Stream(self.fps, tuple(frames), tuple(truth))

    def _near_touchdown(self, t: float, hover_mm: float) -> bool:
        # just before touchdown the foot falls at v = g T_f / 2: it is within hover_mm for hover_mm / v
        for j in self.jumps_truth:
            dt = j.touchdown - t
            if 0 < dt < 0.2 and 1000.0 * (G * j.flight / 2) * dt < hover_mm:
                return True
        return False
