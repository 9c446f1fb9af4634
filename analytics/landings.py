"""Landings from tracked contacts: contact phases of the whole body, their deepest instant,
confirmed a bounded number of frames after it."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from analytics.energy import G_M_S2, jump_met
from analytics.events import Landing
from analytics.feet import TrackedContact
from analytics.settings import AnalyticsSettings


def jump_height_mm(flight_time_s: float) -> float:
    """Height of the centre of mass above take-off for a ballistic flight of ``flight_time_s``:
    h = g t^2 / 8 (rise time t/2, h = g (t/2)^2 / 2), in millimetres."""
    return 1000.0 * G_M_S2 * flight_time_s * flight_time_s / 8.0


def parabola_peak(y0: float, y1: float, y2: float) -> tuple[float, float]:
    """Vertex of the parabola through (-1, y0), (0, y1), (1, y2): (offset in [-0.5, 0.5], value).
    Offset 0 and value y1 where the three points do not bend downward."""
    denom = y0 - 2.0 * y1 + y2
    if denom >= 0:
        return 0.0, y1
    delta = max(-0.5, min(0.5, 0.5 * (y0 - y2) / denom))
    return delta, y1 - 0.25 * (y0 - y2) * delta


@dataclass(slots=True)
class _Sample:
    frame: int
    t: float
    depth: float  # deepest loaded contact: the mat's deflection under the body
    x: float  # depth-weighted centre of the loaded contacts (a centre-of-pressure proxy)
    y: float
    foot_z: dict[int, float]
    foot_side: dict[int, str | None]
    complete: bool = True  # False: a foot that was pressing deep is missing from this frame


@dataclass(slots=True)
class _FootRun:
    """One early foot's figures over a phase: its latest side, deepest depth, loaded samples."""

    side: str | None = None
    depth: float = 0.0
    seen: int = 0


