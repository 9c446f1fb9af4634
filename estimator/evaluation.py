"""Accuracy of estimated contacts against truth, in the form of the paper's Tables I-III.

Pure functions over arrays. Definitions (Section III-B of the paper, eq. 9):

- Per-axis RMSE over frames: ``sqrt(mean(e_x^2))`` and likewise for Y and Z.
- **3-D** RMSE: ``sqrt(mean(e_x^2 + e_y^2 + e_z^2))``, the root-mean-square Euclidean error of
  eq. (9). This is the figure our targets are stated in.
- **XYZ (paper tables)**: ``sqrt(mean(e_x^2 + e_y^2 + e_z^2) / 3)`` = 3-D / sqrt(3), the RMSE of all
  axis errors pooled. The paper's "X-Y-Z" column cannot be the Euclidean error (Table III row 90 mm
  gives X 3.23, Y 1.95, Z 3.43 but X-Y-Z 3.37 < sqrt(3.23^2 + 1.95^2 + 3.43^2) = 5.10, and an
  average of Euclidean RMSEs is never below the Euclidean of the averages); it is consistent with
  this pooled figure, so paper numbers are compared against this column.
- A 3-D reference position is a cluster of truth points within ``reference_tolerance_mm`` of
  each other. Table I lists per-reference RMSE, then min / max / average over references.
  Tables II and III average the per-reference RMSE over the references whose planar distance
  (resp. depth) rounds to the same step, as the paper's "average RMSE" does.
- Matching: in each frame, truth contacts and estimated contacts are paired greedily by planar
  distance (nearest pair first). A truth contact left unpaired is a miss; an estimate left
  unpaired is an extra (reported, not part of the RMSE).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class AxisRmse:
    """RMSE in mm along X, Y, Z, the 3-D Euclidean RMSE and the paper tables' pooled XYZ (NaN: no data)."""

    x: float
    y: float
    z: float
    d3: float
    xyz: float


@dataclass(frozen=True, slots=True)
class ReferenceRow:
    """One 3-D reference position (Table I row): where it is, how many truth frames, misses, RMSE, bias."""

    x_mm: float
    y_mm: float
    z_mm: float
    planar_mm: float
    frames: int
    misses: int
    rmse: AxisRmse
    bias_x_mm: float
    bias_y_mm: float
    bias_z_mm: float


@dataclass(frozen=True, slots=True)
class GroupRow:
    """A Table II / III row: the bin's value (mm), how many references fall in it, their mean RMSE."""

    value_mm: float
    references: int
    rmse: AxisRmse


@dataclass(frozen=True, slots=True)
class Evaluation:
    """Everything ``evaluate`` reports. ``summary`` maps "min" / "max" / "average" to Table I's last rows."""

    references: tuple[ReferenceRow, ...]
    summary: dict[str, AxisRmse]
    by_distance: tuple[GroupRow, ...]
    by_depth: tuple[GroupRow, ...]
    pooled: AxisRmse
    truth_contacts: int
    misses: int
    extras: int
    miss_rate: float

    def to_dict(self) -> dict:
        """Plain JSON-ready dict (NaN becomes None)."""
        return _nan_to_none(asdict(self))


def _nan_to_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _nan_to_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_nan_to_none(v) for v in value]
    return value


NAN_RMSE = AxisRmse(math.nan, math.nan, math.nan, math.nan, math.nan)


def rmse_axes(errors: np.ndarray) -> AxisRmse:
    """RMSE of (N, 3) error vectors (rows with NaN are ignored); all NaN when no row remains."""
    errors = np.asarray(errors, dtype=np.float64).reshape(-1, 3)
    errors = errors[np.all(np.isfinite(errors), axis=1)]
    if len(errors) == 0:
        return NAN_RMSE
    ms = np.mean(errors**2, axis=0)
    d3 = float(np.sqrt(ms.sum()))
    return AxisRmse(float(np.sqrt(ms[0])), float(np.sqrt(ms[1])), float(np.sqrt(ms[2])), d3, d3 / math.sqrt(3.0))


