"""A person on the mat: a point mass on the membrane's spring, two rigid soles.

The jumper follows a seeded program of activities: jump sets (two-foot bounces of varying height
and tempo, landings a few ms apart, the body drifting across the mat), one-foot hop sets, pauses
standing (weight shifting), walking steps. The mat is the linear membrane of `simulator.membrane`:
a contact phase of a jump is the mass-spring motion z'' = g - (k/m) z, compressing from the
landing speed and rebounding to the take-off speed (the legs add or remove energy at the bottom);
the depth of each foot is the membrane compliance times the force on the feet.

Everything is a pure function of (scene, seed): `Jumper.state(t)` at any time, programs extended
lazily so a live source can run for ever.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from simulator.membrane import Load, Membrane, Sole
from simulator.scene import SceneParams

G = 9.81  # m/s^2
SIDES = ("left", "right")


@dataclass(frozen=True)
class FootPose:
    """One foot at one instant. ``depth_mm`` is the mat deflection under it (0 unless in contact);
    ``height_mm`` the sole's height above the resting mat (0 in contact)."""

    side: str
    x_mm: float
    y_mm: float
    heading_rad: float
    in_contact: bool
    depth_mm: float
    height_mm: float


@dataclass(frozen=True)
class Phase:
    """A stretch of the program. ``kind``: "flight" (no foot on the mat) or a supported phase
    ("jump", "land", "takeoff", "stand", "walk", "hop-land", ...). ``feet`` are the two feet's
    (x, y, heading) at its start and ``feet_end`` at its end; ``params`` its motion constants."""

    kind: str
    t0: float
    t1: float
    feet: tuple[tuple[float, float, float], tuple[float, float, float]]
    feet_end: tuple[tuple[float, float, float], tuple[float, float, float]]
    params: dict

    @property
    def duration(self) -> float:
        return self.t1 - self.t0