@dataclass(slots=True)
class _Phase:
    """A contact phase in constant memory, however long it lasts (someone standing on the mat
    for an hour): the samples the decisions look at (the first two, the last two, the peak and
    its neighbours) and running sums and extremes in place of the whole list. Each figure is the
    one the full list would give, summed in the same order (the same floating-point result)."""

    prev_t: float | None  # time of the unloaded frame before the first sample (None: stream start)
    head: list[_Sample] = field(default_factory=list)  # the first two samples
    tail: list[_Sample] = field(default_factory=list)  # the last two samples
    count: int = 0  # samples so far
    next_t: float | None = None  # time of the first unloaded frame after the last sample
    empty_s: float = 0.0  # time without any contact in view since the last loaded frame
    last_loaded_t: float = 0.0
    peak: int = 0  # index of the deepest sample (it moves until the landing is emitted)
    peak_sample: _Sample | None = None
    peak_before: _Sample | None = None  # the sample just before the peak
    peak_after: _Sample | None = None  # the sample just after it, once it came
    min_to_peak: float = math.inf  # shallowest depth from the first sample to the peak
    min_depth: float = math.inf  # shallowest depth so far
    complete_after_peak: int = 0  # complete samples after the peak
    final_checked: int = -1  # the peak whose last chance (N frames after it) has been taken
    emitted: bool = False
    foot_first_t: dict[int, float] = field(default_factory=dict)  # feet first loaded in the pair window
    foot_runs: dict[int, _FootRun] = field(default_factory=dict)
    pair_window_s: float = 0.0
    # depth-weighted position sums over every sample and over the complete ones
    w_all: float = 0.0
    xw_all: float = 0.0
    yw_all: float = 0.0
    w_complete: float = 0.0
    xw_complete: float = 0.0
    yw_complete: float = 0.0
    any_complete: bool = False
    holes_at_start_s: float = 0.0  # the detector's hole total up to the first loaded frame
    holes_at_last_s: float = 0.0  # ... up to the latest loaded frame

    def add(self, x: _Sample, may_move_peak: bool) -> None:
        if len(self.head) < 2:
            self.head.append(x)
        self.tail = [self.tail[-1], x] if self.tail else [x]
        index = self.count
        self.count += 1
        self.min_depth = min(self.min_depth, x.depth)
        if self.peak_sample is None:
            self.peak_sample, self.min_to_peak = x, x.depth
        elif may_move_peak and x.depth > self.peak_sample.depth:
            # a partial frame still proves the mat went at least this deep
            self.peak_before = self.tail[0]
            self.peak, self.peak_sample, self.peak_after = index, x, None
            self.min_to_peak = self.min_depth
            self.complete_after_peak = 0
        else:
            if self.peak_after is None and index == self.peak + 1:
                self.peak_after = x
            if x.complete:
                self.complete_after_peak += 1
        self.w_all += x.depth
        self.xw_all += x.x * x.depth
        self.yw_all += x.y * x.depth
        if x.complete:
            self.any_complete = True
            self.w_complete += x.depth
            self.xw_complete += x.x * x.depth
            self.yw_complete += x.y * x.depth
        first_t = self.head[0].t
        for f in x.foot_z:
            if f not in self.foot_first_t and x.t <= first_t + self.pair_window_s:
                self.foot_first_t[f] = x.t
            if f in self.foot_first_t:
                run = self.foot_runs.setdefault(f, _FootRun())
                run.side = x.foot_side[f] or run.side
                run.depth = max(run.depth, x.foot_z[f])
                run.seen += 1

    @property
    def last(self) -> _Sample:
        return self.tail[-1]

    def touchdown_t(self) -> float | None:
        """Sub-frame touchdown: the depth of the first two samples extrapolated back to zero."""
        if self.prev_t is None:
            return None
        s0 = self.head[0]
        if len(self.head) > 1:
            s1 = self.head[1]
            if s1.frame == s0.frame + 1 and s1.depth > s0.depth:
                t = s0.t - s0.depth * (s1.t - s0.t) / (s1.depth - s0.depth)
                return max(self.prev_t, min(s0.t, t))
        return 0.5 * (self.prev_t + s0.t)

    def takeoff_t(self) -> float:
        """Sub-frame take-off: the depth of the last two samples extrapolated forward to zero."""
        s1 = self.tail[-1]
        hi = self.next_t if self.next_t is not None else s1.t
        if len(self.tail) > 1:
            s0 = self.tail[-2]
            if s1.frame == s0.frame + 1 and s0.depth > s1.depth:
                t = s1.t + s1.depth * (s1.t - s0.t) / (s0.depth - s1.depth)
                return max(s1.t, min(hi, t))
        return 0.5 * (s1.t + hi)


@dataclass(frozen=True, slots=True)
class _Contact:
    touchdown_t: float | None
    takeoff_t: float
    holes_s: float  # the detector's hole total up to this contact's last loaded frame


