"""`trampoline calibrate-camera BOARD_DIR -o camera.json`: fisheye intrinsics from checkerboard views."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DESCRIPTION = """\
Calibrate the fisheye camera (Kannala-Brandt model, valid beyond 90 degrees off-axis) from a
checkerboard set: a folder of PNG views plus board.json {"inner_corners": [cols, rows],
"square_mm": s}. Prints the RMS reprojection error, the views used and skipped (with the
reason), and how much of the field of view the boards covered; writes a versioned camera file
{"format": "trampoline.camera", "version": 1, ...}. Refuses (exit 2) when too few views are usable.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "calibrate-camera", help="fit the fisheye camera model to checkerboard views",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("board_dir", metavar="BOARD_DIR", type=Path, help="checkerboard set folder (PNGs + board.json)")
    p.add_argument("-o", "--output", metavar="camera.json", type=Path, required=True, help="camera file to write")
    p.set_defaults(func=run)


def calibrate_board_set(board_dir: Path):
    """Open the set and calibrate; returns (BoardSet, CameraCalibration). InputError on bad input or too few views."""
    from trampoline.board_set import open_board_set
    from trampoline.errors import InputError

    boards = open_board_set(board_dir)
    from estimator.calibration import calibrate_camera

    try:
        result = calibrate_camera(list(boards.images), boards.inner_corners, boards.square_mm)
    except ValueError as exc:
        raise InputError(f"{board_dir}: {exc}") from None
    return boards, result


def calibration_report(result) -> dict:
    """The calibration's figures as a JSON-ready dict (stored beside the model in the camera file)."""
    report = {"rms_px": float(result.rms_px), "used": [int(i) for i in result.used],
              "skipped": [[int(i), str(why)] for i, why in result.skipped]}
    for name in ("coverage", "coverage_fraction", "max_off_axis_deg"):
        value = getattr(result, name, None)
        if isinstance(value, (int, float)):
            report[name] = float(value)
    return report


def run(args: argparse.Namespace) -> int:
    from trampoline.calibration_files import camera_to_dict
    from trampoline.json_file import write_json_atomic

    boards, result = calibrate_board_set(args.board_dir)
    names = [p.name for p in boards.paths]
    report = calibration_report(result)
    print(f"views: {len(names)} found, {len(result.used)} used, {len(result.skipped)} skipped")
    for i, why in result.skipped:
        print(f"  skipped {names[i]}: {why}")
    print(f"RMS reprojection error: {result.rms_px:.3f} px")
    summary = getattr(result, "coverage_summary", None)
    if callable(summary):
        print(f"field-of-view coverage: {summary()}")
    elif "coverage" in report or "coverage_fraction" in report:
        print(f"field-of-view coverage: {100 * report.get('coverage', report.get('coverage_fraction', 0.0)):.0f} % of the image circle")
    if "max_off_axis_deg" in report:
        print(f"largest off-axis angle seen: {report['max_off_axis_deg']:.1f} deg")
    cam = result.camera
    print(f"camera: fx={cam.fx:.2f} fy={cam.fy:.2f} cx={cam.cx:.2f} cy={cam.cy:.2f} "
          f"k=({cam.k1:.4f}, {cam.k2:.4f}, {cam.k3:.4f}, {cam.k4:.4f})")
    data = camera_to_dict(cam)
    data["calibration"] = report
    write_json_atomic(args.output, data)
    print(f"wrote {args.output}", file=sys.stderr)
    return 0