def match_contacts(
    truth_frames: np.ndarray,
    truth_xyz: np.ndarray,
    est_frames: np.ndarray,
    est_xyz: np.ndarray,
) -> tuple[np.ndarray, int]:
    """Pair estimates with truth contacts frame by frame (nearest planar pair first).

    Parameters
    ----------
    truth_frames : (M,) int frame of each truth row.
    truth_xyz : (M, 3) truth contacts; a NaN row means "no contact in this frame".
    est_frames : (K,) int frame of each estimate row.
    est_xyz : (K, 3) estimates; a NaN row means "no contact found in this frame".

    Returns
    -------
    matched : (M, 3) the estimate paired with each truth row, NaN where missed or where the truth
        row is "no contact".
    extras : number of estimates paired with no truth contact.
    """
    truth_frames = np.asarray(truth_frames, dtype=np.int64).reshape(-1)
    truth_xyz = np.asarray(truth_xyz, dtype=np.float64).reshape(-1, 3)
    est_frames = np.asarray(est_frames, dtype=np.int64).reshape(-1)
    est_xyz = np.asarray(est_xyz, dtype=np.float64).reshape(-1, 3)
    if len(truth_frames) != len(truth_xyz) or len(est_frames) != len(est_xyz):
        raise ValueError("frames and xyz arrays must have the same length")
    truth_by_frame: dict[int, list[int]] = defaultdict(list)
    for i in np.flatnonzero(np.all(np.isfinite(truth_xyz), axis=1)):
        truth_by_frame[int(truth_frames[i])].append(int(i))
    est_by_frame: dict[int, list[int]] = defaultdict(list)
    for j in np.flatnonzero(np.all(np.isfinite(est_xyz), axis=1)):
        est_by_frame[int(est_frames[j])].append(int(j))
    matched = np.full_like(truth_xyz, np.nan)
    extras = 0
    for frame in set(truth_by_frame) | set(est_by_frame):
        t_idx = truth_by_frame.get(frame, [])
        e_idx = est_by_frame.get(frame, [])
        if t_idx and e_idx:
            d = np.linalg.norm(truth_xyz[t_idx, None, :2] - est_xyz[None, e_idx, :2], axis=2)
            free_t, free_e = set(range(len(t_idx))), set(range(len(e_idx)))
            for flat in np.argsort(d, axis=None, kind="stable"):
                a, b = divmod(int(flat), len(e_idx))
                if a in free_t and b in free_e:
                    matched[t_idx[a]] = est_xyz[e_idx[b]]
                    free_t.discard(a)
                    free_e.discard(b)
                    if not free_t or not free_e:
                        break
            extras += len(free_e)
        else:
            extras += len(e_idx)
    return matched, extras