class LandingDetector:
    """Turns per-frame tracked contacts into landings.

    The body is in a contact phase while any contact is at least ``flight_depth_mm`` deep; load
    gaps no longer than ``min_flight_s`` are drop-outs inside the phase. A phase is a landing when
    it follows a flight of ``min_flight_s``..``max_flight_s`` after a real contact phase (at least
    ``min_contact_frames`` loaded frames) and presses the mat at least ``min_peak_depth_mm`` deep and
    ``min_excursion_mm`` deeper than where it began. The landing is the deepest sample, confirmed
    once depth has come back up ``turn_mm`` over ``confirm_frames`` frames, and at the latest
    ``max_delay_frames`` frames after it.

    A *hole* is a time longer than ``max_flight_gap_s`` between two consecutive frames fed (frames
    dropped or lost). A flight (from the previous contact's last loaded frame to this phase's first)
    with a hole in it may hide a whole contact phase: its landing is still emitted, with
    ``flight_measured`` False and no flight time, height, RSI or intensity; the flight-length
    bounds then apply to the part of the flight that was seen. A contact phase with a hole inside
    has no known contact time (the next landing's ``contact_time_s`` is None).
    """

    def __init__(self, settings: AnalyticsSettings) -> None:
        self._s = settings
        self._phase: _Phase | None = None
        self._last_contact: _Contact | None = None
        self._last_t: float | None = None
        self._dt: float | None = None  # the latest frame period
        self._count = 0
        self._holes_s = 0.0  # total time of the holes in the stream so far (only ever grows)
        # foot id -> (depth, consecutive loaded frames, last loaded frame)
        self._runs: dict[int, tuple[float, int, int]] = {}
        # foot id -> its last accepted (frame, depth) samples and how many in a row were refused
        self._course: dict[int, tuple[list[tuple[int, float]], int]] = {}

    @property
    def count(self) -> int:
        """Landings emitted so far."""
        return self._count

    def update(
        self, frame: int, t_s: float, contacts: Sequence[TrackedContact], in_view: bool | None = None
    ) -> tuple[Landing, ...]:
        """Feed one frame's tracked contacts. ``in_view``: whether the estimator saw anything at
        all on the mat (also contacts too doubtful to track); by default, whether ``contacts``
        is not empty."""
        s = self._s
        in_view = bool(contacts) if in_view is None else in_view
        loaded = [c for c in contacts if c.z_mm >= s.flight_depth_mm]
        plausible = self._plausible(frame, loaded)
        complete = self._complete(frame, plausible) and len(plausible) == len(loaded)
        phase = self._phase
        if self._last_t is not None and t_s - self._last_t > s.max_flight_gap_s:
            self._holes_s += t_s - self._last_t
        if loaded:
            if phase is None:
                phase = self._phase = _Phase(
                    prev_t=self._last_t, holes_at_start_s=self._holes_s, pair_window_s=s.pair_window_s
                )
            phase.holes_at_last_s = self._holes_s
            phase.next_t = None
            phase.empty_s = 0.0
            phase.last_loaded_t = t_s
            if plausible:  # a frame of refused depths still keeps the phase going
                phase.add(self._sample(frame, t_s, plausible, complete, s.foot_disagree_mm), not phase.emitted)
        elif phase is not None:
            if phase.next_t is None:
                phase.next_t = t_s
            if not in_view and self._last_t is not None:
                phase.empty_s += t_s - self._last_t
            # a flight: long enough, and the mat seen empty (an estimator that reads a standing
            # foot as shallow still shows the foot there)
            if t_s - phase.last_loaded_t > s.min_flight_s and phase.empty_s >= s.min_empty_s - 1e-9:
                self._close(phase)
                phase = self._phase = None
        if self._last_t is not None:
            self._dt = t_s - self._last_t
        self._last_t = t_s
        if phase is None or phase.emitted or not phase.count:
            return ()
        landing = self._confirm(phase, frame)
        return () if landing is None else (landing,)

    def _plausible(self, frame: int, loaded: Sequence[TrackedContact]) -> list[TrackedContact]:
        """The contacts whose depth follows their foot's course: within ``depth_jump_mm`` (per
        frame elapsed) of the constant-speed prediction from its last two samples. The mat's
        acceleration is bounded (a few g), so a larger jump is a failed measurement, not motion.
        After two refusals in a row the foot's course is restarted from the new value."""
        s = self._s
        out = []
        for c in loaded:
            hist, refused = self._course.get(c.foot_id, ([], 0))
            ok = True
            if len(hist) == 2 and hist[1][0] >= frame - s.hold_frames:
                (f0, z0), (f1, z1) = hist
                gap = frame - f1
                predicted = z1 + (z1 - z0) * gap / (f1 - f0)
                ok = abs(c.z_mm - predicted) <= s.depth_jump_mm * gap or refused >= 2
            if ok:
                if hist and hist[-1][0] < frame - s.hold_frames:
                    hist = []
                self._course[c.foot_id] = ((hist + [(frame, c.z_mm)])[-2:], 0)
                out.append(c)
            else:
                self._course[c.foot_id] = (hist, refused + 1)
        # a course too old to predict from is as good as none: forget it (ids keep coming)
        stale = [f for f, (hist, _) in self._course.items() if not hist or hist[-1][0] < frame - s.hold_frames]
        for f in stale:
            del self._course[f]
        return out

    def _complete(self, frame: int, loaded: Sequence[TrackedContact]) -> bool:
        """False when a foot that was pressing the mat deep in the frames before is missing now:
        the deepest contact of such a frame is not the body's depth (a drop-out, not a turn)."""
        s = self._s
        runs = self._runs
        here = {c.foot_id for c in loaded}
        missing = any(
            f not in here and run >= 2 and z >= 2 * s.flight_depth_mm
            for f, (z, run, _) in runs.items()
        )
        for c in loaded:
            prev = runs.get(c.foot_id)
            run = prev[1] + 1 if prev is not None and prev[2] == frame - 1 else 1
            runs[c.foot_id] = (c.z_mm, run, frame)
        for f in [f for f, (_, _, last) in runs.items() if frame - last > s.hold_frames]:
            del runs[f]
        return not missing

    @staticmethod
    def _sample(
        frame: int, t_s: float, loaded: Sequence[TrackedContact], complete: bool, disagree_mm: float
    ) -> _Sample:
        depths = [c.z_mm for c in loaded]
        w = sum(depths)
        if max(depths) - min(depths) <= disagree_mm:
            depth = max(depths)  # the mat under the feet: its deepest point
        else:
            # feet a hand apart on one membrane sink alike; when the estimates part ways, one of
            # them failed: the estimator's own confidence says which (the deeper one on a tie)
            depth = max(loaded, key=lambda c: (c.confidence, c.z_mm)).z_mm
        return _Sample(
            frame,
            t_s,
            depth,
            sum([c.x_mm * c.z_mm for c in loaded]) / w,
            sum([c.y_mm * c.z_mm for c in loaded]) / w,
            {c.foot_id: c.z_mm for c in loaded},
            {c.foot_id: c.side for c in loaded},
            complete,
        )

    def _close(self, phase: _Phase) -> None:
        if phase.count < max(1, self._s.min_contact_frames):
            return  # a blip: the flight goes on
        # a hole inside the phase may hide a flight and another contact: its length is not known
        touchdown = phase.touchdown_t() if phase.holes_at_last_s == phase.holes_at_start_s else None
        self._last_contact = _Contact(touchdown, phase.takeoff_t(), phase.holes_at_last_s)

    def _confirm(self, phase: _Phase, frame: int) -> Landing | None:
        s = self._s
        peak = phase.peak_sample
        assert peak is not None
        since = frame - peak.frame
        if since < 1:
            return None
        blind = self._unseen_bottom(phase, peak)
        if blind is not None:
            if frame < blind[1] + 1:
                return None  # the predicted bottom has not passed yet
        elif since < s.max_delay_frames:
            # the turn is judged on complete frames only: a missing deep foot is no turn
            last = phase.last
            if not (
                phase.complete_after_peak >= s.confirm_frames
                and last.frame == frame
                and last.complete
                and peak.depth - last.depth >= s.turn_mm
            ):
                return None
        else:
            # N frames on (or the first frame after them, when the source dropped frames): the
            # peak's last chance; a peak that fails here is not looked at again
            if phase.final_checked == phase.peak:
                return None
            phase.final_checked = phase.peak
        prev = self._last_contact
        if prev is None or phase.count < s.min_contact_frames or peak.depth < s.min_peak_depth_mm:
            return None
        if peak.depth - phase.min_to_peak < s.min_excursion_mm:
            return None
        touchdown = phase.touchdown_t()
        if touchdown is None:
            return None
        flight = touchdown - prev.takeoff_t
        hidden = phase.holes_at_start_s - prev.holes_s  # hole time inside this flight
        if not (0.5 * s.min_flight_s <= flight and flight - hidden <= s.max_flight_s):
            return None
        phase.emitted = True
        self._count += 1
        return self._landing(phase, prev, touchdown, None if hidden > 0 else flight, frame, blind)

    def _unseen_bottom(self, phase: _Phase, peak: _Sample) -> tuple[float, int] | None:
        """(time, frame) of the bottom predicted from the bounce before, when the measured peak
        came implausibly early: a spring-mass contact reaches its bottom half-way through, and
        contact times change little from bounce to bounce, so a turn before ``min_peak_fraction``
        of that half is the estimator losing the foot at depth, not the mat turning."""
        s = self._s
        prev = self._last_contact
        if s.min_peak_fraction <= 0 or prev is None or prev.touchdown_t is None or self._dt is None:
            return None
        half = 0.5 * (prev.takeoff_t - prev.touchdown_t)
        touchdown = phase.touchdown_t()
        if not 0 < 2 * half <= s.max_bounce_contact_s or touchdown is None:
            return None
        if peak.t - touchdown >= s.min_peak_fraction * half:
            return None
        t_pred = touchdown + half
        f_pred = peak.frame + round((t_pred - peak.t) / self._dt)
        if f_pred <= peak.frame or f_pred > phase.last.frame + s.max_delay_frames:
            return None
        return t_pred, f_pred

    def _landing(
        self, phase: _Phase, prev: _Contact, touchdown: float, flight: float | None, frame: int,
        blind: tuple[float, int] | None = None,
    ) -> Landing:
        s = self._s
        peak = phase.peak_sample
        assert peak is not None
        t_peak, depth = peak.t, peak.depth
        if blind is None and phase.peak_before is not None and phase.peak_after is not None:
            a, b = phase.peak_before, phase.peak_after
            if a.frame == peak.frame - 1 and b.frame == peak.frame + 1:
                delta, depth = parabola_peak(a.depth, peak.depth, b.depth)
                t_peak = peak.t + delta * (b.t - a.t) / 2.0
        early = list(phase.foot_first_t)
        runs = phase.foot_runs
        side = {f: runs[f].side for f in early}
        foot_depth = {f: runs[f].depth for f in early}
        # a foot loaded in a single frame is a blip, unless it is the only one
        feet = [f for f in early if runs[f].seen >= 2] or early[:1]
        feet = sorted(feet, key=lambda f: -foot_depth.get(f, 0.0))[:2]  # a person has two feet
        order = {"left": 0, "right": 1, None: 2}
        feet.sort(key=lambda f: (order[side.get(f)], f))
        if phase.any_complete:
            w, xw, yw = phase.w_complete, phase.xw_complete, phase.yw_complete
        else:
            w, xw, yw = phase.w_all, phase.xw_all, phase.yw_all
        x_mm = xw / w
        y_mm = yw / w
        contact = None if prev.touchdown_t is None else prev.takeoff_t - prev.touchdown_t
        height = rsi = intensity = None
        if flight is not None:
            height = jump_height_mm(flight)
            if contact:
                rsi = (height / 1000.0) / contact
                intensity = jump_met(height, contact + flight, s.muscle_efficiency, s.rest_met)
        by_side = {side.get(f): foot_depth[f] for f in feet if side.get(f) is not None}
        if blind is not None:
            t_peak = blind[0]
        return Landing(
            t_s=t_peak,
            frame=peak.frame if blind is None else blind[1],
            x_mm=x_mm,
            y_mm=y_mm,
            depth_mm=depth,
            feet=len(feet),
            foot_ids=tuple(feet),
            contact_time_s=contact,
            flight_time_s=flight,
            jump_height_mm=height,
            rsi=rsi,
            jump_index=self._count,
            sides=tuple(side.get(f) for f in feet),
            left_depth_mm=by_side.get("left"),
            right_depth_mm=by_side.get("right"),
            touchdown_t_s=touchdown,
            emitted_frame=frame,
            peak_measured=blind is None,
            flight_measured=flight is not None,
            intensity_met=intensity,
        )
