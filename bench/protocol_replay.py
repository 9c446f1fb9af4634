"""The paper protocol's default mode replayed from cached shadow outlines: cameras and length
rules compared on the same renders in seconds (``trampoline reproduce --camera`` takes ~8 min
a camera on a reused workdir).

    .venv/bin/python bench/protocol_replay.py WORKDIR CAMERA.json [CAMERA.json ...] \\
        [--cache DIR] [--round-length major,mean] [--obliquity]

WORKDIR is a ``trampoline reproduce --workdir`` folder (``fit/``, ``test/``, ``unseen/``); it is
only read. The default mode's detector finds every frame's shadow outlines (pixels) once per set,
in frame order as the estimator runs, and they are cached in ``--cache`` (default
``WORKDIR-replay``): outlines depend on the camera only through its field mask, so the first
camera's serve for every one. Then, per camera: the default correction fitted on the fit set's
largest shadows (``fit_default_coefficients``, as ``fit-correction``), every shadow of the test and
unseen sets located under it (Z clamped at 0, as ``Estimator.process``), evaluated like
``trampoline evaluate`` (``estimator.evaluation``). Printed per set: the 3-D average over
references, and per ring (Table II at 0/100/200/300 mm) the 3-D and Z RMSE and the mean Z bias.
It matches ``reproduce`` to ~0.01 mm (the estimator looks outline points up in a plane map and
drops contacts beyond the mat's reach; the replay unprojects them and keeps all).

``--round-length``: how a round contact's length (the jig's diameter) is read from the ellipse
fitted to its outline on the mat plane: ``major`` (today's rule: the major axis) or ``mean``
(the mean of both axes), each run with every camera. An experiment (docs/calibration.md), not a
setting: the estimator's rule is ``estimator.backprojection._blend_length``.

``--obliquity``: also fit, beside the correction's seven coefficients, a term of the effective
size in the obliquity, ``L_eff = L + size_offset + e * tan^2`` (tan: the contact's direction from
the mat's normal, ``|(u, v)|`` on the plane z = 1), as the correction's own least squares does
(same priors, the far-off frames dropped once): an experiment, not in the correction file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # ahead of bench/, whose estimator.py would shadow the package

SETS = ("fit", "test", "unseen")
RINGS = (0.0, 100.0, 200.0, 300.0)


def cache_outlines(set_dir: Path, camera, out: Path) -> None:
    """Every frame's shadow outlines through the default mode's detector, in frame order."""
    from estimator.correction import Correction
    from estimator.modes import DefaultMode
    from estimator.settings import EstimatorSettings
    from formats.capture_set import open_capture_set

    cap = open_capture_set(set_dir)
    scene = cap.scene
    mode = DefaultMode(camera, Correction.nominal("default", scene.mat_distance_mm, scene.contact_size_mm),
                       EstimatorSettings())
    pts, frames, sizes = [], [], []
    for f in cap.frame_ids:
        for s in mode.detect(cap.read_frame(f)):
            pts.append(np.asarray(s.outline, np.float64))
            frames.append(f)
            sizes.append(s.outline.shape[0])
    np.savez(out, pts=np.concatenate(pts) if pts else np.zeros((0, 2)), frame=np.array(frames, np.int64),
             sizes=np.array(sizes, np.int64))


def _rays(camera, cached, select: np.ndarray):
    sizes = cached["sizes"]
    begins = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    idx = np.flatnonzero(select)
    pts = np.concatenate([cached["pts"][begins[i]:begins[i] + sizes[i]] for i in idx])
    starts = np.concatenate([[0], np.cumsum(sizes[idx])[:-1]]).astype(np.int64)
    return camera.unproject(pts), starts, cached["frame"][idx]


def replay(camera, cached: dict, capture: dict, obliquity: bool = False) -> dict[str, object]:
    """Fit on ``cached['fit']``, evaluate the other sets: ``{set: Evaluation}`` and the coefficients."""
    from estimator.backprojection import locate_contacts
    from estimator.correction import Correction, fit_default_coefficients
    from estimator.evaluation import evaluate

    scene = capture["fit"].scene
    mat, size = scene.mat_distance_mm, scene.contact_size_mm
    fit = cached["fit"]
    first = np.ones(fit["frame"].size, bool)
    first[1:] = fit["frame"][1:] != fit["frame"][:-1]  # the largest shadow of each frame, as fit-correction
    rays, starts, frames = _rays(camera, fit, first)
    truth_of = dict(zip(capture["fit"].truth_frames.tolist(), capture["fit"].truth_xyz, strict=True))
    truth = np.array([truth_of[int(f)] for f in frames])
    if obliquity:
        from estimator.backprojection import plane_shapes, rotation_matrix

        q = fit_oblique(rays, starts, truth, mat, size)
        coeffs = {"mat_distance_fit_mm": q[5], "size_offset_mm": q[6], "obliquity_mm": q[7]}
    else:
        coeffs = fit_default_coefficients(rays, starts, truth, mat, size)
        pose = Correction("default", mat, size, coeffs).mat_pose()
    out: dict[str, object] = {"coefficients": coeffs}
    for name in SETS[1:]:
        rays, starts, frames = _rays(camera, cached[name], np.ones(cached[name]["frame"].size, bool))
        if obliquity:
            xyz = _locate_oblique(q, plane_shapes(rays, starts, rotation_matrix(q[:3])), size)
        else:
            xyz, _ = locate_contacts(rays, starts, pose)
        keep = np.all(np.isfinite(xyz), axis=1) & (xyz[:, 2] < mat)
        xyz[:, 2] = np.maximum(xyz[:, 2], 0.0)
        cap = capture[name]
        out[name] = evaluate(cap.truth_frames, cap.truth_xyz, frames[keep], xyz[keep])
    return out


def _locate_oblique(q: np.ndarray, shapes, size_mm: float) -> np.ndarray:
    u, v = shapes.centre[:, 0], shapes.centre[:, 1]
    h = (size_mm + q[6] + q[7] * (u * u + v * v)) / shapes.length
    out = np.stack([u * h + q[3], v * h + q[4], q[5] - h], axis=1)
    out[~(shapes.ok & (shapes.length > 1e-12))] = np.nan
    return out


def fit_oblique(rays, starts, truth, mat: float, size: float) -> np.ndarray:
    """Rotation (3), offset (2), mat distance, size offset and the obliquity term, by the default
    correction's least squares (fit_default_coefficients) with one coefficient more."""
    from scipy.optimize import least_squares

    from estimator.backprojection import plane_shapes, rotation_matrix

    p0 = np.array([0, 0, 0, 0, 0, mat, 0, 0], float)
    prior = np.array([0.05, 0.05, 0.05, 20.0, 20.0, 0.1 * mat, 0.1 * size, 0.1 * size])
    counts = np.diff(np.append(starts, rays.shape[0]))
    seg = np.repeat(np.arange(starts.size), counts)

    def residuals(q, r, s, t):
        e = (_locate_oblique(q, plane_shapes(r, s, rotation_matrix(q[:3])), size) - t).ravel()
        return np.concatenate([np.where(np.isfinite(e), e, 1e3), (q - p0) / prior])

    keep, q = np.ones(starts.size, bool), p0
    for _ in range(2):
        sub = np.concatenate([[0], np.cumsum(counts[keep])[:-1]]).astype(np.int64)
        q = least_squares(residuals, q, x_scale=prior, method="trf", args=(rays[keep[seg]], sub, truth[keep])).x
        err = np.linalg.norm(_locate_oblique(q, plane_shapes(rays, starts, rotation_matrix(q[:3])), size) - truth, axis=1)
        err = np.where(np.isfinite(err), err, np.inf)
        new_keep = err < max(5.0 * float(np.median(err[keep])), 10.0)
        if new_keep.sum() < max(10, keep.sum() // 2) or np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return q


def line(label: str, ev) -> str:
    rows = {round(r.value_mm): r for r in ev.by_distance}
    refs = {round(r.value_mm): [x for x in ev.references if abs(x.planar_mm - r.value_mm) < 25] for r in ev.by_distance}
    cells = []
    for ring in RINGS:
        r = rows.get(round(ring))
        if r is None:
            continue
        bias = np.mean([x.bias_z_mm for x in refs[round(ring)]])
        cells.append(f"{ring:.0f}: {r.rmse.d3:.3f} Z {r.rmse.z:.3f} zbias {bias:+.2f}")
    return f"{label} avg {ev.summary['average'].d3:.3f} misses {ev.misses} | " + " | ".join(cells)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("workdir", type=Path)
    ap.add_argument("cameras", type=Path, nargs="+")
    ap.add_argument("--cache", type=Path)
    ap.add_argument("--round-length", default="major", help="comma-separated: major, mean")
    ap.add_argument("--obliquity", action="store_true", help="also fit the obliquity term (docstring)")
    args = ap.parse_args()
    from estimator import backprojection
    from formats.camera_file import load_camera
    from formats.capture_set import open_capture_set

    cache = args.cache or args.workdir.with_name(args.workdir.name + "-replay")
    cache.mkdir(parents=True, exist_ok=True)
    cameras = [(p, load_camera(p)) for p in args.cameras]
    capture = {s: open_capture_set(args.workdir / s) for s in SETS}
    for s in SETS:
        if not (cache / f"{s}.npz").exists():
            print(f"caching {s} outlines in {cache} ...", file=sys.stderr, flush=True)
            cache_outlines(args.workdir / s, cameras[0][1], cache / f"{s}.npz")
    cached = {s: dict(np.load(cache / f"{s}.npz")) for s in SETS}
    today = backprojection._blend_length

    def mean_axes(extent, fits):
        # Today's blend, its round end reading the mean of both axes instead of the major one.
        major = np.where(fits.ok, fits.major, 0.0)
        minor = np.where(fits.ok, fits.minor, 0.0)
        aspect = np.where(major > 0, minor / np.where(major > 0, major, 1.0), 0.0)
        lo, hi = backprojection.ROUND_ASPECT
        w = np.clip((aspect - lo) / (hi - lo), 0.0, 1.0)
        return w * 0.5 * (major + minor) + (1.0 - w) * extent

    rules = {"major": today, "mean": mean_axes}
    for rule in args.round_length.split(","):
        backprojection._blend_length = rules[rule]
        try:
            for path, camera in cameras:
                res = replay(camera, cached, capture, args.obliquity)
                c = res["coefficients"]
                extra = f", obliquity {c['obliquity_mm']:+.3f} mm per tan^2" if args.obliquity else ""
                print(f"{path.name} round-length={rule}: mat distance {c['mat_distance_fit_mm']:.3f} mm, "
                      f"size offset {c['size_offset_mm']:.3f} mm{extra}")
                for s in SETS[1:]:
                    print("  " + line(f"{s:6s}", res[s]))
        finally:
            backprojection._blend_length = today
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