def group_references(truth_xyz: np.ndarray, tolerance_mm: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """Cluster truth points into 3-D reference positions.

    A point joins the first reference whose first point lies within ``tolerance_mm`` (3-D),
    else it starts a new one. Returns ((M,) int label, -1 for "no contact" rows; (R, 3) mean
    position of each reference).
    """
    if not tolerance_mm > 0:
        raise ValueError(f"tolerance_mm must be > 0, got {tolerance_mm}")
    truth_xyz = np.asarray(truth_xyz, dtype=np.float64).reshape(-1, 3)
    labels = np.full(len(truth_xyz), -1, dtype=np.int64)
    seeds: list[np.ndarray] = []
    for i, p in enumerate(truth_xyz):
        if not np.all(np.isfinite(p)):
            continue
        if seeds:
            dist = np.linalg.norm(np.asarray(seeds) - p, axis=1)
            k = int(np.argmin(dist))
            if dist[k] <= tolerance_mm:
                labels[i] = k
                continue
        labels[i] = len(seeds)
        seeds.append(p)
    centres = np.array([truth_xyz[labels == k].mean(axis=0) for k in range(len(seeds))]).reshape(-1, 3)
    return labels, centres


def _mean_rows(rows: list[AxisRmse]) -> AxisRmse:
    if not rows:
        return NAN_RMSE
    a = np.array([[r.x, r.y, r.z, r.d3, r.xyz] for r in rows], dtype=np.float64)
    if np.all(np.isnan(a)):
        return NAN_RMSE
    return AxisRmse(*(float(v) for v in np.nanmean(a, axis=0)))


def _reduce_rows(rows: list[AxisRmse], fn) -> AxisRmse:
    a = np.array([[r.x, r.y, r.z, r.d3, r.xyz] for r in rows], dtype=np.float64).reshape(-1, 5)
    if len(a) == 0 or np.all(np.isnan(a)):
        return NAN_RMSE
    return AxisRmse(*(float(v) for v in fn(a, axis=0)))


def _grouped(refs: tuple[ReferenceRow, ...], key, step: float) -> tuple[GroupRow, ...]:
    bins: dict[float, list[AxisRmse]] = defaultdict(list)
    for r in refs:
        bins[float(round(key(r) / step) * step)].append(r.rmse)
    return tuple(GroupRow(v + 0.0, len(rows), _mean_rows(rows)) for v, rows in sorted(bins.items()))


def evaluate(
    truth_frames: np.ndarray,
    truth_xyz: np.ndarray,
    est_frames: np.ndarray,
    est_xyz: np.ndarray,
    *,
    reference_tolerance_mm: float = 5.0,
    distance_step_mm: float = 50.0,
    depth_step_mm: float = 10.0,
) -> Evaluation:
    """Tables I-III and the miss rate of estimates against truth (arrays as in ``match_contacts``)."""
    if not distance_step_mm > 0 or not depth_step_mm > 0:
        raise ValueError(f"steps must be > 0, got {distance_step_mm}, {depth_step_mm}")
    truth_xyz = np.asarray(truth_xyz, dtype=np.float64).reshape(-1, 3)
    matched, extras = match_contacts(truth_frames, truth_xyz, est_frames, est_xyz)
    labels, centres = group_references(truth_xyz, reference_tolerance_mm)
    errors = matched - truth_xyz
    refs = []
    for k, c in enumerate(centres):
        member = labels == k
        e = errors[member]
        hit = np.all(np.isfinite(e), axis=1)
        bias = e[hit].mean(axis=0) if hit.any() else np.full(3, np.nan)
        refs.append(
            ReferenceRow(
                float(c[0]), float(c[1]), float(c[2]), float(np.hypot(c[0], c[1])),
                int(member.sum()), int((~hit).sum()), rmse_axes(e),
                float(bias[0]), float(bias[1]), float(bias[2]),
            )
        )
    refs_sorted = tuple(sorted(refs, key=lambda r: (round(r.planar_mm, 1), math.atan2(r.y_mm, r.x_mm), r.z_mm)))
    rows = [r.rmse for r in refs_sorted]
    summary = {
        "min": _reduce_rows(rows, np.nanmin),
        "max": _reduce_rows(rows, np.nanmax),
        "average": _mean_rows(rows),
    }
    contacts = int((labels >= 0).sum())
    misses = int(sum(r.misses for r in refs_sorted))
    return Evaluation(
        references=refs_sorted,
        summary=summary,
        by_distance=_grouped(refs_sorted, lambda r: r.planar_mm, distance_step_mm),
        by_depth=_grouped(refs_sorted, lambda r: r.z_mm, depth_step_mm),
        pooled=rmse_axes(errors[labels >= 0]),
        truth_contacts=contacts,
        misses=misses,
        extras=int(extras),
        miss_rate=(misses / contacts) if contacts else math.nan,
    )
