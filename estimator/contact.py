"""The estimator's output types, shared by every consumer (analytics, server, CLI).

Units and axes (see README): millimetres, origin at the mat centre at rest, X with the image
column, Y with the image row, Z the mat deflection at the contact (>= 0, toward the camera).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class Ellipse:
    """An ellipse in image pixels. ``major`` and ``minor`` are full axis lengths (not semi-axes);
    ``angle_deg`` is the direction of the major axis, counter-clockwise from the +column axis
    as seen in the image (rows down), in [0, 180)."""

    cx: float
    cy: float
    major: float
    minor: float
    angle_deg: float


@dataclass(frozen=True, slots=True)
class PlaneShape:
    """A contact's outline met with the plane z = 1 of the mat frame (lens at the origin, mounting
    rotation undone): area centroid ``(u, v)``, ``length`` along the principal axis (the size
    that gives depth) and ``width`` across it; ``axis_rad`` the axis's direction and ``ends`` how
    far the outline reaches from the centroid along +axis and -axis (a sole cut short at one end
    can be completed). Dimensionless (mm per mm of lens distance), but for ``mat_reach_mm``: how
    far from the mat's centre a contact can be on the mat seen in its frame (mm; inf when no mat
    was seen), the bound a placement under another length must keep too
    (``estimator.depth.on_mat``)."""

    u: float
    v: float
    length: float
    width: float
    axis_rad: float = 0.0
    ends: tuple[float, float] = (math.nan, math.nan)
    mat_reach_mm: float = math.inf


@dataclass(frozen=True, slots=True)
class Contact:
    """One foot (or jig) pressing on the mat in one frame. ``plane`` is the outline's shape on
    the mat frame's z = 1 plane (default mode only; None otherwise): with it the contact can be
    placed again under another contact length (``estimator.depth.DepthModel``)."""

    x_mm: float
    y_mm: float
    z_mm: float
    area_px: float
    confidence: float
    ellipse: Ellipse
    plane: PlaneShape | None = None


@dataclass(frozen=True, slots=True)
class FrameEstimate:
    """Everything the estimator says about one frame: the contacts, largest first (an empty tuple
    when no foot touches the mat), and how long each stage took, in nanoseconds."""

    contacts: tuple[Contact, ...]
    stage_ns: Mapping[str, int] = field(default_factory=dict)
