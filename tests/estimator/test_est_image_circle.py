"""The image circle from the images: bright textured surrounds, circles of the scene's own,
circles cut by the frame."""

import math

import numpy as np
import pytest

from estimator.image_circle import content_box, find_image_circle


def _views(cx, cy, r, *, size=(640, 480), n=6, surround="texture", inner_rim=None, seed=0, rim_dn=80.0):
    w, h = size
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    d = np.hypot(xx - cx, yy - cy)
    if surround == "texture":  # one static texture, brighter than the lens' dim edge in places
        tex = 60 + 50 * np.sin(xx / 9.0) * np.cos(yy / 13.0) + rng.normal(0, 8, (h, w))
    elif surround == "bright":  # brighter than the lens' rim all round (overlay, stray light)
        tex = 150 + 40 * np.sin(xx / 9.0) * np.cos(yy / 13.0) + rng.normal(0, 8, (h, w))
    else:
        tex = np.full((h, w), 3.0)
    views = []
    for _ in range(n):
        scene = 170 - (170 - rim_dn) * (d / r) ** 4  # vignetting down to rim_dn at the edge
        if inner_rim is not None:  # a bright ceiling with a sharp rim of its own
            scene = np.where(d < inner_rim, scene + 60, scene - 20)
        bx, by = rng.uniform(cx - r / 2, cx + r / 2), rng.uniform(cy - r / 2, cy + r / 2)
        board = (np.abs(xx - bx) < 40) & (np.abs(yy - by) < 30)
        scene = np.where(board, np.where((np.floor(xx / 10) + np.floor(yy / 10)) % 2 == 0, 20, 230), scene)
        img = np.where(d <= r, scene, tex) + rng.normal(0, 2, (h, w))
        views.append(np.clip(img, 0, 255).astype(np.uint8))
    return views


@pytest.mark.parametrize("surround", ["texture", "black"])
def test_circle_inside_the_frame_with_any_surround(surround):
    c = find_image_circle(_views(322.0, 238.0, 215.0, surround=surround))
    assert c is not None and c.inside_frame
    assert (c.cx, c.cy, c.radius) == pytest.approx((322.0, 238.0, 215.0), abs=1.5)
    # Where the texture is brighter than the dim edge the edge is a rise, not a drop: unseen.
    assert 0 < c.sigma_radius_px < 1.5 and c.arc_fraction > (0.5 if surround == "texture" else 0.9)


def test_circle_cut_by_the_frame_is_fitted_to_its_visible_arcs():
    c = find_image_circle(_views(330.0, 236.0, 300.0))
    assert c is not None and not c.inside_frame
    assert (c.cx, c.cy, c.radius) == pytest.approx((330.0, 236.0, 300.0), abs=2.5)


@pytest.mark.parametrize("surround", ["texture", "black", "bright"])
def test_a_circle_cut_by_the_frame_reports_an_uncertainty_that_covers_its_error(surround):
    """Its top and bottom beyond the frame (57 % of its edge in it). The uncertainty used to be
    the edge points' scatter alone: a radius 0.12 px off was reported +-0.01 px (black surround)."""
    c = find_image_circle(_views(330.0, 236.0, 300.0, surround=surround))
    assert c is not None and not c.inside_frame
    assert abs(c.radius - 300.0) <= 3 * c.sigma_radius_px
    assert math.hypot(c.cx - 330.0, c.cy - 236.0) <= 3 * c.sigma_centre_px
    assert c.sigma_radius_px < 1.0 and c.sigma_centre_px < 1.0  # and still pins it


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_a_simulated_lens_whose_circle_is_cut_by_the_frame_is_within_its_uncertainty(tmp_path):
    """A 160 degree lens rendered with its image circle 1.3x the frame's height (its top and
    bottom beyond the frame): the circle found, and its reported uncertainty covering the
    error. Before, r 310.75 px for 310.70 was reported +-0.01 px."""
    import cv2

    from estimator.calibration import corner_candidates
    from simulator.lens import FisheyeCamera, lens_for_fov
    from simulator.scene import MountParams, SceneParams
    from simulator.writers import write_board_set

    lens = lens_for_fov(160.0, projection="equisolid", circle_fraction=1.3)
    write_board_set(tmp_path, count=6, seed=3, scene=SceneParams(lens=lens), max_theta_deg=70.0)
    images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(tmp_path.glob("board_*.png"))]
    lit = np.concatenate([c for img in images for c in corner_candidates(img, (9, 6)).values()])
    c = find_image_circle(images, lit_points=lit)
    # The lit disk's edge: where the renderer's fade over the lens' last 0.8 degrees is half way.
    edge = lens.fx * float(FisheyeCamera.from_params(lens, MountParams()).distort(np.radians(lens.max_theta_deg - 0.4)))
    assert c is not None and not c.inside_frame and c.arc_fraction < 0.7
    assert abs(c.radius - edge) <= 3 * c.sigma_radius_px and c.sigma_radius_px < 1.0
    assert math.hypot(c.cx - lens.cx, c.cy - lens.cy) <= 3 * c.sigma_centre_px and c.sigma_centre_px < 1.0


def test_a_scene_circle_inside_the_lens_circle_is_not_taken_when_boards_lie_beyond_it():
    views = _views(320.0, 240.0, 220.0, inner_rim=170.0, surround="black")
    lit = np.array([[320.0 + 200.0, 240.0], [320.0, 240.0 - 195.0]])  # corners seen beyond the rim
    c = find_image_circle(views, lit_points=lit)
    assert c is not None and c.radius == pytest.approx(220.0, abs=2.0)


def test_letterbox_padding_is_not_picture():
    views = [np.pad(v, ((0, 0), (20, 20))) for v in _views(300.0, 240.0, 200.0, size=(600, 480))]
    assert content_box(views) == (20, 0, 620, 480)
    c = find_image_circle(views)
    assert c is not None and c.radius == pytest.approx(200.0, abs=1.5) and c.cx == pytest.approx(320.0, abs=1.5)


def test_a_dark_rim_in_a_bright_surround_is_found_by_its_rise():
    """The scene dark at the lens' rim (20 DN), the surround bright: the edge rises outward all
    round. Looking only for drops found a circle far inside it (or none)."""
    c = find_image_circle(_views(330.0, 236.0, 220.0, surround="bright", rim_dn=20.0))
    assert c is not None and c.inside_frame and c.arc_fraction > 0.9
    assert (c.cx, c.cy, c.radius) == pytest.approx((330.0, 236.0, 220.0), abs=1.5)
