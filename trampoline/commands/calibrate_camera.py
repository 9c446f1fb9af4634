"""`trampoline calibrate-camera BOARD_DIR -o camera.json`: fisheye intrinsics from checkerboard views."""

from __future__ import annotations

import argparse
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


def run(args: argparse.Namespace) -> int:
    from trampoline.calibration_files import camera_to_dict
    from trampoline.json_file import write_json_atomic

    boards, result = calibrate_board_set(args.board_dir)
    names = [p.name for p in boards.paths]
    print(f"views: {len(names)} found, {len(result.used)} used, {len(result.skipped)} skipped")
    for i, why in result.skipped:
        print(f"  skipped {names[i]}: {why}")
    print(f"RMS reprojection error: {result.rms_px:.3f} px over {len(result.used)} views")
    print(f"field-of-view coverage: {100 * result.circle_coverage:.0f} % of the image circle covered by used boards; "
          f"corners reached {result.max_off_axis_deg:.1f} deg off-axis")
    cam = result.camera
    print(f"camera: fx={cam.fx:.2f} fy={cam.fy:.2f} cx={cam.cx:.2f} cy={cam.cy:.2f} "
          f"k=({cam.k1:.5f}, {cam.k2:.5f}, {cam.k3:.5f}, {cam.k4:.5f})")
    data = camera_to_dict(cam)
    report = result.to_dict()
    for entry in report.get("skipped", []):
        entry["file"] = names[entry["index"]]
    report["files"] = names
    data["calibration"] = report
    write_json_atomic(args.output, data)
    print(f"wrote {args.output}")
    return 0
