"""What the analyzer tells about each frame: the tracked feet and the landings it confirmed."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


@dataclass(frozen=True, slots=True)
class FootState:
    """One tracked foot in one frame.

    ``id`` is stable while the foot is seen again within ``keep_s`` (through drop-outs and
    flights); ``side`` is "left", "right" or None (not known: never seen beside the other foot).
    ``in_contact`` is False during a brief drop-out: the foot is then shown at its last position
    with ``z_mm`` 0.
    """

    id: int
    side: str | None
    x_mm: float
    y_mm: float
    z_mm: float
    in_contact: bool

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class Landing:
    """One landing: the instant of maximum mat deflection of a contact phase after a flight.

    ``t_s`` is the sub-frame time of the peak (parabola through the three samples around it),
    ``frame`` the integer frame of the deepest sample. ``contact_time_s`` is the ground contact
    that launched the jump which ends in this landing (touchdown to take-off of the previous
    contact phase), ``flight_time_s`` that jump's flight, ``jump_height_mm`` = g t^2 / 8 of it,
    ``rsi`` = jump height (m) / contact time (s). None where not measured (the stream began inside
    that contact). ``flight_measured`` is False when the stream had a hole (dropped or lost frames)
    in that flight long enough to hide a contact phase (``max_flight_gap_s``): the landing still
    counts, but its flight time, jump height, RSI and intensity are then None.
    ``intensity_met`` is this jump's intensity in METs: the session's intensity formula over the
    jump's own cycle (its energy g h / efficiency spent in launching contact + flight); None where
    the height or the contact time is not known. ``jump_index`` counts landings from 1. ``foot_ids`` and ``sides`` name the feet
    (left first); ``left_depth_mm`` / ``right_depth_mm`` the peak depth under each known side.
    ``peak_measured`` is False when the estimator lost the feet at the bottom: the time and frame
    are then predicted from the bounce before (touchdown + half its contact time) and
    ``depth_mm`` is the deepest measured, a lower bound.
    """

    t_s: float
    frame: int
    x_mm: float
    y_mm: float
    depth_mm: float
    feet: int
    foot_ids: tuple[int, ...]
    contact_time_s: float | None
    flight_time_s: float | None
    jump_height_mm: float | None
    rsi: float | None
    jump_index: int
    sides: tuple[str | None, ...] = ()
    left_depth_mm: float | None = None
    right_depth_mm: float | None = None
    touchdown_t_s: float | None = None
    emitted_frame: int | None = None
    peak_measured: bool = True
    flight_measured: bool = True
    intensity_met: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: _plain(v) for k, v in asdict(self).items()}


@dataclass(frozen=True, slots=True)
class AnalyticsUpdate:
    """The analyzer's answer to one frame: the feet now, and the landings confirmed this frame
    (usually none; a landing appears once, 1..N frames after its peak)."""

    feet: tuple[FootState, ...]
    landings: tuple[Landing, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"feet": [f.to_dict() for f in self.feet], "landings": [x.to_dict() for x in self.landings]}
