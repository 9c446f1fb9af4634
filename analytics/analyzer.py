"""The analytics entry point: one call per frame, the same online (server) and offline (video)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from analytics.events import AnalyticsUpdate
from analytics.feet import FootTracker, TrackedContact
from analytics.foot_length import FootLength, FootLengthLearner
from analytics.landings import LandingDetector
from analytics.settings import AnalyticsSettings
from estimator.contact import Contact
from estimator.depth import DepthModel


class JumpAnalyzer:
    """Feet and landings from the estimator's per-frame contacts.

    Parameters
    ----------
    fps : float
        Nominal frame rate of the source (> 0); used to check that ``t_s`` and ``frame`` agree
        only loosely (sources drop frames), and by consumers to convert frames to time.
    settings : AnalyticsSettings, optional
        Thresholds (defaults documented in docs/analytics.md).
    depth : DepthModel, optional
        The estimator's geometry (``Estimator.depth_model``). With it, each foot's length is
        learned from the stream (``analytics.foot_length``) and every contact that carries its
        plane shape is placed under its own foot's length; without it (the paper method, a
        replayed contact stream) contacts are taken as they come.
    foot_length_mm : float, optional
        The prior length: the user's typed foot length (``typed``) or the configured default.

    Notes
    -----
    Call :meth:`update` once per processed frame, in order, including frames without contacts
    (an empty sequence). A landing is returned once, in the update of the frame that confirms it,
    at most ``settings.max_delay_frames`` frames after its peak.
    """

    def __init__(self, fps: float, settings: AnalyticsSettings | None = None, *,
                 depth: DepthModel | None = None, foot_length_mm: float | None = None,
                 typed: bool = False) -> None:
        if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps: {fps!r} must be a positive number")
        self.fps = float(fps)
        self.settings = settings or AnalyticsSettings()
        self._feet = FootTracker(self.settings)
        self._landings = LandingDetector(self.settings)
        self._last: tuple[int, float] | None = None
        self._learner: FootLengthLearner | None = None
        if depth is not None:
            if foot_length_mm is None:
                raise ValueError("JumpAnalyzer: a depth model needs a prior foot_length_mm")
            self._learner = FootLengthLearner(depth, self.fps, foot_length_mm, typed=typed,
                                              settings=self.settings)
        self._in_view = False
        self._t_s = 0.0
        self.last_contacts: tuple[TrackedContact, ...] = ()  # this frame's, placed, with foot ids

    @property
    def foot_lengths(self) -> tuple[FootLength, ...]:
        """Left, right and both feet's lengths (learned or prior); empty without a depth model."""
        return self._learner.estimates() if self._learner is not None else ()

    def _place(self, seen: list[tuple[int, str | None, Contact]]) -> list[tuple[float, float, float] | None]:
        learner = self._learner
        assert learner is not None
        learner.observe(self._t_s, [(i, side, c.plane, c.confidence) for i, side, c in seen],
                        self._in_view)
        out: list[tuple[float, float, float] | None] = []
        for foot_id, side, c in seen:
            if c.plane is None:
                out.append((c.x_mm, c.y_mm, c.z_mm))
                continue
            xyz = learner.place(foot_id, side, c.plane)  # None: off the mat under this length
            out.append(None if xyz is None else (xyz[0], xyz[1], max(xyz[2], 0.0)))
        return out

    @property
    def jump_count(self) -> int:
        """Landings emitted so far."""
        return self._landings.count

    def update(self, frame: int, t_s: float, contacts: Sequence[Contact]) -> AnalyticsUpdate:
        """Feed one frame.

        Parameters
        ----------
        frame : int
            Frame index from the source; strictly increasing (gaps are dropped frames).
        t_s : float
            Time of the frame in seconds; strictly increasing.
        contacts : sequence of Contact
            This frame's contacts, largest first; empty when nothing touches the mat.
        """
        if isinstance(frame, bool) or not isinstance(frame, int):
            raise ValueError(f"frame: {frame!r} is not an integer")
        if not isinstance(t_s, (int, float)) or not math.isfinite(t_s):
            raise ValueError(f"t_s: {t_s!r} is not a finite number")
        if self._last is not None and (frame <= self._last[0] or t_s <= self._last[1]):
            raise ValueError(f"frame {frame} at t_s {t_s}: not after frame {self._last[0]} at {self._last[1]}")
        for c in contacts:
            if not (math.isfinite(c.x_mm) and math.isfinite(c.y_mm) and math.isfinite(c.z_mm)):
                raise ValueError(f"frame {frame}: contact with a non-finite coordinate {c!r}")
        self._last = (frame, float(t_s))
        self._in_view, self._t_s = bool(contacts), float(t_s)
        place = self._place if self._learner is not None else None
        feet, tracked = self._feet.update(frame, float(t_s), contacts, place)
        self.last_contacts = tracked
        landings = self._landings.update(frame, float(t_s), tracked, in_view=bool(contacts))
        return AnalyticsUpdate(feet=feet, landings=landings)
