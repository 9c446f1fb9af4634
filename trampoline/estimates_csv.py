"""The estimates file written by ``trampoline estimate`` and read by ``trampoline evaluate``.

Header ``frame,x_mm,y_mm,z_mm`` then extra columns (area_px, confidence and the fitted ellipse in
pixels); one row per contact, largest first; a frame with no contact has one row with x, y, z
(and the extras) empty.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

import numpy as np

from estimator.contact import Contact
from trampoline.errors import InputError

BASE_COLUMNS = ("frame", "x_mm", "y_mm", "z_mm")
EXTRA_COLUMNS = ("area_px", "confidence", "ellipse_cx", "ellipse_cy", "ellipse_major", "ellipse_minor", "ellipse_angle_deg")
COLUMNS = BASE_COLUMNS + EXTRA_COLUMNS


class EstimatesWriter:
    """Streams rows to an open text file (so a long set never sits in memory)."""

    def __init__(self, handle: TextIO) -> None:
        self._out = csv.writer(handle, lineterminator="\n")
        self._out.writerow(COLUMNS)

    def write_frame(self, frame: int, contacts: Sequence[Contact]) -> None:
        if not contacts:
            self._out.writerow([frame] + [""] * (len(COLUMNS) - 1))
            return
        for c in contacts:
            e = c.ellipse
            self._out.writerow(
                [frame, f"{c.x_mm:.3f}", f"{c.y_mm:.3f}", f"{c.z_mm:.3f}", f"{c.area_px:.1f}", f"{c.confidence:.3f}",
                 f"{e.cx:.3f}", f"{e.cy:.3f}", f"{e.major:.3f}", f"{e.minor:.3f}", f"{e.angle_deg:.2f}"]
            )


def read_estimates_csv(path: Path | str) -> tuple[np.ndarray, np.ndarray]:
    """Parse an estimates file into ((K,) int frames, (K, 3) xyz; NaN rows = no contact)."""
    path = Path(path)
    try:
        handle = path.open(newline="", encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, expected an estimates CSV file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    frames: list[int] = []
    xyz: list[tuple[float, float, float]] = []
    with handle:
        try:
            reader = csv.reader(handle)
            header = [h.strip() for h in next(reader, [])]
            if tuple(header[:4]) != BASE_COLUMNS:
                raise InputError(f"{path}: header must start with {','.join(BASE_COLUMNS)}, got {','.join(header)!r}")
            for row in reader:
                line = reader.line_num
                if not row or all(not c.strip() for c in row):
                    continue
                if len(row) < 4:
                    raise InputError(f"{path}: line {line} has {len(row)} fields, expected at least 4")
                try:
                    frame = int(row[0])
                except ValueError:
                    raise InputError(f"{path}: line {line}: frame is not an integer: {row[0]!r}") from None
                cells = [c.strip() for c in row[1:4]]
                if all(not c for c in cells):
                    point = (math.nan, math.nan, math.nan)
                elif any(not c for c in cells):
                    raise InputError(f"{path}: line {line}: x_mm, y_mm, z_mm must be all given or all empty")
                else:
                    values = []
                    for c, name in zip(cells, BASE_COLUMNS[1:]):
                        try:
                            v = float(c)
                        except ValueError:
                            raise InputError(f"{path}: line {line}: {name} is not a number: {c!r}") from None
                        if not math.isfinite(v):
                            raise InputError(f"{path}: line {line}: {name} is not a finite number: {c!r}")
                        values.append(v)
                    point = tuple(values)
                frames.append(frame)
                xyz.append(point)  # type: ignore[arg-type]
        except UnicodeDecodeError:
            raise InputError(f"{path}: not a UTF-8 text file") from None
        except csv.Error as exc:
            raise InputError(f"{path}: malformed CSV ({exc})") from None
    return np.asarray(frames, dtype=np.int64), np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
