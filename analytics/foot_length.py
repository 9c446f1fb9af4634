"""Foot length learned from the contacts themselves: depth that does not hang on a typed length.

Why: depth comes from apparent size, and a central projection cannot tell a sole of length L at
distance h from k L at k h; a 10 % error in L is a 10 % error in h (~25 mm of depth). But the mat
is at rest (Z = 0) where a contact phase that follows a flight begins, and again where one that
ends in a flight ends. There ``h = D``, so the shadow's plane length there is ``L_eff / D``
(``estimator.depth``): the apparent size at touchdown and take-off gives the length.

How: per foot, each contact run (consecutive frames with the foot down) records the inverse
plane length ``u = 1 / l``, linear in depth (``u = (D - Z) / L_eff``). At a run's end that
touches the mat at rest (the frame before touchdown, or the frame after take-off, shows no
contact at all), a quadratic through the first (last) few full-sole samples is extrapolated to
the middle of the frame interval in which the touchdown (take-off) happened: the instant is
uniform in that interval, so the value is unbiased, with the spread of half a frame of motion
(its variance, ``(slope * dt)^2 / 12``, weights the end). Partial contacts (a toe-first landing,
a heel-first take-off, a foot cut by the mat's rim) are refused by their shape: length / width
does not change with depth, so a sample whose aspect is off the foot's own by more than
``foot_aspect_tolerance`` is not a whole sole. Ends between feet (one foot still down while the
other lands, steps while walking, weight shifts while standing) are never at rest and are not
used. The ends are combined robustly (median, then an inverse-variance mean of those within 4
sigma) with the prior: a typed length (``foot_prior_sigma_pct``) or the configured default
(``foot_default_sigma_pct``); evidence more than 3 sigma away from the prior overrides it.

Per foot: the feet are grouped by side (left, right); a side with fewer than
``foot_min_side_ends`` ends uses both feet's evidence. A foot's length is frozen for each
contact run at its start (depths already given stay as they were; a run does not jump in the
middle) and locked once its uncertainty is below ``foot_lock_sigma_pct`` over at least
``foot_lock_min_ends`` ends; a locked length goes on refining with later ends (it does not go
back to learning).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from analytics.settings import AnalyticsSettings
from estimator.contact import PlaneShape
from estimator.depth import DepthModel, on_mat

FOOT_LENGTH_RANGE_MM = (100.0, 400.0)
SIDES = ("left", "right")


def check_foot_length(value: object, what: str = "foot length") -> float:
    """``value`` as a foot length in mm, or ``ValueError`` saying why it is not one."""
    lo, hi = FOOT_LENGTH_RANGE_MM
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{what}: {value!r} is not a number of millimetres")
    if not lo <= value <= hi:
        raise ValueError(f"{what}: {value:g} mm is outside {lo:g}-{hi:g} mm (a foot, heel to toe)")
    return float(value)


@dataclass(frozen=True, slots=True)
class FootLength:
    """What is known of one foot's length (``foot``: "left", "right" or "both").

    ``length_mm`` is what depths use now, ``sigma_mm`` its 1-sigma uncertainty, ``state``
    "prior" (no evidence yet: the typed or default length), "learning" or "locked";
    ``evidence`` the contact ends at rest it rests on; ``prior_mm`` and ``prior_source``
    ("typed" or "default") the length it started from; ``note`` why nothing was learned yet."""

    foot: str
    length_mm: float
    sigma_mm: float
    state: str
    evidence: int
    prior_mm: float
    prior_source: str
    note: str | None = None

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


@dataclass(slots=True)
class _Run:
    t_prev: float | None  # the frame before the run (touchdown lies between it and the first)
    rest_before: bool
    length_mm: float  # the length this run's depths use
    t: list[float] = field(default_factory=list)
    u: list[float] = field(default_factory=list)
    aspect: list[float] = field(default_factory=list)
    good: list[bool] = field(default_factory=list)
    head_done: bool = False
    side: str | None = None


@dataclass(frozen=True, slots=True)
class _Evidence:
    u: float
    var: float


class FootLengthLearner:
    """Learns each foot's length from the contact stream (see the module docstring). Pure: feed
    every frame in order with :meth:`observe`; ask :meth:`length_mm` and :meth:`estimates`."""

    def __init__(self, depth: DepthModel, fps: float, prior_mm: float, *, typed: bool,
                 settings: AnalyticsSettings | None = None) -> None:
        """``prior_mm``: the length typed by the user (``typed``) or the configured default."""
        self.depth = depth
        self.settings = s = settings or AnalyticsSettings()
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps: {fps!r} must be a positive number")
        self.fps = float(fps)
        self.prior_mm = check_foot_length(prior_mm)
        self.prior_source = "typed" if typed else "default"
        rel = (s.foot_prior_sigma_pct if typed else s.foot_default_sigma_pct) / 100.0
        self._u_prior = self._u_of(self.prior_mm)
        self._var_prior = (self._u_prior * rel) ** 2
        self._runs: dict[int, _Run] = {}
        self._evidence: dict[str, list[_Evidence]] = {"left": [], "right": [], "any": []}
        self._locked: set[str] = set()  # keys that have locked: they stay locked
        self._aspects: deque[float] = deque(maxlen=400)
        self._prev_t: float | None = None
        self._prev_empty = False
        self._runs_seen = 0
        self._runs_at_rest = 0
        self._gapped = 0  # ends at rest not used: frames missing around them

    # -- conversions -----------------------------------------------------------------------
    def _u_of(self, length_mm: float) -> float:
        return 1.0 / self.depth.plane_length_at_rest(length_mm)

    def _length_of(self, u: float) -> float:
        return self.depth.length_at_rest(1.0 / u)

    # -- the stream ------------------------------------------------------------------------
    def observe(self, t_s: float, feet: Sequence[tuple[int, str | None, PlaneShape | None, float]],
                in_view: bool) -> None:
        """One frame: ``feet`` as (foot id, side, plane shape, confidence) of each tracked
        contact, ``in_view`` whether the frame showed any contact at all."""
        s = self.settings
        max_gap = 1.6 / self.fps
        seen: dict[int, tuple[str | None, PlaneShape | None, float]] = {}
        for foot_id, side, plane, confidence in feet:
            seen.setdefault(foot_id, (side, plane, confidence))
        for foot_id in [k for k in self._runs if k not in seen]:
            run = self._runs.pop(foot_id)
            at_rest = not in_view and bool(run.t) and t_s - run.t[-1] <= max_gap
            self._gapped += not in_view and bool(run.t) and not at_rest
            self._finish(run, t_next=t_s if at_rest else None)
        for foot_id, (side, plane, confidence) in seen.items():
            run = self._runs.get(foot_id)
            if run is None:
                rest = (self._prev_empty and self._prev_t is not None
                        and t_s - self._prev_t <= max_gap)
                self._gapped += self._prev_empty and self._prev_t is not None and not rest
                run = _Run(self._prev_t, rest, self.length_mm(side))
                self._runs[foot_id] = run
                self._runs_seen += 1
            run.side = side
            ok = (plane is not None and plane.length > 0 and math.isfinite(plane.length)
                  and plane.width > 0 and confidence >= s.foot_min_confidence)
            run.t.append(float(t_s))
            run.u.append(1.0 / plane.length if ok else math.nan)
            run.aspect.append(plane.length / plane.width if ok else math.nan)
            run.good.append(ok)
            if not run.head_done and run.rest_before and len(run.t) >= 2 * s.foot_end_frames + 2:
                self._head(run, side)
        self._prev_t = float(t_s)
        self._prev_empty = not in_view

    def _finish(self, run: _Run, t_next: float | None) -> None:
        side = run.side
        # The run's middle is a whole sole for sure: its aspect is the foot's reference.
        k = self.settings.foot_end_frames
        inner = [a for a, g in zip(run.aspect[k:-k], run.good[k:-k]) if g]
        self._aspects.extend(inner)
        if run.rest_before or t_next is not None:
            self._runs_at_rest += 1
        if run.rest_before and not run.head_done:
            self._head(run, side)
        if t_next is not None:
            self._tail(run, side, t_next)

    def _reference_aspect(self, run: _Run) -> float | None:
        if len(self._aspects) >= 10:
            return float(np.median(self._aspects))
        own = [a for a, g in zip(run.aspect, run.good) if g]
        return float(np.median(own)) if len(own) >= 5 else None

    def _whole(self, run: _Run, idx: Sequence[int]) -> list[int]:
        ref = self._reference_aspect(run)
        if ref is None:
            return []
        tol = self.settings.foot_aspect_tolerance
        return [i for i in idx if run.good[i] and abs(run.aspect[i] / ref - 1.0) <= tol]

    def _head(self, run: _Run, side: str | None) -> None:
        run.head_done = True
        if run.t_prev is None:
            return
        k = self.settings.foot_end_frames
        use = self._whole(run, range(min(k + 2, len(run.t))))
        if len(use) < 3 or use[0] > 1:
            return  # no whole sole at touchdown (toe first, rim): no evidence
        self._end(run, use[:k], 0.5 * (run.t_prev + run.t[0]), run.t[0] - run.t_prev, side)

    def _tail(self, run: _Run, side: str | None, t_next: float) -> None:
        k = self.settings.foot_end_frames
        n = len(run.t)
        use = self._whole(run, range(max(n - k - 2, 0), n))
        if len(use) < 3 or use[-1] < n - 2:
            return
        self._end(run, use[-k:], 0.5 * (run.t[-1] + t_next), t_next - run.t[-1], side)

    def _end(self, run: _Run, idx: list[int], t_mid: float, dt: float, side: str | None) -> None:
        tau = np.array([run.t[i] - t_mid for i in idx])
        u = np.array([run.u[i] for i in idx])
        deg = 2 if len(idx) >= 5 else 1
        a = np.vander(tau, deg + 1, increasing=True)
        coef, *_ = np.linalg.lstsq(a, u, rcond=None)
        resid = u - a @ coef
        dof = len(idx) - deg - 1
        noise = float(resid @ resid / dof) if dof > 0 else 0.0
        noise = max(noise, (0.003 * coef[0]) ** 2)  # a floor: ~0.8 mm of depth per sample
        cov = np.linalg.pinv(a.T @ a) * noise
        var = float(cov[0, 0]) + (float(coef[1]) * dt) ** 2 / 12.0
        if not (math.isfinite(coef[0]) and coef[0] > 0 and math.isfinite(var)):
            return
        length = self._length_of(float(coef[0]))
        lo, hi = FOOT_LENGTH_RANGE_MM
        if not lo <= length <= hi:
            return
        self._evidence[side if side in SIDES else "any"].append(_Evidence(float(coef[0]), var))

    # -- answers ---------------------------------------------------------------------------
    def _combine(self, ends: list[_Evidence]) -> tuple[float, float, int]:
        """(u, variance, ends used) of the evidence with the prior."""
        if not ends:
            return self._u_prior, self._var_prior, 0
        u = np.array([e.u for e in ends])
        var = np.array([e.var for e in ends])
        med = float(np.median(u))
        spread = 1.4826 * float(np.median(np.abs(u - med))) if len(u) >= 5 else 0.0
        keep = np.abs(u - med) <= 4.0 * np.maximum(np.sqrt(var), spread)
        u, var = u[keep], var[keep]
        w = 1.0 / var
        mean = float((w * u).sum() / w.sum())
        v = 1.0 / float(w.sum())
        if len(u) > 1:
            chi2 = float((w * (u - mean) ** 2).sum()) / (len(u) - 1)
            v *= max(1.0, chi2)
        if abs(mean - self._u_prior) <= 3.0 * math.sqrt(v + self._var_prior):
            wp = 1.0 / self._var_prior
            mean = (mean / v + self._u_prior * wp) / (1.0 / v + wp)
            v = 1.0 / (1.0 / v + wp)
        return mean, v, int(len(u))

    def _estimate(self, key: str) -> FootLength:
        s = self.settings
        all_ends = [e for ends in self._evidence.values() for e in ends]
        own = self._evidence.get(key, []) if key in SIDES else []
        ends = own if len(own) >= s.foot_min_side_ends else all_ends
        u, var, n = self._combine(ends)
        length = self._length_of(u)
        sigma = length * math.sqrt(var) / u
        if n == 0:
            return FootLength(key, self.prior_mm, self.prior_mm * math.sqrt(self._var_prior) / self._u_prior,
                              "prior", 0, self.prior_mm, self.prior_source, self._note())
        # A side locks on its own ends only: both feet's evidence stands in for a side with too
        # few (left and right may differ), and locked on it, a side kept the two feet's mean.
        # Locked is a state, not a freeze: a length frozen when it locked would keep the error
        # it had then (its sigma, up to foot_lock_sigma_pct, ~1 mm of depth) for the whole
        # session while evidence keeps coming (the feet bench's seed 7: every foot locked
        # 0.4-1.0 % short on its first ~10 ends, its ~60 ends ~0.1 % short). Later ends keep
        # refining it; the robust combination keeps a few odd ones from dragging it.
        own_enough = key not in SIDES or ends is own
        if key in self._locked or (own_enough and n >= s.foot_lock_min_ends
                                   and sigma <= length * s.foot_lock_sigma_pct / 100.0):
            self._locked.add(key)
            return FootLength(key, length, sigma, "locked", n, self.prior_mm, self.prior_source)
        return FootLength(key, length, sigma, "learning", n, self.prior_mm, self.prior_source)

    def _note(self) -> str:
        if self._runs_seen == 0:
            return "no foot seen yet: the prior length is used"
        if self._runs_at_rest == 0 and self._gapped:
            return ("frames were missing at every touchdown and take-off (frames processed "
                    "slower than the camera's rate): the prior length is used")
        if self._runs_at_rest == 0:
            return ("no contact began or ended with the mat at rest (no flight seen): "
                    "the prior length is used")
        return "too few whole-sole contacts at rest yet to learn the length: the prior is used"

    def place(self, foot_id: int, side: str | None, plane: PlaneShape) -> tuple[float, float, float] | None:
        """X, Y, Z of a contact of the foot under its run's length; None when that places it
        off the mat (beyond the reach its frame showed, ``estimator.depth.on_mat``): then this
        frame's sample of the foot is discarded too."""
        x, y, z = self.depth.locate(plane, self.run_length_mm(foot_id, side))
        if on_mat(x, y, plane.mat_reach_mm):
            return x, y, z
        self._discard(foot_id)
        return None

    def _discard(self, foot_id: int) -> None:
        """This frame's sample of the foot was no foot: a run it began is forgotten, a run it
        continued keeps it as a gap (not a whole sole)."""
        run = self._runs.get(foot_id)
        if run is None or not run.t:
            return
        if len(run.t) == 1:
            del self._runs[foot_id]
            self._runs_seen -= 1
            return
        run.u[-1], run.aspect[-1], run.good[-1] = math.nan, math.nan, False

    def length_mm(self, side: str | None) -> float:
        """The length the next contact run of a foot on ``side`` uses (None: both feet's)."""
        return self._estimate(side if side in SIDES else "both").length_mm

    def run_length_mm(self, foot_id: int, side: str | None) -> float:
        """The length of the foot's current run (frozen at its start), else :meth:`length_mm`."""
        run = self._runs.get(foot_id)
        return run.length_mm if run is not None else self.length_mm(side)

    def estimates(self) -> tuple[FootLength, ...]:
        """Left, right and both feet's lengths now."""
        return tuple(self._estimate(k) for k in ("left", "right", "both"))
