"""The estimator's modes, one strategy each: how a frame's shadows are found and measured, and
how a measurement becomes X, Y, Z. The Estimator (estimator.pipeline) checks frames, chains a
mode's stages and times them; it never asks which mode it runs.

- ``DefaultMode``: the shadow finder (estimator.shadow) inside a mat region found once, outline
  rays back-projected onto the mat plane of the calibrated pose (estimator.backprojection).
- ``PaperMode``: the I3D-FCE paper's chain (estimator.paper) up to (x', y', z'), then its linear
  corrections (Eq. 6-8).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import accumulate
from typing import Any, Protocol

import cv2
import numpy as np

from estimator.backprojection import (locate_contacts, plane_map,
                                      rotation_matrix, shapes_on_plane)
from estimator.camera import CameraModel
from estimator.contact import Ellipse, PlaneShape
from estimator.correction import Correction, paper_depth, paper_planar
from estimator.depth import DepthModel, on_mat
from estimator.ellipse import image_ellipse
from estimator.paper import PaperContact, PaperMeasurer
from estimator.settings import EstimatorSettings
from estimator.shadow import Blobs, MatRegion, Shadow, ShadowFinder, find_mat_region


@dataclass(frozen=True, slots=True)
class Measurement:
    """One shadow before the correction: the image ellipse, area, confidence and either the
    outline's camera rays ``rays (M, 3)`` (default) or ``prime = (x', y', z')`` (paper)."""

    ellipse: Ellipse
    area_px: float
    confidence: float
    rays: np.ndarray | None = None
    prime: tuple[float, float, float] | None = None


Found = tuple[Ellipse, float, float]  # image ellipse, area in pixels, confidence


class StageClock:
    """Times the stages of a chain: ``lap(name)`` charges the time since the previous lap (or
    the clock's creation) to ``name``; ``ns`` keeps the stages in the order they ran."""

    __slots__ = ("ns", "_t")

    def __init__(self) -> None:
        self.ns: dict[str, int] = {}
        self._t = time.perf_counter_ns()

    def lap(self, name: str) -> None:
        t = time.perf_counter_ns()
        self.ns[name] = self.ns.get(name, 0) + t - self._t
        self._t = t


_NO_CLOCK_NAMES: dict[str, int] = {}


class _NoClock:
    """A clock that times nothing (callers that do not ask for stage times)."""

    __slots__ = ()
    ns = _NO_CLOCK_NAMES

    def lap(self, name: str) -> None:
        pass


NO_CLOCK = _NoClock()


class Mode(Protocol):
    """One estimator mode for one camera, correction and settings (it may keep state between
    frames of one stream: not thread-safe)."""

    def detect(self, frame_bgr: np.ndarray, clock: StageClock | _NoClock = NO_CLOCK) -> Sequence[Any]:
        """The per-frame path's first stages: the frame's shadows, largest first, in the mode's
        own form (the frame is checked already); each stage a lap of ``clock``."""
        ...

    def found(self, detected: Sequence[Any]) -> list[Found]:
        """Ellipse, area and confidence of each detected shadow."""
        ...

    def locate_detected(self, detected: Sequence[Any], contact_size_mm: float,
                        clock: StageClock | _NoClock = NO_CLOCK) -> tuple[np.ndarray, list[PlaneShape | None]]:
        """The per-frame path's last stages: ``(F, 3)`` X, Y, Z for contacts of real size
        ``contact_size_mm`` (NaN rows where it fails) and each contact's shape on the mat plane
        (None where the mode has none); each stage a lap of ``clock``."""
        ...

    @property
    def depth_model(self) -> DepthModel | None:
        """What places a contact under another contact length (None: the mode cannot)."""
        ...

    def measure(self, frame_bgr: np.ndarray) -> tuple[Measurement, ...]:
        """The shadows before the correction (what a correction is fitted on)."""
        ...

    def locate_all(self, ms: Sequence[Measurement]) -> np.ndarray:
        """``(F, 3)`` X, Y, Z of measurements under this mode's correction."""
        ...

    def rebuilt(self, correction: Correction, settings: EstimatorSettings) -> Mode:
        """A fresh mode for another contact size or settings, sharing what does not depend on
        them (the default mode's plane map depends on the pose only)."""
        ...


_NAN_XYZ = (math.nan, math.nan, math.nan)

# A contact's centre lies on the fabric: within the resting outline seen (shrunk by the rim margin)
# plus this share, for a toe at the rim whose centroid the penumbra pushes out.
MAT_REACH_FACTOR = 1.1


# A mat region's refresh due while a shadow touches the rim waits for a frame without, at most
# this many frames (half a second at 90 fps: a press's contact lasts ~0.2-0.4 s); then it is found
# on every frame until one is kept, as without the wait.
REFRESH_WAIT_FRAMES = 45


class DefaultMode:
    """Calibrated back-projection: shadows relative to the lit mat, outlines onto the mat plane."""

    def __init__(self, camera: CameraModel, correction: Correction, settings: EstimatorSettings, *,
                 plane: np.ndarray | None = None) -> None:
        self.camera = camera
        self.settings = settings
        self.correction = correction
        self.pose = correction.mat_pose()
        self.size = correction.size_model()
        self.rotation = rotation_matrix(self.pose.rotvec)
        self._depth = correction.depth_model()
        # Built here (~0.1 s), not on the first contact, which must not come late.
        self.plane = plane_map(camera, self.rotation) if plane is None else plane
        self._region: MatRegion | None = None
        self._finder: ShadowFinder | None = None
        self._frames_since_region = 0
        self._previous: tuple[MatRegion | None, ShadowFinder | None, Blobs | None] | None = None
        self._reach: tuple[MatRegion, float, float] | None = None
        # The camera's valid field, when it does not cover the whole frame (a narrower lens, or
        # a calibration that reached only so far): the mat region stops at its edge.
        field_mask = camera.field_mask()
        self._field = None if field_mask.all() else field_mask

    @property
    def depth_model(self) -> DepthModel | None:
        return self._depth  # the one that places this mode's contacts (locate_detected)

    def rebuilt(self, correction: Correction, settings: EstimatorSettings) -> DefaultMode:
        same_pose = correction.mat_pose().rotvec == self.pose.rotvec
        return DefaultMode(self.camera, correction, settings, plane=self.plane if same_pose else None)

    def _shadow_finder(self, frame: np.ndarray) -> tuple[ShadowFinder | None, Blobs | None]:
        """This frame's finder, and its blobs when they were needed to choose it."""
        self._previous = None
        blobs = None
        late = self._frames_since_region - self.settings.mat_refresh_frames
        due = self._finder is None or late >= 0
        if due and self._finder is not None and late < REFRESH_WAIT_FRAMES:
            # A region found while a press reaches the rim is not kept (detect): while the
            # current region sees a shadow at its rim the new one would hold the press too, so
            # the refresh (~3-5 ms here; else one on every such frame, and a press lasts tens)
            # waits for a frame without, for a while (a bumped camera's region may see one on
            # every frame).
            blobs = self._finder.blobs(frame)
            due = not self._finder.rim_shadow
        if due:
            region = find_mat_region(frame, self.settings.shadow.rim_margin_px, self._field)
            self._frames_since_region = 0
            if region.empty:
                self._finder, blobs = None, None
            elif self._region is None or region.box != self._region.box or not np.array_equal(
                    region.mask, self._region.mask):
                self._previous = (self._region, self._finder, blobs)
                self._region = region
                self._finder, blobs = ShadowFinder(region, self.settings.shadow), None
        self._frames_since_region += 1
        return self._finder, blobs

    def detect(self, frame_bgr: np.ndarray, clock: StageClock | _NoClock = NO_CLOCK) -> list[Shadow]:
        finder, blobs = self._shadow_finder(frame_bgr)
        clock.lap("region")
        if finder is not None and blobs is None:
            blobs = finder.blobs(frame_bgr)
        if finder is not None and self._previous is not None and finder.rim_shadow:
            # A region found while a press reaches the rim holds the fabric it pulls beyond the
            # resting outline (kept for mat_refresh_frames, the frame and bungees there would be
            # contacts once the mat is back at rest): keep the previous region, if any, and find
            # it again on the next frame, until one has no shadow at the rim.
            old_region, old_finder, old_blobs = self._previous
            self._frames_since_region = self.settings.mat_refresh_frames
            if old_finder is not None:
                self._region, self._finder = old_region, old_finder
                finder = old_finder
                blobs = old_blobs if old_blobs is not None else finder.blobs(frame_bgr)
        clock.lap("blobs")
        shadows = finder.edges(frame_bgr, blobs) if finder is not None and blobs is not None else []
        clock.lap("edges")
        return shadows

    def found(self, detected: Sequence[Shadow]) -> list[Found]:
        return [(image_ellipse(*s.ellipse), s.area_px, s.confidence) for s in detected]

    def _mat_reach_mm(self) -> float:
        """How far from the mat's centre a contact can be: the resting mat's outline as seen
        (its farthest point on the plane under the pose) times MAT_REACH_FACTOR; inf without a
        region. A foot is on the fabric, inside its fixed rim, however deep it presses; a small
        blob in the band beyond the rim (frame, bungees) located there lands 400-2000 mm out."""
        region = self._region
        if region is None or region.empty:
            return math.inf
        if self._reach is None or self._reach[0] is not region:
            contours, _ = cv2.findContours(region.mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            pts = np.concatenate([c.reshape(-1, 2) for c in contours]) + np.array(region.box[:2])
            uv = self.plane[pts[:, 1], pts[:, 0]].astype(np.float64)
            xy = uv * self.pose.mat_distance_mm + np.array(self.pose.offset_mm)
            r = np.hypot(xy[:, 0], xy[:, 1])
            r = r[np.isfinite(r)]
            rest = np.hypot(uv[:, 0], uv[:, 1])
            rest = rest[np.isfinite(rest)]
            self._reach = (region, float(r.max()) * MAT_REACH_FACTOR if r.size else math.inf,
                           float(np.median(rest)) if rest.size else math.inf)
        return self._reach[1]

    def _rest_rim(self) -> float:
        """The resting mat's outline's distance from the axis on the plane z = 1 (its median;
        inf without a region): an outline's end beyond it is the deflected mat's silhouette
        or fabric pulled past the rim, not a smooth end of the sole (``end_vertex``)."""
        self._mat_reach_mm()
        return math.inf if self._reach is None else self._reach[2]

    def locate_detected(self, detected: Sequence[Shadow], contact_size_mm: float,
                        clock: StageClock | _NoClock = NO_CLOCK) -> tuple[np.ndarray, list[PlaneShape | None]]:
        # The outline points looked up in the plane map of the pose (built once) instead of
        # unprojected frame by frame: the same geometry as measure() then locate_all().
        if not detected:
            return np.zeros((0, 3)), []
        outlines, sizes = _outlines(detected)
        plane = cv2.remap(self.plane, outlines.reshape(-1, 1, 2), None, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=(np.nan, np.nan))
        pts = plane.reshape(-1, 2).astype(np.float64)
        clock.lap("plane")
        shapes = shapes_on_plane(pts, np.isfinite(pts[:, 0]), [0, *accumulate(sizes[:-1])],
                                 self._rest_rim())
        n = len(sizes)
        width = shapes.width if shapes.width is not None else np.full(n, np.nan)
        ends = shapes.ends if shapes.ends is not None else np.full((n, 2), np.nan)
        reach = self._mat_reach_mm()
        planes = [PlaneShape(u, v, length, w, axis, (e0, e1), reach) if ok else None
                  for (u, v), length, w, axis, (e0, e1), ok in zip(
                      shapes.centre.tolist(), shapes.length.tolist(), width.tolist(),
                      shapes.axis_rad.tolist(), ends.tolist(), shapes.ok.tolist(), strict=True)]
        clock.lap("shapes")
        # Each contact placed by the depth model, the geometry that places it again under a
        # learned length (contacts_from_shapes in Python floats: a frame's few contacts cost
        # less so than a dozen numpy calls); off the mat, no foot.
        xyz = []
        for plane in planes:
            if plane is not None and plane.length > 1e-12:
                x, y, z = self._depth.locate(plane, contact_size_mm)
                xyz.append((x, y, z) if on_mat(x, y, reach) else _NAN_XYZ)
            else:
                xyz.append(_NAN_XYZ)
        return np.array(xyz, dtype=np.float64), planes

    def measure(self, frame_bgr: np.ndarray) -> tuple[Measurement, ...]:
        shadows = self.detect(frame_bgr)
        if not shadows:
            return ()
        # One unprojection for every outline of the frame (its cost is per call, not per point).
        outlines, sizes = _outlines(shadows)
        rays = self.camera.unproject(outlines)
        ends = list(accumulate(sizes))
        return tuple(Measurement(image_ellipse(*s.ellipse), s.area_px, s.confidence,
                                 rays=rays[end - size : end])
                     for s, size, end in zip(shadows, sizes, ends, strict=True))

    def locate_all(self, ms: Sequence[Measurement]) -> np.ndarray:
        if not ms:
            return np.zeros((0, 3))
        rays = np.concatenate([m.rays for m in ms])
        starts = np.array([0, *accumulate(m.rays.shape[0] for m in ms[:-1])], dtype=np.int64)
        xyz, _ = locate_contacts(rays, starts, self.pose, self.rotation)
        return xyz


class PaperMode:
    """The paper's method: its measurement chain, then Eq. (6)-(8)."""

    def __init__(self, camera: CameraModel, correction: Correction, settings: EstimatorSettings) -> None:
        self.camera = camera
        self.coefficients = correction.coefficients
        self.measurer = PaperMeasurer(camera, correction.mat_distance_mm, correction.contact_size_mm,
                                      gain=settings.paper_gain, min_area_px=settings.paper_min_area_px,
                                      undistort=settings.paper_undistort,
                                      max_contacts=settings.shadow.max_contacts)

    depth_model = None  # its contacts carry no plane shape

    def rebuilt(self, correction: Correction, settings: EstimatorSettings) -> PaperMode:
        return PaperMode(self.camera, correction, settings)

    def detect(self, frame_bgr: np.ndarray, clock: StageClock | _NoClock = NO_CLOCK) -> list[PaperContact]:
        dst = self.measurer.masks(frame_bgr)
        clock.lap("masks")
        found = self.measurer.contacts_of_mask(dst)
        clock.lap("outlines")
        return found

    def found(self, detected: Sequence[PaperContact]) -> list[Found]:
        return [(c.ellipse, c.area_px, c.confidence) for c in detected]

    def locate_detected(self, detected: Sequence[PaperContact], contact_size_mm: float,
                        clock: StageClock | _NoClock = NO_CLOCK) -> tuple[np.ndarray, list[PlaneShape | None]]:
        # Eq. (5) with this contact's L: z' = Z * l / L (what the measurer computes with its own).
        d = self.measurer.mat_distance_mm
        xyz = self._locate_primes([(x, y, d * c.length_mm / contact_size_mm)
                                   for c in detected for x, y in (c.prime[:2],)])
        clock.lap("primes")
        return xyz, [None] * len(detected)

    def measure(self, frame_bgr: np.ndarray) -> tuple[Measurement, ...]:
        return tuple(Measurement(c.ellipse, c.area_px, c.confidence, prime=c.prime)
                     for c in self.detect(frame_bgr))

    def locate_all(self, ms: Sequence[Measurement]) -> np.ndarray:
        return self._locate_primes([m.prime for m in ms])

    def _locate_primes(self, primes: list[Any]) -> np.ndarray:
        if not primes:
            return np.zeros((0, 3))
        prime = np.array(primes, dtype=np.float64)
        # Eq. (5) with this mode's L (the measurer was built with it), then Eq. (6)-(8).
        z_hat = paper_depth(self.coefficients, prime[:, 2])
        x, y = paper_planar(self.coefficients, prime[:, 0], prime[:, 1], z_hat)
        return np.stack([x, y, z_hat], axis=1)


# The mode of each correction method: its constructor takes (camera, correction, settings).
MODES: dict[str, Callable[[CameraModel, Correction, EstimatorSettings], Mode]] = {
    "default": DefaultMode, "paper": PaperMode,
}


def _outlines(shadows: Sequence[Shadow]) -> tuple[np.ndarray, list[int]]:
    """Every outline of a frame in one ``(M, 2)`` array (one call per frame downstream, not per
    shadow) and the number of points of each."""
    sizes = [s.outline.shape[0] for s in shadows]
    points = np.concatenate([s.outline for s in shadows]) if len(shadows) > 1 else shadows[0].outline
    return points, sizes