def _foot_positions(cx: float, cy: float, heading: float, stance: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    # Left foot on the left of the walking direction (heading), looking from above the mat; the
    # camera looks from below, so in image terms left and right swap: truth uses the person's sides.
    nx, ny = -math.sin(heading), math.cos(heading)
    half = 0.5 * stance
    return ((cx - nx * half, cy - ny * half, heading), (cx + nx * half, cy + ny * half, heading))


class Jumper:
    """A seeded jumper on a scene's mat (see module docstring)."""

    def __init__(self, scene: SceneParams, seed: int = 0, *, start_with: str = "stand"):
        self.scene = scene
        self.membrane = Membrane(scene.trampoline)
        fp = scene.feet
        self.sole = Sole("foot", fp.foot_length_mm, fp.foot_length_mm * fp.width_ratio)
        self.mass = fp.mass_kg
        self.weight_n = fp.mass_kg * G
        self.rng = np.random.default_rng(seed)
        self.phases: list[Phase] = []
        self._starts: list[float] = []
        self.body = (float(self.rng.uniform(-40, 40)), float(self.rng.uniform(-40, 40)))
        self.heading = float(self.rng.uniform(-math.pi, math.pi))
        self.feet = _foot_positions(*self.body, self.heading, scene.feet.stance_mm)  # where they are now
        self._append_stand(0.0, float(self.rng.uniform(1.0, 2.5)))

    # -- mechanics ---------------------------------------------------------------------------
    def _loads(self, feet, active) -> list[Load]:
        return [Load(f[0], f[1], 0.0, Sole("foot", self.sole.length_mm, self.sole.width_mm, f[2])) for f, a in zip(feet, active) if a]

    def compliance(self, feet, active) -> np.ndarray:
        return self.membrane.compliance(self._loads(feet, active))

    def stiffness(self, feet, active, split) -> float:
        """N/mm of the body's mass on the feet in contact, the force shared as ``split``."""
        c = self.compliance(feet, active)
        s = np.array([sp for sp, a in zip(split, active) if a])
        s = s / s.sum()
        return float(1.0 / (s @ c @ s))

    # -- program -----------------------------------------------------------------------------
    @property
    def end(self) -> float:
        return self.phases[-1].t1 if self.phases else 0.0

    def _add(self, phase: Phase) -> None:
        self.feet = phase.feet_end
        self.phases.append(phase)
        self._starts.append(phase.t0)

    def _clamp_body(self, x: float, y: float) -> tuple[float, float]:
        limit = 0.5 * self.scene.trampoline.mat_radius_mm  # feet stay well inside the fabric
        r = math.hypot(x, y)
        if r > limit:
            x, y = x * limit / r, y * limit / r
        return x, y

    def _append_stand(self, t0: float, duration: float, from_depth_speed: float = 0.0) -> None:
        feet = self.feet
        self._add(Phase("stand", t0, t0 + duration, feet, feet, {"shift_period": float(self.rng.uniform(2.0, 4.0)), "shift": float(self.rng.uniform(0.03, 0.15)), "phase": float(self.rng.uniform(0, 6.28))}))

    def _extend(self) -> None:
        """Append one activity (and the transitions into and out of it)."""
        pp = self.scene.program
        weights = np.array([pp.jump_weight, pp.hop_weight, pp.walk_weight, pp.stand_weight], dtype=float)
        if not (np.all(weights >= 0) and weights.sum() > 0):
            raise ValueError(f"program weights must be >= 0 and not all 0, got {weights.tolist()}")
        r = self.rng.uniform() * weights.sum()
        edges = np.cumsum(weights)
        t = self.end
        if r < edges[0]:
            self._jump_set(t, hop=False)
        elif r < edges[1]:
            self._jump_set(t, hop=True)
        elif r < edges[2]:
            self._walk(t)
        else:
            self._append_stand(t, float(self.rng.uniform(1.0, 3.5)))
        if self.phases[-1].kind != "stand":
            self._append_stand(self.end, float(self.rng.uniform(0.6, 2.0)))

    def _jump_set(self, t: float, hop: bool) -> None:
        rng = self.rng
        pp = self.scene.program
        lo, hi = pp.hops_per_set if hop else pp.jumps_per_set
        n = int(rng.integers(lo, hi + 1))
        mean_flight = float(rng.uniform(*(pp.hop_flight_s if hop else pp.flight_s)))
        stance = self.scene.feet.stance_mm
        hop_side = int(rng.integers(2))
        drift_dir = float(rng.uniform(-math.pi, math.pi))
        drift_speed = float(rng.uniform(0.0, 9.0))  # mm per jump
        feet = self.feet
        active = (hop_side == 0, hop_side == 1) if hop else (True, True)
        split = (1.0, 0.0) if hop and hop_side == 0 else ((0.0, 1.0) if hop else (0.5, 0.5))
        # Take-off from standing: a dip (counter-movement) then the rebound.
        flight = mean_flight * float(rng.uniform(0.9, 1.1))
        k = self.stiffness(feet, active, split)
        xs = self.weight_n / k
        dip = xs + float(rng.uniform(0.3, 0.7)) * xs
        v_out = 0.5 * G * flight * 1000.0  # mm/s
        w2 = (v_out**2 / 1000.0 + 2 * G * dip) / dip**2 * 1000.0  # 1/s^2 (mm units)
        wr = math.sqrt(w2)
        xr = G * 1000.0 / w2
        ar = dip - xr
        t_rebound = math.acos(max(-1.0, min(1.0, -xr / ar))) / wr
        t_dip = float(rng.uniform(0.22, 0.35))
        self._add(Phase("takeoff", t, t + t_dip + t_rebound, feet, feet, {"k": k, "xs": xs, "dip": dip, "t_dip": t_dip, "wr": wr, "xr": xr, "ar": ar, "active": active, "split": split, "stagger": (0.0, 0.0)}))
        t = self.end
        for i in range(n):
            # Flight, drifting to new landing spots.
            bx, by = self.body
            bx += drift_speed * math.cos(drift_dir) + float(rng.normal(0, 5.0))
            by += drift_speed * math.sin(drift_dir) + float(rng.normal(0, 5.0))
            self.body = self._clamp_body(bx, by)
            if math.hypot(*self.body) >= 0.5 * self.scene.trampoline.mat_radius_mm - 1:
                drift_dir += math.pi * 0.8
            self.heading += float(rng.normal(0, 0.03))
            new_feet = _foot_positions(*self.body, self.heading, stance)
            apex = 0.125 * G * flight**2 * 1000.0
            self._add(Phase("flight", t, t + flight, feet, new_feet, {"v_out": v_out, "hop": hop, "hop_side": hop_side, "tuck": float(rng.uniform(0.0, 0.25)) * apex}))
            t = self.end
            feet = new_feet
            k = self.stiffness(feet, active, split)
            xs = self.weight_n / k
            v_in = v_out
            w = math.sqrt(k * 1000.0 / self.mass)  # rad/s
            a_in = math.sqrt(xs**2 + (v_in / w) ** 2)
            zmax = xs + a_in
            t_comp = (0.5 * math.pi + math.asin(xs / a_in)) / w
            # Two feet rarely touch in the same millisecond; now and then clearly one first.
            if hop:
                stagger = (0.0, 0.0)
            elif rng.uniform() < pp.staggered_landing_share:
                stagger = (float(rng.uniform(0.03, 0.06)), float(rng.normal(0, 0.006)))
            else:
                stagger = (abs(float(rng.normal(0, 0.008))), abs(float(rng.normal(0, 0.006))))
            first = int(rng.integers(2))
            if i == n - 1:
                settle = 0.0  # the landing into standing; the stand phase follows
                zeta = float(rng.uniform(0.25, 0.4))
                self._add(Phase("land", t, t + t_comp + 0.8, feet, feet, {"k": k, "xs": xs, "w": w, "a_in": a_in, "zmax": zmax, "t_comp": t_comp, "zeta": zeta, "active": active, "split": split, "stagger": stagger, "first": first, "settle": settle}))
                break
            flight = mean_flight * float(rng.uniform(0.85, 1.15))
            v_out = 0.5 * G * flight * 1000.0
            w2 = (v_out**2 / 1000.0 + 2 * G * zmax) / zmax**2 * 1000.0
            wr = math.sqrt(w2)
            xr = G * 1000.0 / w2
            ar = zmax - xr
            t_rebound = math.acos(max(-1.0, min(1.0, -xr / ar))) / wr
            self._add(Phase("hop" if hop else "jump", t, t + t_comp + t_rebound, feet, feet, {"k": k, "xs": xs, "w": w, "a_in": a_in, "zmax": zmax, "t_comp": t_comp, "wr": wr, "xr": xr, "ar": ar, "active": active, "split": split, "stagger": stagger, "first": first}))
            t = self.end

    def _walk(self, t: float) -> None:
        rng = self.rng
        stance = self.scene.feet.stance_mm
        steps = int(rng.integers(self.scene.program.steps_per_walk[0], self.scene.program.steps_per_walk[1] + 1))
        direction = float(rng.uniform(-math.pi, math.pi))
        # Turn to face the way we walk: the first steps turn the feet.
        self.heading = direction
        feet = self.feet
        step_len = float(rng.uniform(120.0, 240.0))
        swing = float(rng.uniform(0.32, 0.45))
        double = float(rng.uniform(0.1, 0.18))
        lift = float(rng.uniform(30.0, 70.0))
        side = int(rng.integers(2))
        for _ in range(steps):
            bx = self.body[0] + 0.5 * step_len * math.cos(self.heading)
            by = self.body[1] + 0.5 * step_len * math.sin(self.heading)
            nb = self._clamp_body(bx, by)
            if nb != (bx, by):
                self.heading += math.pi * 0.6  # reached the edge zone: turn
            self.body = nb
            target = _foot_positions(*self.body, self.heading, stance)
            new_feet = tuple(target[s] if s == side else feet[s] for s in range(2))
            self._add(Phase("walk", t, t + double + swing, feet, new_feet, {"swing_side": side, "double": double, "swing": swing, "lift": lift}))
            t = self.end
            feet = new_feet
            side = 1 - side
        # Bring the trailing foot alongside.
        target = _foot_positions(*self.body, self.heading, stance)
        new_feet = tuple(target[s] if s == side else feet[s] for s in range(2))
        self._add(Phase("walk", t, t + double + swing, feet, new_feet, {"swing_side": side, "double": double, "swing": swing, "lift": lift * 0.6}))

    def phase_at(self, t: float) -> Phase:
        while self.end <= t:
            self._extend()
        i = bisect.bisect_right(self._starts, t) - 1
        return self.phases[max(i, 0)]

    def phases_until(self, t_end: float) -> list[Phase]:
        self.phase_at(t_end)
        return [p for p in self.phases if p.t0 < t_end]

    # -- evaluation --------------------------------------------------------------------------
    def _depths(self, feet, in_contact, force_n: float, split) -> list[float]:
        active = [bool(a) for a in in_contact]
        if not any(active) or force_n <= 0:
            return [0.0, 0.0]
        c = self.compliance(feet, active)
        s = np.array([sp for sp, a in zip(split, active) if a], dtype=float)
        s = s / s.sum() if s.sum() > 0 else np.full(len(s), 1.0 / len(s))
        z = c @ (force_n * s)
        out, j = [], 0
        for a in active:
            out.append(float(z[j]) if a else 0.0)
            j += a
        cap = self.scene.trampoline.max_depth_mm
        return [min(v, cap) for v in out]

    def state(self, t: float) -> tuple[FootPose, FootPose]:
        """Both feet (left, right) at time ``t`` (s)."""
        p = self.phase_at(t)
        tau = t - p.t0
        pr = p.params
        feet = p.feet
        if p.kind == "flight":
            u = tau / p.duration
            v = pr["v_out"]
            body_h = v * tau - 0.5 * G * 1000.0 * tau * tau
            tuck = pr["tuck"] * math.sin(math.pi * u)
            poses = []
            for s in range(2):
                x = feet[s][0] + (p.feet_end[s][0] - feet[s][0]) * u
                y = feet[s][1] + (p.feet_end[s][1] - feet[s][1]) * u
                hd = feet[s][2] + (p.feet_end[s][2] - feet[s][2]) * u
                h = body_h + tuck
                if pr["hop"] and s != pr["hop_side"]:
                    h += 150.0
                poses.append(FootPose(SIDES[s], x, y, hd, False, 0.0, max(h, 0.5)))
            return tuple(poses)  # type: ignore[return-value]
        if p.kind == "walk":
            sw = pr["swing_side"]
            dbl = pr["double"]
            in_contact = [True, True]
            split = [0.5, 0.5]
            heights = [0.0, 0.0]
            pos = [list(feet[0]), list(feet[1])]
            if tau < dbl:
                f = tau / dbl  # weight moves onto the stance foot
                split[sw], split[1 - sw] = 0.5 * (1 - f), 0.5 * (1 + f)
            else:
                u = (tau - dbl) / pr["swing"]
                in_contact[sw] = False
                split[sw], split[1 - sw] = 0.0, 1.0
                heights[sw] = max(pr["lift"] * math.sin(math.pi * u), 0.5)
                for c in range(3):
                    pos[sw][c] = feet[sw][c] + (p.feet_end[sw][c] - feet[sw][c]) * (0.5 - 0.5 * math.cos(math.pi * u))
            force = self.weight_n * (1.0 + 0.12 * math.sin(2 * math.pi * tau / p.duration))
            d = self._depths(pos, in_contact, force, split)
            return tuple(FootPose(SIDES[s], pos[s][0], pos[s][1], pos[s][2], in_contact[s], d[s], heights[s]) for s in range(2))  # type: ignore[return-value]
        if p.kind == "stand":
            sh = pr["shift"] * math.sin(2 * math.pi * tau / pr["shift_period"] + pr["phase"])
            split = (0.5 + sh, 0.5 - sh)
            force = self.weight_n * (1.0 + 0.01 * math.sin(2 * math.pi * tau / 3.7))
            d = self._depths(feet, (True, True), force, split)
            return tuple(FootPose(SIDES[s], feet[s][0], feet[s][1], feet[s][2], True, d[s], 0.0) for s in range(2))  # type: ignore[return-value]
        # Supported phases of jumps: body depth z(tau) (mm), then force k z shared by the feet.
        if p.kind == "takeoff":
            if tau < pr["t_dip"]:
                z = pr["xs"] + (pr["dip"] - pr["xs"]) * (0.5 - 0.5 * math.cos(math.pi * tau / pr["t_dip"]))
            else:
                z = pr["xr"] + pr["ar"] * math.cos(pr["wr"] * (tau - pr["t_dip"]))
            lead = 0.0
        else:
            if tau < pr["t_comp"]:
                z = pr["xs"] + pr["a_in"] * math.sin(pr["w"] * tau - math.asin(pr["xs"] / pr["a_in"]))
            elif p.kind == "land":
                q = tau - pr["t_comp"]
                z = pr["xs"] + (pr["zmax"] - pr["xs"]) * math.exp(-pr["zeta"] * pr["w"] * q) * math.cos(pr["w"] * math.sqrt(1 - pr["zeta"] ** 2) * q)
            else:
                z = pr["xr"] + pr["ar"] * math.cos(pr["wr"] * (tau - pr["t_comp"]))
            lead = pr["stagger"][0]
        z = max(z, 0.0)
        active = list(pr["active"])
        heights = [0.0, 0.0]
        if lead > 0 and sum(active) == 2 and tau < lead:
            late = 1 - pr["first"]
            active[late] = False
            heights[late] = max(0.5 * G * lead * 1000.0 * (lead - tau), 0.5)  # still descending
        trail = pr["stagger"][1] if p.kind not in ("land", "takeoff") else 0.0
        if trail and sum(active) == 2 and (p.t1 - t) < abs(trail):
            early = pr["first"] if trail > 0 else 1 - pr["first"]
            active[early] = False
            heights[early] = 0.5
        for s in range(2):
            if not pr["active"][s]:
                # The raised foot of a one-foot hop: lifted during the dip, lowered after the last landing.
                if p.kind == "takeoff":
                    heights[s] = max(150.0 * min(1.0, tau / pr["t_dip"]), 0.5)
                elif p.kind == "land":
                    heights[s] = max(150.0 * (1.0 - tau / p.duration), 0.5)
                else:
                    heights[s] = 150.0
        k = self.stiffness(feet, pr["active"], pr["split"])
        force = k * z
        d = self._depths(feet, active, force, pr["split"])
        return tuple(FootPose(SIDES[s], feet[s][0], feet[s][1], feet[s][2], active[s] and d[s] >= 0, d[s] if active[s] else 0.0, 0.0 if active[s] else heights[s]) for s in range(2))  # type: ignore[return-value]
