"""The default mode's contacts, recorded, to check that a change meant to be faster changes none.

    .venv/bin/python bench/estimator_probe.py record OUT.npz [--video DIR/session.avi --camera C
        --correction K] [--frames 330] [--distinct 60] [--refresh 300]
    .venv/bin/python bench/estimator_probe.py compare BEFORE.npz AFTER.npz

Without ``--video`` the frames are bench/estimator.py's (the simulator's robot jig at random
positions, its nominal lens and correction), cycled through one estimator as the bench does (so
the mat region's refreshes are in it); with ``--video`` every frame of a session video in order
(e.g. ``trampoline simulate session``), under the given camera and correction files.
``compare`` prints the largest change of a contact's X, Y, Z (each frame's contacts paired in
the order that moves them least) and the frames whose number of contacts differs, and exits 1 unless there are none and positions moved <= ``--tolerance-mm``.
Every other field of a contact is recorded too (area, confidence, image ellipse, plane shape);
``compare --exact`` also asks every field of every contact to be the same bit for bit (a change
meant only to be faster).
"""

from __future__ import annotations

import argparse
import sys
from itertools import permutations
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from estimator.contact import Contact  # noqa: E402
from estimator.correction import Correction  # noqa: E402
from estimator.pipeline import Estimator, EstimatorSettings  # noqa: E402


_OTHER_FIELDS = ("confidence", "ellipse.cx", "ellipse.cy", "ellipse.major", "ellipse.minor",
                 "ellipse.angle_deg", "plane.u", "plane.v", "plane.length", "plane.width",
                 "plane.axis_rad", "plane.ends[0]", "plane.ends[1]", "plane.mat_reach_mm")


def _other_fields(c: Contact) -> list[float]:
    e, p = c.ellipse, c.plane
    plane = ([p.u, p.v, p.length, p.width, p.axis_rad, *p.ends, p.mat_reach_mm] if p is not None
             else [np.nan] * 8)
    return [c.confidence, e.cx, e.cy, e.major, e.minor, e.angle_deg, *plane]


def _record(args: argparse.Namespace) -> int:
    settings = EstimatorSettings(mat_refresh_frames=args.refresh)
    if args.video:
        from formats.camera_file import load_camera
        from formats.correction_file import load_correction

        est = Estimator(load_camera(args.camera), load_correction(args.correction), settings)
        cap = cv2.VideoCapture(str(args.video))
        frames_iter = []
        try:
            while len(frames_iter) < args.frames:
                ok, frame = cap.read()
                if not ok:
                    break
                frames_iter.append(frame)
        finally:
            cap.release()
        sequence = frames_iter
    else:
        from bench.estimator import simulated_frames

        distinct, camera, distance = simulated_frames(args.distinct, args.seed)
        est = Estimator(camera, Correction.nominal("default", distance, 100.0), settings)
        sequence = [distinct[i % len(distinct)] for i in range(args.frames)]
    rows, counts = [], []
    for i, frame in enumerate(sequence):
        contacts = est.process(frame).contacts
        counts.append(len(contacts))
        rows.extend((i, c.x_mm, c.y_mm, c.z_mm, c.area_px, *_other_fields(c)) for c in contacts)
    np.savez(args.out, counts=np.array(counts),
             contacts=np.array(rows, np.float64).reshape(-1, 5 + len(_OTHER_FIELDS)))
    print(f"{args.out}: {len(counts)} frames, {len(rows)} contacts")
    return 0


def _compare(args: argparse.Namespace) -> int:
    a, b = np.load(args.before), np.load(args.after)
    ca, cb = a["counts"], b["counts"]
    if ca.shape != cb.shape:
        print(f"frames differ: {ca.size} vs {cb.size}")
        return 1
    differ = np.flatnonzero(ca != cb)
    worst, order = 0.0, 0
    if differ.size == 0 and ca.sum():
        # Contacts come largest first: two of nearly the same area may swap, so each frame's
        # contacts are paired in the order that moves them least.
        pa, pb = a["contacts"], b["contacts"]
        start = 0
        for n in ca.tolist():
            if n:
                xa, xb = pa[start : start + n, 1:4], pb[start : start + n, 1:4]
                moves = [float(np.max(np.abs(xa - xb[list(perm)]))) for perm in permutations(range(n))]
                best = int(np.argmin(moves))
                order += best != 0
                worst = max(worst, moves[best])
            start += n
    print(f"{ca.size} frames, {int(ca.sum())} contacts before, {int(cb.sum())} after; "
          f"frames whose count differs: {differ.size} {differ[:20].tolist()}; "
          f"max |dX|,|dY|,|dZ| {worst:.6f} mm (frames whose contacts swapped order: {order})")
    ok = differ.size == 0 and worst <= args.tolerance_mm
    if args.exact:
        xa, xb = a["contacts"], b["contacts"]
        if xa.shape != xb.shape:
            print(f"exact: recorded fields differ ({xa.shape[1]} vs {xb.shape[1]} columns): re-record both")
            return 1
        same = (xa == xb) | (np.isnan(xa) & np.isnan(xb))
        names = ("frame", "x_mm", "y_mm", "z_mm", "area_px", *_OTHER_FIELDS)
        changed = [f"{names[k]} ({int((~same[:, k]).sum())})" for k in range(same.shape[1]) if not same[:, k].all()]
        print("exact: every field of every contact the same bit for bit" if not changed
              else f"exact: fields that changed (contacts): {', '.join(changed)}")
        ok &= not changed
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("out", type=Path)
    rec.add_argument("--video", type=Path)
    rec.add_argument("--camera", type=Path, default=Path("config/sim/camera.json"))
    rec.add_argument("--correction", type=Path, default=Path("config/sim/correction.json"))
    rec.add_argument("--frames", type=int, default=330)
    rec.add_argument("--distinct", type=int, default=60)
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--refresh", type=int, default=EstimatorSettings().mat_refresh_frames,
                     help="mat_refresh_frames (fewer: more of the mat region's refreshes checked)")
    cmp_ = sub.add_parser("compare")
    cmp_.add_argument("before", type=Path)
    cmp_.add_argument("after", type=Path)
    cmp_.add_argument("--tolerance-mm", type=float, default=0.01)
    cmp_.add_argument("--exact", action="store_true",
                      help="every field of every contact the same bit for bit (in the same order)")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    return _record(args) if args.command == "record" else _compare(args)


if __name__ == "__main__":
    sys.exit(main())
