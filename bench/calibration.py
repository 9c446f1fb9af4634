"""Ours vs plain ``cv2.fisheye.calibrate`` on each checkerboard set, same views.

    .venv/bin/python bench/calibration.py [--sets real,real640,textured,small,sim160,sim190,sim220,unseen] [--work DIR]
    .venv/bin/python bench/calibration.py --against-sim-lens config/sim/camera.json,new.json

For each set: the views in which either OpenCV detector finds the board; ``cv2.fisheye.calibrate``
with ``findChessboardCornersSB`` corners and with classic + ``cornerSubPix`` corners
(``estimator.calibration.opencv_baseline``, which the tests use too); then our ``calibrate_camera`` on the same images. Prints views used, RMS, the ratio to
the better OpenCV figure (the issue's target: <= 1.25), max_angle_deg and why, the image circle,
and for simulated lenses the focal length and centre against the renderer's.

Sets: the shared real photos (``../shared/data/real-fisheye``) at full size and letterboxed to
640x480; two honest variants of them: ``textured`` (the surround of the image circle replaced
by a static bright texture with burnt-in text, which a threshold takes for image) and ``small``
(the views scaled to 0.6, another resolution); and simulated lenses of 160 (equisolid),
190 (equidistant) and 220 degrees (the simulator's own lens), 12 views each; and ``unseen``, a lens
the code was never tuned on (``unseen_lens``: 200 degrees, stereographic-like, 1280x960, principal
point off centre, bright textured surround), 10 views.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from estimator.calibration import calibrate_camera, opencv_baseline  # noqa: E402
from simulator.surround import textured_surround  # noqa: E402

SHARED = ROOT.parent.parent / "shared" / "data" / "real-fisheye"
if not SHARED.exists():
    SHARED = Path("/work/shared/data/real-fisheye")


def load_set(folder: Path) -> tuple[list[np.ndarray], tuple[int, int], float, dict | None]:
    meta = json.loads((folder / "board.json").read_text())
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(folder.glob("*.png"))]
    truth = folder / "board_truth.json"
    lens = folder / "lens.json"
    info = json.loads(lens.read_text()) if lens.exists() else None
    if info is not None and truth.exists():
        info["truth"] = json.loads(truth.read_text())
    return images, tuple(meta["inner_corners"]), float(meta["square_mm"]), info


def textured(images: list[np.ndarray], circle: tuple[float, float, float], seed: int = 0) -> list[np.ndarray]:
    """The views with everything outside ``circle`` replaced by one static texture (bright
    blotches, stripes and text, like a camera's overlay or stray light): the same in every view."""
    return textured_surround(images, circle, seed, blur_sigma=1.0, labels=6, label_scale=1.0,
                             label_origin=(10, 30), label_step=(40, 120))


def simulated(work: Path, fov: float, count: int = 12, seed: int = 5) -> Path:
    from simulator.lens import lens_for_fov
    from simulator.scene import LensParams, SceneParams
    from simulator.writers import write_board_set

    out = work / f"sim{fov:.0f}"
    if (out / "lens.json").exists():
        return out
    if fov == 220:
        lens = LensParams()
    else:
        lens = lens_for_fov(fov, projection="equisolid" if fov < 180 else "equidistant")
    scene = SceneParams(lens=lens)
    write_board_set(out, count=count, seed=seed, scene=scene, max_theta_deg=min(100.0, fov / 2 - 10))
    (out / "lens.json").write_text(json.dumps({"fx": lens.fx, "fy": lens.fy, "cx": lens.cx, "cy": lens.cy,
                                               "max_theta_deg": lens.max_theta_deg}))
    return out


def unseen_lens():
    """A lens the code was never tuned on: a 200 degree stereographic-like curve (the
    simulator's is close to equidistant), 1280x960, the principal point (+31, -22) px off the
    image centre, the image circle 0.9 of the height (so it sits inside the frame, off-centre)."""
    from simulator.lens import lens_for_fov

    return lens_for_fov(200.0, width=1280, height=960, projection="stereographic", circle_fraction=0.9,
                        centre_offset=(31.0, -22.0))


def simulated_unseen(work: Path, count: int = 10, seed: int = 7) -> Path:
    """``unseen_lens()``'s board views with a bright textured surround (``textured``) instead of
    the renderer's black one."""
    from simulator.lens import FisheyeCamera
    from simulator.scene import MountParams, SceneParams
    from simulator.writers import write_board_set

    out = work / "unseen"
    if (out / "lens.json").exists():
        return out
    lens = unseen_lens()
    write_board_set(out, count=count, seed=seed, scene=SceneParams(lens=lens), max_theta_deg=90.0)
    paths = sorted(out.glob("*.png"))
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in paths]
    edge_px = lens.fx * float(FisheyeCamera.from_params(lens, MountParams()).distort(np.radians(lens.max_theta_deg)))
    for p, img in zip(paths, textured(images, (lens.cx, lens.cy, edge_px + 1.0), seed=seed), strict=True):
        cv2.imwrite(str(p), img)
    (out / "lens.json").write_text(json.dumps({"fx": lens.fx, "fy": lens.fy, "cx": lens.cx, "cy": lens.cy,
                                               "max_theta_deg": lens.max_theta_deg}))
    return out


