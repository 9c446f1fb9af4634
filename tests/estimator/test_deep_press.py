"""A deep press near the edge: the deflected mat sags toward the lens inside its fixed rim, so
the sole is seen beyond the resting mat's outline in the image (up to ~4 degrees for a foot 160
mm deep with its toe 290 mm out). The estimator follows the fabric there and ends the shadow at
the deflected mat's own silhouette, instead of cutting the sole at the resting rim (which read
such a sole 20-50 mm too shallow, or put it 60 mm off). On rendered frames."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from estimator.pipeline import Estimator
from estimator.shadow import find_mat_region
from formats.camera_file import load_camera
from formats.correction_file import load_correction
from simulator.membrane import Load, Sole, sole_outline
from simulator.render import View, renderer_for
from simulator.scene import SceneParams

SIM = Path(__file__).resolve().parents[2] / "config" / "sim"


@pytest.fixture(scope="module")
def setup():
    est = Estimator(load_camera(SIM / "camera.json"), load_correction(SIM / "correction.json"))
    return renderer_for(SceneParams()), est


@pytest.mark.parametrize("shape, x, y, z, heading", [
    ("foot", 110.0, 40.0, 160.0, math.pi / 2),      # toe beyond the resting rim's circle
    ("foot", 130.0, -60.0, 130.0, math.pi / 2),     # heel beyond it
    ("barefoot", -100.0, -90.0, 140.0, -2.3),
])
def test_a_sole_seen_beyond_the_resting_rim_is_measured_whole(setup, shape, x, y, z, heading):
    renderer, est = setup
    sole = Sole(shape, 270.0, 100.0, heading)
    outline = sole_outline(sole, x, y)
    # The premise: part of the sole is seen beyond the resting mat's outline.
    assert (np.hypot(outline[:, 0], outline[:, 1]) / (renderer.D - z) > renderer.R / renderer.D).any()
    rng = np.random.default_rng(3)
    contacts = est.with_contact_size(270.0).process(
        renderer.render(View((Load(x, y, z, sole),)), 1.0, rng)).contacts
    assert len(contacts) == 1
    c = contacts[0]
    assert abs(c.z_mm - z) < 6.0, (c.z_mm, z)
    assert math.hypot(c.x_mm - x, c.y_mm - y) < 8.0, (c.x_mm, c.y_mm)


def test_the_resting_mat_keeps_its_region_and_sampling_grid(setup):
    """With no deep press the region is the resting mat's, its box starts on the same every-8th
    pixel grid as the resting mat's own box (the same pixels sampled as before the band beyond
    the rim was added), and the frame and springs beyond the rim are no contacts."""
    renderer, est = setup
    frame = renderer.render(View(), 1.0, np.random.default_rng(5))
    region = find_mat_region(frame)
    ys, xs = np.nonzero(region.mask)
    assert xs.min() % 8 == 0 and ys.min() % 8 == 0
    assert region.beyond is not None and region.beyond.shape == region.mask.shape
    assert not np.any((region.beyond > 0) & (region.mask > 0))
    assert est.process(frame).contacts == ()


def test_a_region_found_during_a_deep_press_at_the_rim_is_not_kept(setup):
    """The mat region is found again every mat_refresh_frames. Found on a frame where a deep
    press pulls the fabric beyond the resting rim, it held that bulge, and once the mat was back
    at rest the frame and bungees there were contacts (234 extras on the feet bench). The region
    is kept as it was and found again on a frame with no shadow at the rim."""
    renderer, est = setup
    est = est.replace_settings(mat_refresh_frames=2)
    rng = np.random.default_rng(0)
    empty = [renderer.render(View(), 1.0, rng) for _ in range(5)]
    soles = (Load(-40.0, 150.0, 150.0, Sole("foot", 280.0, 105.0, math.pi / 2)),
             Load(150.0, -20.0, 150.0, Sole("foot", 280.0, 105.0, 0.3)))
    deep = renderer.render(View(soles), 1.0, rng)
    assert est.process(empty[0]).contacts == () and est.process(empty[1]).contacts == ()
    assert len(est.process(deep, 280.0).contacts) == 2  # the third frame: the region is found again
    for frame in empty[2:]:
        assert est.process(frame).contacts == ()


def test_a_refresh_due_during_a_press_at_the_rim_waits_for_a_frame_without(setup, monkeypatch):
    """Found on every frame of a press at the rim (each such region is not kept), the mat region
    cost ~15 ms a frame (the estimator bench's p99): the refresh waits for a frame whose shadow
    does not reach the rim, at most REFRESH_WAIT_FRAMES (a bumped camera's region may see one on
    every frame), and the contacts are the same."""
    import estimator.modes as modes

    renderer, est = setup
    rng = np.random.default_rng(1)
    empty = renderer.render(View(), 1.0, rng)
    deep = renderer.render(View((Load(150.0, -20.0, 150.0, Sole("foot", 280.0, 105.0, 0.3)),)), 1.0, rng)
    finds = []
    real = modes.find_mat_region
    monkeypatch.setattr(modes, "find_mat_region", lambda *a, **k: finds.append(1) or real(*a, **k))
    est = est.replace_settings(mat_refresh_frames=3)
    assert est.process(empty).contacts == () and len(finds) == 1
    pressed = [est.process(deep, 280.0).contacts for _ in range(10)]
    assert len(finds) == 1 and all(len(c) == 1 for c in pressed)  # due from the 4th frame: waits
    assert est.process(empty).contacts == () and len(finds) == 2
    # A rim shadow on every frame: the wait ends and the region is found (this press leaves the
    # resting outline as it was: that region is kept).
    for _ in range(2 + modes.REFRESH_WAIT_FRAMES):  # 2 frames before it is due, then the wait
        assert len(est.process(deep, 280.0).contacts) == 1
        assert len(finds) == 2
    assert len(est.process(deep, 280.0).contacts) == 1 and len(finds) == 3
    assert est.process(empty).contacts == ()


def test_a_sole_ending_just_inside_the_rim_is_not_read_to_the_hem(setup):
    """The lit fabric between a sole's end and the dark hem beyond is a strip narrower than the
    blur: the ray rises on it but never to the shadow's 50 % level before it leaves the fabric.
    It is not the mat's silhouette (the fabric beyond the sole is seen): the edge is the rise to
    the strip. Read to the hem, this sole was 4.8 % long (Z +7.6 mm, Y -6 mm)."""
    renderer, est = setup
    sole = Sole("foot", 260.0, 100.0, math.pi / 2)
    outline = sole_outline(sole, 0.0, 200.0)
    # The premise: the sole ends inside the resting rim's cone, within a few mm of it.
    reach = np.hypot(outline[:, 0], outline[:, 1]).max() / (renderer.D - 70.0) / (renderer.R / renderer.D)
    assert 0.9 < reach < 1.0
    frame = renderer.render(View((Load(0.0, 200.0, 70.0, sole),)), 1.0, np.random.default_rng(3))
    (c,) = est.with_contact_size(260.0).process(frame).contacts
    assert abs(c.z_mm - 70.0) < 2.5, c.z_mm
    assert math.hypot(c.x_mm, c.y_mm - 200.0) < 2.5, (c.x_mm, c.y_mm)


def test_a_bare_foot_bent_by_the_lens_keeps_its_arch(setup):
    """Off the centre the lens bends a bare foot's print into a banana whose centre lies near or
    outside its concave side: rays from the centre crossed lit mat there, found no edge, and the
    outline bridged the arch (confidence 0.17, the fill of its ellipse gone). Rays follow the
    outline's normal where it turns away from the centre."""
    renderer, est = setup
    sole = Sole("barefoot", 270.0, 97.0, -1.993)
    frame = renderer.render(View((Load(-98.2, -21.6, 121.8, sole),)), 1.0, np.random.default_rng(3))
    (c,) = est.with_contact_size(270.0).process(frame).contacts
    assert c.confidence > 0.6, c.confidence
    assert abs(c.z_mm - 121.8) < 3.0 and math.hypot(c.x_mm + 98.2, c.y_mm + 21.6) < 4.0, c


def test_a_noisy_sample_in_a_dark_shadow_does_not_end_the_fabric():
    """Beyond the resting rim, a ray leaves the fabric where the colour stops being red. In a
    sole's shadow (red ~25 over green ~10 DN) one sample in ten failed red >= 2x green by sensor
    noise alone and cut the ray there: ragged sole ends beyond the rim (a 96 kg jumper's feet
    read 8.7 mm RMSE there, 7.3 with this)."""
    from estimator.rays import fabric_along

    shadow, noisy, hem = (9, 11, 26), (10, 15, 27), (60, 62, 70)
    ray = np.array([[shadow, shadow, noisy, shadow, shadow, hem, hem, hem]], np.uint8)
    fabric = fabric_along(ray)
    assert fabric[0].tolist() == [True] * 5 + [False] * 3  # leaves at the hem, not at the noise
    assert not fabric_along(np.array([[shadow, hem]], np.uint8))[0, 1]  # the last sample too
