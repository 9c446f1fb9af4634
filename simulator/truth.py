"""Per-frame and per-landing truth of a simulated session.

Conventions (docs/simulator.md): a foot's (x, y) is the centroid of its sole outline, z the mat
deflection under it (0 when not in contact). A *contact phase* is a maximal run of frames in which
at least one foot is on the mat; a *landing* is a contact phase that starts after a flight (a
frame with no foot on the mat), reported at the frame of maximum deflection of the phase (the
deepest foot); a two-foot landing is one landing. The first contact phase of a session (the
jumper starts standing) is not a landing; neither are steps while walking (a foot always stays down).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class FootTruth:
    """One foot in one frame (mm). ``height_mm``: the sole above the resting mat (0 in contact)."""

    foot: str
    x_mm: float
    y_mm: float
    z_mm: float
    in_contact: bool
    height_mm: float


@dataclass(frozen=True, slots=True)
class LandingTruth:
    """One landing. ``frame`` is the frame of maximum deflection; (x, y) the mean of the feet in
    contact there, ``depth_mm`` the deepest of them; ``feet`` how many feet were down there;
    ``contact_time_s`` and ``flight_time_s`` (the flight before it) counted in whole frames."""

    frame: int
    t_s: float
    x_mm: float
    y_mm: float
    depth_mm: float
    feet: int
    sides: str
    contact_start_frame: int
    contact_end_frame: int  # last frame of the contact phase
    contact_time_s: float
    flight_time_s: float
    jump_height_mm: float  # g * flight^2 / 8 of the flight before (the centre of mass's rise)


def contact_runs(frames: Sequence[Sequence[FootTruth]]) -> list[tuple[int, int]]:
    """(first, last) frame indices of each contact phase, in order."""
    runs = []
    start = None
    for i, feet in enumerate(frames):
        down = any(f.in_contact for f in feet)
        if down and start is None:
            start = i
        elif not down and start is not None:
            runs.append((start, i - 1))
            start = None
    if start is not None:
        runs.append((start, len(frames) - 1))
    return runs


def landings_from_frames(frames: Sequence[Sequence[FootTruth]], fps: float, *, complete_only: bool = True) -> list[LandingTruth]:
    """The landings of a session given each frame's feet. With ``complete_only`` a contact phase
    still running at the last frame is left out (its maximum may still come)."""
    out = []
    prev_end = -1
    for first, last in contact_runs(frames):
        flight_frames = first - prev_end - 1
        prev_end = last
        if first == 0:  # the session starts on the mat: no flight before, not a landing
            continue
        if complete_only and last == len(frames) - 1:
            break
        best, best_depth = first, -1.0
        for i in range(first, last + 1):
            d = max((f.z_mm for f in frames[i] if f.in_contact), default=-1.0)
            if d > best_depth:
                best, best_depth = i, d
        down = [f for f in frames[best] if f.in_contact]
        flight_s = flight_frames / fps
        out.append(
            LandingTruth(
                frame=best,
                t_s=best / fps,
                x_mm=sum(f.x_mm for f in down) / len(down),
                y_mm=sum(f.y_mm for f in down) / len(down),
                depth_mm=best_depth,
                feet=len(down),
                sides="+".join(f.foot for f in down),
                contact_start_frame=first,
                contact_end_frame=last,
                contact_time_s=(last - first + 1) / fps,
                flight_time_s=flight_s,
                jump_height_mm=9810.0 * flight_s**2 / 8.0,
            )
        )
    return out
