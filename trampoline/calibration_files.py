"""Camera and correction files: versioned JSON, read with clear errors (the estimator stays free of I/O).

A camera file is ``{"format": "trampoline.camera", "version": 1, ...CameraModel.to_dict()}``;
a correction file is ``{"format": "trampoline.correction", "version": 1, ...Correction.to_dict()}``.
A file of another format or version, with NaN/Infinity, or with a field of the wrong type is
refused with one line naming the file and the problem.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from trampoline.errors import InputError
from trampoline.json_file import find_non_finite, read_json_object, write_json_atomic

if TYPE_CHECKING:
    from estimator.camera import CameraModel
    from estimator.correction import Correction

CAMERA_FORMAT = "trampoline.camera"
CORRECTION_FORMAT = "trampoline.correction"
SUPPORTED_VERSION = 1


def _check_envelope(path: Path, data: dict[str, Any], expected: str) -> None:
    fmt = data.get("format")
    if fmt != expected:
        if fmt is None:
            raise InputError(f"{path}: not a {expected} file (no \"format\" field)")
        raise InputError(f"{path}: is a {fmt!r} file, expected {expected!r}")
    version = data.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise InputError(f"{path}: \"version\" must be an integer, got {version!r}")
    if version != SUPPORTED_VERSION:
        raise InputError(
            f"{path}: {expected} version {version} is not supported (this trampoline reads version {SUPPORTED_VERSION})"
        )


def _envelope(data: dict[str, Any], fmt: str) -> dict[str, Any]:
    body = {k: v for k, v in data.items() if k not in ("format", "version")}
    version = data.get("version", SUPPORTED_VERSION)
    return {"format": fmt, "version": version, **body}


def _build(path: Path, factory, data: dict[str, Any]):
    try:
        return factory(data)
    except (ValueError, TypeError, KeyError) as exc:
        message = str(exc).strip("'\"") or type(exc).__name__
        if isinstance(exc, KeyError):
            message = f"missing field {message!r}"
        raise InputError(f"{path}: {message}") from None


# Far beyond any real lens or trampoline, well inside what the arithmetic survives: a file outside
# them is corrupt or hostile (fx = 1e300 is finite, and turns every ray into NaN or a crash).
MAX_IMAGE_SIDE_PX = 8192
FOCAL_RANGE_PX = (1.0, 100_000.0)
MAX_DISTORTION = 10.0
MAX_MAT_DISTANCE_MM = 5000.0
MAX_CONTACT_SIZE_MM = 2000.0
MAX_COEFFICIENT = 1e6


def _check_camera_range(path: Path, camera: CameraModel) -> None:
    w, h = camera.image_size
    if not (16 <= w <= MAX_IMAGE_SIDE_PX and 16 <= h <= MAX_IMAGE_SIDE_PX):
        raise InputError(f"{path}: image_size {w}x{h} is outside 16..{MAX_IMAGE_SIDE_PX} pixels")
    for name in ("fx", "fy"):
        value = getattr(camera, name)
        if not FOCAL_RANGE_PX[0] <= value <= FOCAL_RANGE_PX[1]:
            raise InputError(f"{path}: {name} = {value} is outside {FOCAL_RANGE_PX[0]:g}..{FOCAL_RANGE_PX[1]:g}")
    if not (0 <= camera.cx <= w and 0 <= camera.cy <= h):
        raise InputError(f"{path}: principal point ({camera.cx}, {camera.cy}) is outside the {w}x{h} image")
    for name in ("k1", "k2", "k3", "k4"):
        if abs(getattr(camera, name)) > MAX_DISTORTION:
            raise InputError(f"{path}: {name} = {getattr(camera, name)} is beyond +-{MAX_DISTORTION:g}")


def _check_correction_range(path: Path, correction: Correction) -> None:
    if correction.mat_distance_mm > MAX_MAT_DISTANCE_MM:
        raise InputError(f"{path}: mat_distance_mm = {correction.mat_distance_mm} is beyond {MAX_MAT_DISTANCE_MM:g}")
    if correction.contact_size_mm > MAX_CONTACT_SIZE_MM:
        raise InputError(f"{path}: contact_size_mm = {correction.contact_size_mm} is beyond {MAX_CONTACT_SIZE_MM:g}")
    for key, value in correction.coefficients.items():
        if abs(value) > MAX_COEFFICIENT:
            raise InputError(f"{path}: coefficient {key} = {value} is beyond +-{MAX_COEFFICIENT:g}")


def camera_from_dict(data: dict[str, Any], path: Path | str = "camera") -> CameraModel:
    """A CameraModel from a parsed camera file (checks format, version, finiteness, fields)."""
    from estimator.camera import CameraModel

    path = Path(path)
    _check_envelope(path, data, CAMERA_FORMAT)
    bad = find_non_finite(data)
    if bad:
        raise InputError(f"{path}: non-finite number at {bad}")
    camera = _build(path, CameraModel.from_dict, data)
    _check_camera_range(path, camera)
    return camera


def correction_from_dict(data: dict[str, Any], path: Path | str = "correction") -> Correction:
    """A Correction from a parsed correction file (checks format, version, finiteness, fields)."""
    from estimator.correction import Correction

    path = Path(path)
    _check_envelope(path, data, CORRECTION_FORMAT)
    bad = find_non_finite(data)
    if bad:
        raise InputError(f"{path}: non-finite number at {bad}")
    correction = _build(path, Correction.from_dict, data)
    _check_correction_range(path, correction)
    return correction


def load_camera(path: Path | str) -> CameraModel:
    """Read a camera file; InputError (one line naming the file) on any problem."""
    path = Path(path)
    return camera_from_dict(read_json_object(path), path)


def load_correction(path: Path | str) -> Correction:
    """Read a correction file; InputError (one line naming the file) on any problem."""
    path = Path(path)
    return correction_from_dict(read_json_object(path), path)


def camera_to_dict(camera: CameraModel) -> dict[str, Any]:
    """The camera file's JSON object."""
    return _envelope(camera.to_dict(), CAMERA_FORMAT)


def correction_to_dict(correction: Correction) -> dict[str, Any]:
    """The correction file's JSON object."""
    return _envelope(correction.to_dict(), CORRECTION_FORMAT)


def save_camera(path: Path | str, camera: CameraModel) -> None:
    """Write a camera file atomically."""
    write_json_atomic(Path(path), camera_to_dict(camera))


def save_correction(path: Path | str, correction: Correction) -> None:
    """Write a correction file atomically."""
    write_json_atomic(Path(path), correction_to_dict(correction))
