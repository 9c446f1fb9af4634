"""Feet the correction never saw: per-foot accuracy with a learned foot length, beside today's method.

    .venv/bin/python bench/feet.py                    # 4 sessions of 40 s (a few minutes)
    .venv/bin/python bench/feet.py --sessions 2 --duration 15   # quicker

The camera is config/sim/camera.json (calibrated from simulated boards); both corrections are
fitted here on the robot jig of the default scene (100 mm disk, default lighting, 70 kg nobody):
``offset`` (the additive contact-size model) and ``scale`` (today's multiplicative one). Each
session is another jumper: soles 220-300 mm long and 85-115 mm wide, shoe-like or barefoot-like
outlines (the right foot a few mm off the left), 50-105 kg, and lighting unlike the fit's
(the other lighting or a random room). Each frame is rendered once and estimated once per
correction; the analytics run once per typed length: the true length, -15 %, -10 %, +10 %, +15 %
and none (the configured default, 260 mm).

Prints per case, after the first 5 truth landings of each session: per-foot 3-D RMSE and Z bias
(each foot in contact matched to the nearest estimated contact within 60 mm; the worse foot and
both pooled), the landing peak depth error (mean |error| over landings matched within 5 frames),
the learned length's error per foot, misses (a foot pressed >= 10 mm with no contact) and extra
contacts, for ``learned`` (the offset correction, lengths learned from the stream, the typed
length a prior) and ``today`` (the scale correction with the typed length, or the correction's
100 mm jig when none is typed, as `trampoline analyze` did). Then the same by the foot's true
depth, and the estimator alone: each foot placed under its own true length (the learner left
out), by how far the sole reaches over the resting rim's slope (where the error is), and the edge
offset each session's soles show beside the jig's fitted one (the contact-size model's transfer).
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analytics import AnalyticsSettings, JumpAnalyzer  # noqa: E402
from estimator.contact import Contact  # noqa: E402
from estimator.depth import on_mat  # noqa: E402
from estimator.fitting import fit_correction  # noqa: E402
from estimator.pipeline import Estimator  # noqa: E402
from simulator.jig import RobotJig  # noqa: E402
from simulator.live import SimulatedTrampoline  # noqa: E402
from simulator.scene import SceneParams, other_lighting, random_scene  # noqa: E402
from simulator.truth import FootTruth, landings_from_frames  # noqa: E402
from formats.camera_file import load_camera  # noqa: E402
from experiments.robot_protocol import references  # noqa: E402

DEFAULT_LENGTH_MM = 260.0
CASES = (("true", 1.0), ("-15%", 0.85), ("-10%", 0.9), ("+10%", 1.1), ("+15%", 1.15), ("none", None))
MATCH_MM = 60.0
SKIP_LANDINGS = 5
BANDS = ((0.0, 60.0), (60.0, 90.0), (90.0, 1e9))  # truth depth bands of the breakdown (mm)


@dataclass(frozen=True)
class SessionSpec:
    name: str
    scene: SceneParams
    seed: int
    lengths: dict[str, float]  # true length per side


def _finite_mean(values: list[float]) -> float:
    """Mean of the finite values, nan when there are none (np.nanmean warns "Mean of empty slice"
    for a method that placed no foot in any session, e.g. today's method with no length typed)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def session_specs(n: int, base_seed: int) -> list[SessionSpec]:
    """Jumpers unlike the fit's: soles, widths, shapes, weights and light all drawn per session."""
    out = []
    for k in range(n):
        rng = np.random.default_rng([base_seed, k])
        length = float(rng.uniform(222, 298))
        width = float(rng.uniform(86, 114))
        right = length + float(rng.uniform(-5, 5))
        shape = "barefoot" if k % 2 else "shoe"
        base = SceneParams()
        scene = other_lighting(base, scene_seed=500 + k) if k % 2 == 0 else random_scene(300 + k, base)
        # random_scene also draws a lens, mount and mat: keep the calibrated camera's, vary the light.
        scene = replace(scene, lens=base.lens, mount=base.mount, trampoline=base.trampoline)
        feet = replace(scene.feet, foot_length_mm=length, right_foot_length_mm=right,
                       width_ratio=width / length, sole_shape=shape,
                       mass_kg=float(rng.uniform(50, 105)), stance_mm=float(rng.uniform(180, 250)))
        program = replace(scene.program, walk_weight=0.08, stand_weight=0.12)
        scene = replace(scene, feet=feet, program=program)
        out.append(SessionSpec(f"S{k} {shape} {length:.0f}/{right:.0f}x{width:.0f} {feet.mass_kg:.0f}kg "
                               f"{scene.light.variant}", scene, 1000 + k, {"left": length, "right": right}))
    return out


def fit_both(camera, frames_per_position: int) -> dict:
    """The offset and scale corrections fitted on the same jig frames of the default scene."""
    jig = RobotJig(SceneParams(), seed=102)
    frames, truth = [], []
    for ref in references():
        for _ in range(frames_per_position):
            f = jig.render(ref.x_mm, ref.y_mm, ref.z_mm)
            frames.append(f.image)
            truth.append(f.actual)
    truth = np.array(truth, float)
    return {m: fit_correction(frames, truth, camera, "default", 255.0, 100.0, size_model=m)
            for m in ("offset", "scale")}


@dataclass
class Recorded:
    spec: SessionSpec
    fps: float
    truth: list[tuple[FootTruth, ...]]
    learned: list[tuple[Contact, ...]]  # contacts of the offset estimator (typed length irrelevant: placed again)
    today: list[tuple[Contact, ...]]  # contacts of the scale estimator at the jig's 100 mm


def frames_folder(frames_dir: Path, spec: SessionSpec, n: int) -> Path:
    """Where ``record`` keeps a session's ``n`` frames: named by the whole scene, not only the
    simulator's seed (every --seed's sessions use seeds 1000 + k: named by it alone, a run of
    --seed 7 read the frames of --seed 12's jumpers against its own truth)."""
    tag = "".join(ch if ch.isalnum() else "-" for ch in spec.name)
    return frames_dir / f"seed{spec.seed}-{n}-{tag}"


def record(spec: SessionSpec, duration_s: float, estimators: dict, frames_dir: Path | None = None) -> Recorded:
    """Render and estimate one session; with ``frames_dir``, the frames are kept there (PNG, one
    per frame) and read back on the next run instead of rendered (a session renders in order:
    its folder is used only once complete)."""
    sim = SimulatedTrampoline(seed=spec.seed, scene=spec.scene)
    n = int(round(duration_s * sim.fps))
    folder = None if frames_dir is None else frames_folder(frames_dir, spec, n)
    stored = folder is not None and (folder / "complete").is_file()
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    truth, a, b = [], [], []
    for i in range(n):
        if stored:
            image = cv2.imread(str(folder / f"{i:05d}.png"), cv2.IMREAD_COLOR)
            truth.append(sim.truth(i))
        else:
            fr = sim.next_frame()
            image = fr.image
            truth.append(fr.truth)
            if folder is not None:
                cv2.imwrite(str(folder / f"{i:05d}.png"), image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        a.append(estimators["offset"].process(image).contacts)
        b.append(estimators["scale"].process(image).contacts)
    if folder is not None and not stored:
        (folder / "complete").write_text(f"{n}\n")
    return Recorded(spec, sim.fps, truth, a, b)


def replace_contacts(contacts: tuple[Contact, ...], depth, length_mm: float) -> tuple[Contact, ...]:
    """The contacts as the estimator gives them with ``length_mm`` (today's method): placed under
    that length, and left out beyond the mat's reach, as the estimator itself does."""
    out = []
    for c in contacts:
        if c.plane is None:
            out.append(c)
            continue
        x, y, z = depth.locate(c.plane, length_mm)
        if on_mat(x, y, c.plane.mat_reach_mm):
            out.append(replace(c, x_mm=x, y_mm=y, z_mm=max(z, 0.0)))
    return tuple(out)


@dataclass
class Scores:
    sq: dict  # side -> list of squared 3-D errors
    dz: dict  # side -> list of Z errors
    landing_err: list
    misses: int
    pressed: int
    extras: int
    lengths: dict  # side -> learned length (or None)
    bands: dict = None  # truth depth band -> (squared 3-D errors, Z errors, misses, pressed)


def score(rec: Recorded, placed: list[tuple[tuple[float, float, float], ...]], landings, lengths) -> Scores:
    truth_l = landings_from_frames(rec.truth, rec.fps)
    start = truth_l[SKIP_LANDINGS - 1].contact_end_frame + 1 if len(truth_l) >= SKIP_LANDINGS else len(rec.truth)
    sq = {"left": [], "right": []}
    dz = {"left": [], "right": []}
    misses = pressed = extras = 0
    bands = {b: ([], [], [0], [0]) for b in BANDS}
    pairs: dict = {}  # (truth foot, analyzer side) -> frames: which of the analyzer's sides is which foot
    for i in range(start, len(rec.truth)):
        feet = [f for f in rec.truth[i] if f.in_contact]
        est = list(placed[i])
        used = set()
        for f in sorted(feet, key=lambda f: -f.z_mm):
            best, bd = None, MATCH_MM
            for j, (x, y, z, _) in enumerate(est):
                d = math.hypot(x - f.x_mm, y - f.y_mm)
                if j not in used and d < bd:
                    best, bd = j, d
            band = bands[next(b for b in BANDS if f.z_mm < b[1])]
            if f.z_mm >= 10.0:
                pressed += 1
                band[3][0] += 1
            if best is None:
                misses += f.z_mm >= 10.0
                band[2][0] += f.z_mm >= 10.0
                continue
            used.add(best)
            x, y, z, side = est[best]
            pairs[(f.foot, side)] = pairs.get((f.foot, side), 0) + 1
            sq[f.foot].append((x - f.x_mm) ** 2 + (y - f.y_mm) ** 2 + (z - f.z_mm) ** 2)
            dz[f.foot].append(z - f.z_mm)
            band[0].append(sq[f.foot][-1])
            band[1].append(z - f.z_mm)
        extras += len(est) - len(used)
    errs = []
    later = [t for t in truth_l if t.frame >= start]
    for t in later:
        near = [L for L in landings if abs(L.frame - t.frame) <= 5]
        if near:
            L = min(near, key=lambda L: abs(L.frame - t.frame))
            errs.append(L.depth_mm - t.depth_mm)
    # The analyzer names feet by where they are (facing "+y"), the truth by the person's sides:
    # compare each truth foot with the analyzer's side it was mostly matched to.
    named = {}
    for foot in ("left", "right"):
        counts = {side: n for (tf, side), n in pairs.items() if tf == foot and side in ("left", "right")}
        best_side = max(counts, key=counts.get) if counts else None
        if best_side is not None and best_side in lengths:
            named[foot] = lengths[best_side]
    return Scores(sq, dz, errs, misses, pressed, extras, named, bands)


def run_case(rec: Recorded, method: str, typed: float | None, corrections: dict,
             settings: AnalyticsSettings) -> Scores:
    if method == "learned":
        depth = corrections["offset"].depth_model()
        prior = typed if typed is not None else DEFAULT_LENGTH_MM
        a = JumpAnalyzer(rec.fps, settings, depth=depth, foot_length_mm=prior, typed=typed is not None)
        stream = rec.learned
    else:
        depth = corrections["scale"].depth_model()
        length = typed if typed is not None else corrections["scale"].contact_size_mm
        a = JumpAnalyzer(rec.fps, settings)
        stream = [replace_contacts(cs, depth, length) for cs in rec.today]
    placed, landings = [], []
    for i, cs in enumerate(stream):
        u = a.update(i, i / rec.fps, cs)
        placed.append(tuple((c.x_mm, c.y_mm, c.z_mm, c.side) for c in a.last_contacts))
        landings.extend(u.landings)
    lengths = {}
    if method == "learned":
        for fl in a.foot_lengths:
            lengths[fl.foot] = fl
    return score(rec, placed, landings, lengths)


REACH_BINS = (0.0, 0.75, 1.0, 1.25, 1.5, 1e9)  # how far a sole reaches, over the rim's slope


def estimator_alone(rec: Recorded, corrections: dict) -> dict:
    """The estimator's own error, the length learner left out: after the first 5 landings each
    foot in contact matched to the nearest contact placed under that foot's true length (within
    MATCH_MM), grouped by how far the sole reaches on the mat plane (its centroid's distance
    plus its farther end) over the resting rim's slope: bin -> (X, Y, Z) errors."""
    depth = corrections["offset"].depth_model()
    tp = rec.spec.scene.trampoline
    rim_slope = tp.mat_radius_mm / tp.mat_distance_mm
    truth_l = landings_from_frames(rec.truth, rec.fps)
    start = truth_l[SKIP_LANDINGS - 1].contact_end_frame + 1 if len(truth_l) >= SKIP_LANDINGS else len(rec.truth)
    out: dict = {b: [] for b in zip(REACH_BINS, REACH_BINS[1:])}
    for i in range(start, len(rec.truth)):
        for f in rec.truth[i]:
            if not f.in_contact:
                continue
            best, bd = None, MATCH_MM
            for c in rec.learned[i]:
                if c.plane is None:
                    continue
                x, y, z = depth.locate(c.plane, rec.spec.lengths[f.foot])
                d = math.hypot(x - f.x_mm, y - f.y_mm)
                if d < bd:
                    best, bd = (x - f.x_mm, y - f.y_mm, max(z, 0.0) - f.z_mm, c.plane), d
            if best is None:
                continue
            p = best[3]
            reach = (math.hypot(p.u, p.v) + max(p.ends)) / rim_slope
            out[next(b for b in out if reach < b[1])].append(best[:3])
    return out


def sole_edge_offset(rec: Recorded, corrections: dict) -> float:
    """The edge offset the session's soles show (mm, a length at the mat, ``SizeModel.offset_mm``'s
    meaning): after the first 5 landings, the median over frames of (lens-to-sole distance x plane
    length - true length) of each foot in contact whose sole reaches less than 0.75 of the rim's
    slope (clear of the rim's own errors); nan when there is none. The fitted correction assumes
    the jig's: where a sole shows another, it reads that much off in length with its true length."""
    depth = corrections["offset"].depth_model()
    tp = rec.spec.scene.trampoline
    rim_slope = tp.mat_radius_mm / tp.mat_distance_mm
    truth_l = landings_from_frames(rec.truth, rec.fps)
    start = truth_l[SKIP_LANDINGS - 1].contact_end_frame + 1 if len(truth_l) >= SKIP_LANDINGS else len(rec.truth)
    shown = []
    for i in range(start, len(rec.truth)):
        for f in rec.truth[i]:
            if not f.in_contact:
                continue
            length = rec.spec.lengths[f.foot]
            best, bd = None, MATCH_MM
            for c in rec.learned[i]:
                if c.plane is None:
                    continue
                x, y, _ = depth.locate(c.plane, length)
                d = math.hypot(x - f.x_mm, y - f.y_mm)
                if d < bd:
                    best, bd = c.plane, d
            if best is None or (math.hypot(best.u, best.v) + max(best.ends)) / rim_slope >= 0.75:
                continue
            shown.append((depth.mat_distance_mm - f.z_mm) * best.length - length)
    return float(np.median(shown)) if shown else float("nan")


def rmse(v: list) -> float:
    return math.sqrt(sum(v) / len(v)) if v else float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sessions", type=int, default=4)
    ap.add_argument("--duration", type=float, default=40.0, help="seconds per session")
    ap.add_argument("--seed", type=int, default=12)
    ap.add_argument("--fit-frames", type=int, default=3, help="jig frames per reference for the fits")
    ap.add_argument("--camera", type=Path, default=ROOT / "config" / "sim" / "camera.json")
    ap.add_argument("--cache", type=Path, help="keep the rendered, estimated sessions in this folder "
                    "(pickles) and reuse them: for trying analytics changes")
    ap.add_argument("--frames", type=Path, help="keep the rendered frames in this folder (PNG) and "
                    "estimate from them: for trying estimator changes without rendering again")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    camera = load_camera(args.camera)
    cached = None
    if args.cache is not None:
        key = args.cache / f"feet-{args.sessions}-{args.duration:g}-{args.seed}-{args.fit_frames}.pickle"
        if key.is_file():
            cached = pickle.loads(key.read_bytes())
    corrections = cached["corrections"] if cached else fit_both(camera, args.fit_frames)
    for m, c in corrections.items():
        k = c.coefficients
        print(f"fit {m}: D {k['mat_distance_fit_mm']:.2f} mm, size_scale {k['size_scale']:.4f}, "
              f"size_offset {k.get('size_offset_mm', 0.0):+.2f} mm, in-sample 3-D "
              f"{c.fit_stats['in_sample_rmse_3d_mm']:.2f} mm")
    estimators = {m: Estimator(camera, c) for m, c in corrections.items()}
    settings = AnalyticsSettings()
    recs = cached["recs"] if cached else []
    for k, spec in enumerate(session_specs(args.sessions, args.seed)):
        if not cached:
            recs.append(record(spec, args.duration, estimators, args.frames))
        n_land = len(landings_from_frames(recs[k].truth, recs[k].fps))
        print(f"session {spec.name}: {len(recs[k].truth)} frames, {n_land} landings")
    if args.cache is not None and not cached:
        args.cache.mkdir(parents=True, exist_ok=True)
        key.write_bytes(pickle.dumps({"corrections": corrections, "recs": recs}))
    print(f"(rendered and estimated in {time.perf_counter() - t0:.0f} s)")
    print()
    header = (f"{'typed':>6} {'method':>8} | {'3-D RMSE worse foot':>19} {'both':>6} {'Z bias L/R':>13} | "
              f"{'landing |dZ|':>12} | {'length err L/R %':>17} {'state':>17} | miss/pressed extra")
    print(header)
    print("-" * len(header))
    for name, factor in CASES:
        for method in ("learned", "today"):
            worst, pooled, bias_l, bias_r, land, lerr, states = [], [], [], [], [], [], []
            misses = pressed = extras = 0
            for rec in recs:
                true_mean = 0.5 * (rec.spec.lengths["left"] + rec.spec.lengths["right"])
                typed = None if factor is None else true_mean * factor
                s = run_case(rec, method, typed, corrections, settings)
                worst.append(max(rmse(s.sq["left"]), rmse(s.sq["right"])))
                pooled.extend(s.sq["left"] + s.sq["right"])
                bias_l.append(float(np.mean(s.dz["left"])) if s.dz["left"] else float("nan"))
                bias_r.append(float(np.mean(s.dz["right"])) if s.dz["right"] else float("nan"))
                land.extend(abs(e) for e in s.landing_err)
                misses += s.misses
                pressed += s.pressed
                extras += s.extras
                for side in ("left", "right"):
                    fl = s.lengths.get(side)
                    if fl is not None:
                        lerr.append(100.0 * (fl.length_mm / rec.spec.lengths[side] - 1.0))
                        states.append(fl.state)
            ler = (f"{max(lerr, key=abs):+6.2f} max {np.mean(np.abs(lerr)):4.2f} mean" if lerr else "-")
            st = ",".join(sorted(set(states))) if states else "-"
            print(f"{name:>6} {method:>8} | {max(worst):8.2f} max {np.mean(worst):5.2f} avg {rmse(pooled):6.2f} "
                  f"{_finite_mean(bias_l):+6.2f}/{_finite_mean(bias_r):+6.2f} | {np.mean(land) if land else float('nan'):8.2f} mm | "
                  f"{ler:>17} {st:>17} | {misses}/{pressed} {extras}")
    print()
    print("by the foot's true depth (both feet, all sessions, after the first 5 landings):")
    for name, factor in (("true", 1.0), ("+10%", 1.1), ("none", None)):
        for method in ("learned", "today"):
            acc = {b: ([], [], 0, 0) for b in BANDS}
            for rec in recs:
                true_mean = 0.5 * (rec.spec.lengths["left"] + rec.spec.lengths["right"])
                typed = None if factor is None else true_mean * factor
                sc = run_case(rec, method, typed, corrections, settings)
                for b, (q, z, m, p) in sc.bands.items():
                    a = acc[b]
                    acc[b] = (a[0] + q, a[1] + z, a[2] + m[0], a[3] + p[0])
            cells = []
            for (lo, hi), (q, z, m, p) in acc.items():
                label = f"{lo:.0f}-{hi:.0f}" if hi < 1e8 else f">={lo:.0f}"
                bias = float(np.mean(z)) if z else float("nan")
                cells.append(f"Z {label} mm: 3-D {rmse(q):5.2f} bias {bias:+5.2f} miss {m}/{p}")
            print(f"{name:>6} {method:>8} | " + " | ".join(cells))
    print()
    for rec in recs:
        s = run_case(rec, "learned", None, corrections, settings)
        desc = "; ".join(f"{k} {v.length_mm:.1f}+-{v.sigma_mm:.1f} mm ({v.state}, {v.evidence} ends)"
                         for k, v in s.lengths.items())
        print(f"{rec.spec.name}: true L {rec.spec.lengths['left']:.1f} R {rec.spec.lengths['right']:.1f}; "
              f"learned from none: {desc}")
    print()
    print("the estimator alone (each foot placed under its own true length), by how far the sole "
          "reaches over the rim's slope:")
    acc = {b: [] for b in zip(REACH_BINS, REACH_BINS[1:])}
    for rec in recs:
        for b, e in estimator_alone(rec, corrections).items():
            acc[b].extend(e)
    cells = []
    for (lo, hi), e in acc.items():
        a = np.array(e, float).reshape(-1, 3)
        label = f"{lo:.2f}-{hi:.2f}" if hi < 1e8 else f">={lo:.2f}"
        if not len(a):
            continue
        cells.append(f"{label}: n {len(a)}, 3-D {math.sqrt(float((a ** 2).sum(axis=1).mean())):.2f} "
                     f"(XY {math.sqrt(float((a[:, :2] ** 2).sum(axis=1).mean())):.2f}, Z bias "
                     f"{a[:, 2].mean():+.2f} sd {a[:, 2].std():.2f})")
    allv = np.array([v for e in acc.values() for v in e], float).reshape(-1, 3)
    if len(allv):
        print("  all: 3-D %.2f mm, Z bias %+.2f | " % (math.sqrt(float((allv ** 2).sum(axis=1).mean())),
                                                       allv[:, 2].mean()) + " | ".join(cells))
    else:
        print("  no foot in contact after the first 5 landings")
    fitted = corrections["offset"].coefficients.get("size_offset_mm", 0.0)
    print(f"  the soles' edge offset (length at the mat, where the sole reaches < 0.75 of the rim's slope; "
          f"the jig's fit {fitted:+.2f} mm): " + ", ".join(
              f"{rec.spec.name.split()[0]} {sole_edge_offset(rec, corrections):+.2f}" for rec in recs) + " mm")
    print(f"(total {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
