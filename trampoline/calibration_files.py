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


def camera_from_dict(data: dict[str, Any], path: Path | str = "camera") -> CameraModel:
    """A CameraModel from a parsed camera file (checks format, version, finiteness, fields)."""
    from estimator.camera import CameraModel

    path = Path(path)
    _check_envelope(path, data, CAMERA_FORMAT)
    bad = find_non_finite(data)
    if bad:
        raise InputError(f"{path}: non-finite number at {bad}")
    return _build(path, CameraModel.from_dict, data)


def correction_from_dict(data: dict[str, Any], path: Path | str = "correction") -> Correction:
    """A Correction from a parsed correction file (checks format, version, finiteness, fields)."""
    from estimator.correction import Correction

    path = Path(path)
    _check_envelope(path, data, CORRECTION_FORMAT)
    bad = find_non_finite(data)
    if bad:
        raise InputError(f"{path}: non-finite number at {bad}")
    return _build(path, Correction.from_dict, data)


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
