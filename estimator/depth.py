"""Depth from apparent size: how a contact's real length becomes the length its shadow shows,
and where a contact is for a given real length.

A flat contact of real length ``L`` at distance ``h`` from the lens (along the mat's normal)
shows on the plane z = 1 of the mat frame with length ``l = L_eff / h``: a central projection
cannot tell ``L`` at ``h`` from ``k L`` at ``k h``, so the depth ``Z = D - L_eff / l`` needs the
length. ``L_eff`` is the length of the 50 % edge of the shadow, which sits a fixed distance off
the true outline (lateral scatter in the fabric, the lens's blur): an additive length at the mat,
the same for a 100 mm jig and a 280 mm sole (``SizeModel.offset_mm``). Old correction files
carry a multiplicative ``scale`` instead (fitted on the jig, it does not carry over to a sole's
length); both are honoured.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimator.contact import PlaneShape


def on_mat(x_mm: float | np.ndarray, y_mm: float | np.ndarray,
           reach_mm: float | np.ndarray) -> bool | np.ndarray:
    """Whether a contact at (X, Y) is on the fabric: within the mat's reach from its centre (the
    estimator's bound, ``PlaneShape.mat_reach_mm``). A foot is on the fabric however deep it
    presses; the one test for a contact as located and as placed again under another length
    (a shadow at the rim inside the reach under a short length can be beyond it under a long one)."""
    return np.hypot(x_mm, y_mm) <= reach_mm


@dataclass(frozen=True, slots=True)
class SizeModel:
    """Effective (50 % edge) length of a contact of real length ``L``: ``scale * L + offset_mm``."""

    scale: float = 1.0
    offset_mm: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale > 0 and math.isfinite(self.offset_mm)):
            raise ValueError(f"SizeModel: scale must be > 0 and offset finite, got {self.scale!r}, {self.offset_mm!r}")

    def effective(self, length_mm: float) -> float:
        return self.scale * float(length_mm) + self.offset_mm

    def real(self, effective_mm: float) -> float:
        return (float(effective_mm) - self.offset_mm) / self.scale


@dataclass(frozen=True, slots=True)
class DepthModel:
    """Where a contact is, from its plane shape and a real contact length: the default mode's
    geometry (``estimator.backprojection.contacts_from_shapes``) for one contact, so that a
    contact measured once can be placed again under another (learned) foot length."""

    mat_distance_mm: float
    offset_mm: tuple[float, float]
    size: SizeModel

    def height_mm(self, plane: PlaneShape, length_mm: float) -> float:
        """Lens-to-contact distance ``h`` along the mat's normal."""
        return self.size.effective(length_mm) / plane.length

    def locate(self, plane: PlaneShape, length_mm: float) -> tuple[float, float, float]:
        """X, Y, Z (mm) of a contact of real length ``length_mm`` showing ``plane``; Z may come out
        negative (a length too long for what is seen), the caller clamps."""
        h = self.height_mm(plane, length_mm)
        return (plane.u * h + self.offset_mm[0], plane.v * h + self.offset_mm[1],
                self.mat_distance_mm - h)

    def length_at_rest(self, rest_plane_length: float) -> float:
        """The real length of a contact whose plane length at rest (Z = 0) is ``rest_plane_length``."""
        return self.size.real(rest_plane_length * self.mat_distance_mm)

    def plane_length_at_rest(self, length_mm: float) -> float:
        """The plane length at rest of a contact of real length ``length_mm``."""
        return self.size.effective(length_mm) / self.mat_distance_mm