def run_set(name: str, images: list[np.ndarray], pattern: tuple[int, int], square: float, info: dict | None) -> None:
    h, w = images[0].shape
    base = opencv_baseline(images, pattern, square)
    sb, cl, best = base.sb, base.classic, base.best
    t0 = time.perf_counter()
    cal = calibrate_camera(images, pattern, square)
    dt = time.perf_counter() - t0
    ratio = f"{cal.rms_px / best[0]:.2f}" if best else "n/a"
    fmt = lambda r: "failed" if r is None else f"{r[0]:.3f} px ({r[1]} views)"  # noqa: E731
    cam = cal.camera
    print(f"{name} ({w}x{h}, {len(images)} views, board in {base.views_with_board} by OpenCV's detectors):")
    print(f"  ours:  {cal.rms_px:.3f} px, {len(cal.used)} views used ({len(cal.skipped)} skipped), "
          f"corners to {cal.max_off_axis_deg:.1f} deg, max_angle_deg {cam.max_angle_deg:.1f} ({cal.max_angle_reason}); "
          f"{dt:.0f} s")
    print(f"  cv2.fisheye: SB {fmt(sb)}, classic {fmt(cl)}; ours / better = {ratio}")
    for i, why in cal.skipped:
        print(f"    skipped {i}: {why}")
    c = cal.circle
    print("  image circle: " + ("not found" if c is None else
                                f"({c.cx:.1f}, {c.cy:.1f}) r {c.radius:.1f} +-{c.sigma_radius_px:.1f} px, "
                                f"edge over {100 * c.arc_fraction:.0f} %"))
    print(f"  camera: fx {cam.fx:.3f} fy {cam.fy:.3f} cx {cam.cx:.2f} cy {cam.cy:.2f}; "
          f"mat field {100 * cal.mat_coverage:.0f} % covered; warnings: {len(cal.warnings)}")
    if info is not None:
        print(f"  renderer: fx {info['fx']:.3f} ({100 * (cam.fx / info['fx'] - 1):+.3f} %), fy {info['fy']:.3f} "
              f"({100 * (cam.fy / info['fy'] - 1):+.3f} %), centre off by ({cam.cx - info['cx']:+.2f}, "
              f"{cam.cy - info['cy']:+.2f}) px; lens edge {info['max_theta_deg']:.0f} deg")


def lens_error(paths: list[str], angles=(30, 50, 65, 80, 95, 105)) -> None:
    """Each camera file against the simulator's own lens (intrinsics; the mounting is the
    corrections' business): the pixel error of projecting rays ``angles`` off-axis (mean over 72
    azimuths) and, below 90 degrees, the error of the unprojected ray where it meets the resting
    mat 255 mm above (50 degrees is the 300 mm ring)."""
    from formats.camera_file import load_camera
    from simulator.lens import FisheyeCamera
    from simulator.scene import LensParams, MountParams

    lens = LensParams()
    sim = FisheyeCamera.from_params(lens, MountParams())
    phi = np.radians(np.arange(72) * 5.0)
    print("| camera file | " + " | ".join(f"{a} deg" for a in angles) + " |")
    print("| --- |" + " --- |" * len(angles))
    for path in paths:
        cam = load_camera(path)
        cells = []
        for a in angles:
            t = np.radians(a)
            rays = np.stack([np.sin(t) * np.cos(phi), np.sin(t) * np.sin(phi), np.full(phi.size, np.cos(t))], axis=1)
            r = sim.distort(np.full(phi.size, t))
            truth = np.stack([lens.fx * r * np.cos(phi) + lens.cx, lens.fy * r * np.sin(phi) + lens.cy], axis=1)
            with np.errstate(all="ignore"):
                e_px = float(np.nanmean(np.hypot(*(cam.project(rays) - truth).T)))
                back = cam.unproject(truth)
            cell = f"{e_px:.3f} px"
            if a < 90:
                on_mat = lambda d: d[:, :2] * (255.0 / d[:, 2:3])  # noqa: E731
                cell += f", {float(np.nanmean(np.hypot(*(on_mat(back) - on_mat(rays)).T))):.2f} mm"
            cells.append(cell)
        print(f"| {path} (valid to {cam.max_angle_deg:.1f} deg) | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", default="real,real640,textured,small,sim160,sim190,sim220")
    ap.add_argument("--work", type=Path, default=Path("/tmp/bench-calibration"))
    ap.add_argument("--against-sim-lens", metavar="CAMERA.json,...",
                    help="instead: each camera file's error against the simulator's own lens")
    args = ap.parse_args()
    if args.against_sim_lens:
        lens_error(args.against_sim_lens.split(","))
        return
    args.work.mkdir(parents=True, exist_ok=True)
    real = SHARED / "urban_fisheye1"
    for name in args.sets.split(","):
        if name == "real":
            run_set(name, *load_set(real))
        elif name == "real640":
            run_set(name, *load_set(SHARED / "urban_fisheye1_640x480"))
        elif name == "textured":
            images, pattern, square, _ = load_set(real)
            # The lit disk's edge, as measured on this set (README: ~184 degrees).
            run_set(name, textured(images, (540.0, 365.0, 521.0)), pattern, square, None)
        elif name == "small":
            images, pattern, square, _ = load_set(real)
            small = [cv2.resize(i, (round(i.shape[1] * 0.6), round(i.shape[0] * 0.6)), interpolation=cv2.INTER_AREA)
                     for i in images]
            run_set(name, small, pattern, square, None)
        elif name == "unseen":
            run_set(name, *load_set(simulated_unseen(args.work)))
        elif name.startswith("sim"):
            run_set(name, *load_set(simulated(args.work, float(name[3:]))))
        else:
            raise SystemExit(f"unknown set {name!r}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
