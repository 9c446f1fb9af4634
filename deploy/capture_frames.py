#!/usr/bin/env python3
"""Grab frames from the trampoline's camera into a checkerboard set or a capture set.

Stop `trampoline serve` first (one process owns the camera). Uses the server's own sources, so
what is saved is exactly what the estimator will see (640x480 BGR).

Checkerboard set, for `trampoline calibrate-camera` (move the board between shots):
    deploy/capture_frames.py board boards/ --source picamera --inner-corners 9x6 --square-mm 25 --count 40 --every 1.5

Capture set of the round reference jig at a known position and depth, for `trampoline
fit-correction` (run once per position; frames and truth rows are appended):
    deploy/capture_frames.py jig jigset/ --source picamera --at 100,0,30 --count 70
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def _source(kind: str, fps: float):
    from server.settings import SourceSettings
    from server.sources import open_source

    source = open_source(SourceSettings(kind=kind, fps=fps))
    source.open()
    return source


def _frames(source, count: int, every_s: float):
    """``count`` frames, at least ``every_s`` apart (bounded: gives up after 10 s without one)."""
    got, last, idle_since = 0, 0.0, time.monotonic()
    while got < count:
        frame = source.read()
        if frame is None:
            if time.monotonic() - idle_since > 10.0:
                raise SystemExit("capture_frames: the source gives no frames (unplugged? in use?)")
            time.sleep(0.01)
            continue
        idle_since = time.monotonic()
        if time.monotonic() - last >= every_s:
            last = time.monotonic()
            got += 1
            yield frame.image


def main() -> int:
    import cv2

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=("board", "jig"))
    parser.add_argument("out", type=Path)
    parser.add_argument("--source", default="picamera", help="picamera | /dev/videoN (default picamera)")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--count", type=int, default=40)
    parser.add_argument("--every", type=float, default=0.0, metavar="S", help="seconds between saved frames")
    parser.add_argument("--inner-corners", default="9x6", help="board: inner corners COLSxROWS")
    parser.add_argument("--square-mm", type=float, default=25.0, help="board: printed square size, measured")
    parser.add_argument("--at", metavar="X,Y,Z", help="jig: its centre on the mat and the depth pressed, mm")
    parser.add_argument("--mat-distance-mm", type=float, help="jig: camera lens to resting mat, mm (scene.json)")
    parser.add_argument("--contact-size-mm", type=float, default=100.0, help="jig: its diameter (default 100)")
    args = parser.parse_args()
    if args.count < 1:
        parser.error("--count must be at least 1")

    source = _source(args.source, args.fps)
    try:
        if args.kind == "board":
            cols, rows = (int(v) for v in args.inner_corners.lower().split("x"))
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "board.json").write_text(json.dumps({"inner_corners": [cols, rows], "square_mm": args.square_mm}))
            start = len(list(args.out.glob("*.png")))
            for i, image in enumerate(_frames(source, args.count, args.every or 1.0)):
                cv2.imwrite(str(args.out / f"{start + i:06d}.png"), image)
                print(f"board view {start + i + 1} saved", flush=True)
        else:
            if not args.at:
                parser.error("jig needs --at X,Y,Z")
            x, y, z = (float(v) for v in args.at.split(","))
            frames_dir = args.out / "frames"
            frames_dir.mkdir(parents=True, exist_ok=True)
            truth = args.out / "truth.csv"
            new_file = not truth.exists()
            start = max((int(p.stem) for p in frames_dir.glob("*.png")), default=-1) + 1
            with truth.open("a", newline="") as fh:
                writer = csv.writer(fh)
                if new_file:
                    writer.writerow(["frame", "x_mm", "y_mm", "z_mm"])
                for i, image in enumerate(_frames(source, args.count, args.every)):
                    cv2.imwrite(str(frames_dir / f"{start + i:06d}.png"), image)
                    writer.writerow([start + i, x, y, z])
            scene = args.out / "scene.json"
            if args.mat_distance_mm is not None or not scene.exists():
                data = {"contact_size_mm": args.contact_size_mm}
                if args.mat_distance_mm is not None:
                    data["mat_distance_mm"] = args.mat_distance_mm
                scene.write_text(json.dumps(data))
            print(f"{args.count} frames of the jig at ({x}, {y}, {z}) mm saved in {args.out}")
    finally:
        source.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
