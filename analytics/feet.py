"""Feet from contacts: frame-to-frame association with gating, stable ids, left and right."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from analytics.events import FootState
from analytics.settings import AnalyticsSettings
from estimator.contact import Contact

@dataclass(slots=True)
class _Track:
    id: int
    x: float  # last measured position (the gate's centre)
    y: float
    sx: float  # smoothed position (what is shown)
    sy: float
    z: float
    last_frame: int
    last_t: float
    side: str | None = None
    hits: int = 1


@dataclass(frozen=True, slots=True)
class TrackedContact:
    """A contact of this frame with the foot it belongs to."""

    foot_id: int
    side: str | None
    x_mm: float
    y_mm: float
    z_mm: float
    confidence: float = 1.0


def assign(cost: Sequence[Sequence[float]], gate: Sequence[float]) -> list[tuple[int, int]]:
    """Best matching of rows (feet) to columns (contacts) within each row's gate.

    ``cost[i][j]`` is a distance and ``gate[i]`` the row's gate, taken as three standard
    deviations of where the foot may be now. Among the matchings with the most pairs, the one
    with the smallest negative log-likelihood ``sum(0.5 (d / sigma)^2 + 2 ln sigma)`` wins: a foot
    seen a moment ago (small sigma) beats one unseen for long at a similar distance. Exact
    (every gated choice per row), cheap for the few feet and contacts of a frame.
    Returns the matched (row, column) pairs.
    """
    # Each gated pair's cost once (the search visits a pair on many paths), columns used as bits.
    options = []
    for i, row in enumerate(cost):
        sigma = max(gate[i], 1e-6) / 3.0
        log_term = 2.0 * math.log(sigma)
        options.append([(j, 0.5 * (d / sigma) ** 2 + log_term) for j, d in enumerate(row) if d <= gate[i]])
    # Every row with its own single gated column: the only matching with a pair per row.
    if len({opts[0][0] for opts in options if len(opts) == 1}) == len(options):
        return [(i, opts[0][0]) for i, opts in enumerate(options)]
    # Otherwise every choice per row (a column or none) in the order a depth-first search
    # would visit them, so that ties go the same way; a handful for the feet of one frame.
    best: list[tuple[int, int]] = []
    best_n, best_total = -1, 0.0
    for combo in itertools.product(*[[*opts, None] for opts in options]):
        used = n = 0
        total = 0.0
        for pick in combo:
            if pick is not None:
                if used >> pick[0] & 1:
                    break
                used |= 1 << pick[0]
                n += 1
                total += pick[1]
        else:
            if n > best_n or (n == best_n and total < best_total - 1e-12):
                best_n, best_total = n, total
                best = [(i, pick[0]) for i, pick in enumerate(combo) if pick is not None]
    return best


def lateral(x_mm: float, y_mm: float, facing: str) -> float:
    """Position along the user's left-to-right axis (larger = more to the user's right).

    The mat frame has X with the image column, Y with the image row, Z down toward the camera, so
    seen from above a user facing +Y has +X on the right hand.
    """
    if facing == "+y":
        return x_mm
    if facing == "-y":
        return -x_mm
    if facing == "+x":
        return -y_mm
    return y_mm  # "-x"


class FootTracker:
    """Associates each frame's contacts with feet.

    Parameters
    ----------
    settings : AnalyticsSettings
        ``gate_mm``, ``gate_growth_mm_s``, ``max_gate_mm``, ``keep_s``, ``hold_frames``,
        ``position_alpha``, ``facing``, ``min_confidence``, ``max_contacts``.
    """

    def __init__(self, settings: AnalyticsSettings) -> None:
        self._s = settings
        self._tracks: list[_Track] = []
        self._next_id = 1

    def update(
        self, frame: int, t_s: float, contacts: Sequence[Contact],
        place: Callable[[list[tuple[int, str | None, Contact]]],
                        list[tuple[float, float, float] | None]] | None = None,
    ) -> tuple[tuple[FootState, ...], tuple[TrackedContact, ...]]:
        """Feed one frame. Returns the feet to show and this frame's contacts with their foot ids.

        ``place``, when given, gets this frame's (foot id, side, contact) once feet and sides
        are known and returns where each contact is (X, Y, Z): a contact placed again under its
        foot's own length, or None for one that this places off the mat (no foot: left out as
        if not seen). Feet are matched on the contacts as measured; what is shown and what the
        landings see is the placed position."""
        s = self._s
        kept = [c for c in contacts if c.confidence >= s.min_confidence][: s.max_contacts]
        # a foot seen in a single frame is more likely noise: it is forgotten sooner
        self._tracks = [
            tr
            for tr in self._tracks
            if t_s - tr.last_t <= s.keep_s and (tr.hits > 1 or frame - tr.last_frame <= s.hold_frames)
        ]
        tracks = self._tracks
        cost = [[math.hypot(c.x_mm - tr.x, c.y_mm - tr.y) for c in kept] for tr in tracks]
        gate = [min(s.max_gate_mm, s.gate_mm + s.gate_growth_mm_s * (t_s - tr.last_t)) for tr in tracks]
        matches = assign(cost, gate) if kept and tracks else []
        matched_contact: dict[int, _Track] = {}
        for i, j in matches:
            matched_contact[j] = tracks[i]
        seen: list[tuple[_Track, Contact]] = []
        fresh: set[int] = set()
        before: dict[int, tuple[float, float, int]] = {}
        for j, c in enumerate(kept):
            tr = matched_contact.get(j)
            if tr is None:
                tr = _Track(self._next_id, c.x_mm, c.y_mm, c.x_mm, c.y_mm, c.z_mm, frame, t_s)
                self._next_id += 1
                self._tracks.append(tr)
                fresh.add(tr.id)
            else:
                before[tr.id] = (tr.x, tr.y, tr.hits)
                tr.hits += 1
                tr.x, tr.y = c.x_mm, c.y_mm  # the gate follows the contact as measured
            seen.append((tr, c))
        self._assign_sides([tr for tr, _ in seen])
        where = (place([(tr.id, tr.side, c) for tr, c in seen]) if place is not None
                 else [(c.x_mm, c.y_mm, c.z_mm) for _, c in seen])
        placed = [p for p in where if p is not None]
        if len(placed) < len(seen):
            for tr, _ in (tc for tc, p in zip(seen, where, strict=True) if p is None):
                # Placed off the mat: no foot, as if not seen (its track neither begun nor moved).
                if tr.id in fresh:
                    self._tracks.remove(tr)
                else:
                    tr.x, tr.y, tr.hits = before[tr.id]
            seen = [tc for tc, p in zip(seen, where, strict=True) if p is not None]
        for (tr, c), (px, py, pz) in zip(seen, placed, strict=True):
            if tr.id in fresh:
                tr.sx, tr.sy = px, py
            else:
                a = s.position_alpha if tr.last_frame == frame - 1 else 1.0
                tr.sx += a * (px - tr.sx)
                tr.sy += a * (py - tr.sy)
            tr.z = pz
            tr.last_frame = frame
            tr.last_t = t_s
        feet = []
        for tr in self._tracks:  # in id order: ids grow as tracks are appended
            if tr.last_frame == frame:
                feet.append(FootState(tr.id, tr.side, tr.sx, tr.sy, tr.z, True))
            elif frame - tr.last_frame <= s.hold_frames:
                feet.append(FootState(tr.id, tr.side, tr.sx, tr.sy, 0.0, False))
        tracked = tuple([TrackedContact(tr.id, tr.side, px, py, pz, c.confidence)
                         for (tr, c), (px, py, pz) in zip(seen, placed, strict=True)])
        return tuple(feet), tracked

    def _assign_sides(self, seen: list[_Track]) -> None:
        facing = self._s.facing
        if len(seen) == 2:  # the usual two feet: what the sort below gives, without it
            a, b = seen
            if lateral(b.x, b.y, facing) < lateral(a.x, a.y, facing):
                a, b = b, a
            a.side, b.side = "left", "right"
        elif len(seen) > 2:
            ordered = sorted(seen, key=lambda tr: lateral(tr.x, tr.y, facing))
            ordered[0].side = "left"
            ordered[-1].side = "right"
            for tr in ordered[1:-1]:
                tr.side = None
        elif len(seen) == 1 and seen[0].side is None:
            others = [tr.side for tr in self._tracks if tr is not seen[0] and tr.side is not None]
            if len(others) == 1:
                seen[0].side = "right" if others[0] == "left" else "left"
