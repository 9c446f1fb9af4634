"""The whole per-frame path on synthetic frames rendered through a known camera."""

from dataclasses import replace

import numpy as np
import pytest
from est_scenes import CAMERA, MAT_DISTANCE, render, sole_centroid

from estimator.contact import FrameEstimate
from estimator.correction import Correction
from estimator.pipeline import Estimator, EstimatorSettings
from estimator.shadow import ShadowFinder, ShadowParams, find_mat_region


def default_estimator(size=100.0):
    return Estimator(CAMERA, Correction.nominal("default", MAT_DISTANCE, size))


@pytest.mark.parametrize("xyz", [(0, 0, 0), (100, 50, 30), (-200, -150, 90), (0, -300, 30)])
def test_default_mode_recovers_position_and_depth(xyz):
    frame = render([xyz], noise=2.0, gradient=0.3)
    est = default_estimator().process(frame)
    assert isinstance(est, FrameEstimate) and len(est.contacts) == 1
    c = est.contacts[0]
    assert np.hypot(c.x_mm - xyz[0], c.y_mm - xyz[1]) < 2.0
    assert abs(c.z_mm - xyz[2]) < 2.0
    assert 0.5 < c.confidence <= 1.0
    # Every stage of the chain timed, in the order it ran.
    assert list(est.stage_ns) == ["region", "blobs", "edges", "plane", "shapes", "contacts"]


def test_sub_pixel_outline_lies_on_the_projected_circle():
    xyz = (120.0, -40.0, 45.0)
    frame = render([xyz], noise=1.0)
    shadow = ShadowFinder(find_mat_region(frame)).find(frame)[0]
    rays = CAMERA.unproject(shadow.outline)
    h = MAT_DISTANCE - xyz[2]
    pts = rays[:, :2] / rays[:, 2:] * h
    radius = np.hypot(pts[:, 0] - xyz[0], pts[:, 1] - xyz[1])
    # 0.5 mm at this range is about a fifth of a pixel.
    assert np.abs(np.median(radius) - 50.0) < 0.5
    assert np.std(radius) < 1.0


def test_two_contacts_largest_first():
    frame = render([(-150, 0, 10), (150, 0, 80)], noise=1.0)
    est = default_estimator().process(frame)
    assert len(est.contacts) == 2
    assert est.contacts[0].area_px >= est.contacts[1].area_px
    assert est.contacts[0].x_mm > 0  # the deeper one is nearer the camera: larger
    assert abs(est.contacts[1].x_mm + 150) < 3


@pytest.mark.parametrize("method", ["default", "paper"])
def test_no_foot_no_contact(method):
    est = Estimator(CAMERA, Correction.nominal(method, MAT_DISTANCE, 100.0))
    # (The paper's global Otsu split follows a strong lighting gradient; the default mode's
    # lit-level model does not: see test_default_mode_recovers_position_and_depth.)
    for frame in (render([], noise=2.0, gradient=0.1 if method == "paper" else 0.4), np.zeros((480, 640, 3), np.uint8),
                  np.full((480, 640, 3), 255, np.uint8), np.full((480, 640, 3), 128, np.uint8)):
        assert est.process(frame).contacts == ()


def test_a_hovering_foot_shadow_is_not_a_contact():
    frame = render([], noise=2.0, hover=[(50.0, 0.0, 70.0, 0.4)])
    assert default_estimator().process(frame).contacts == ()
    both = render([(50.0, 0.0, 0.0)], noise=2.0, hover=[(-150.0, 0.0, 70.0, 0.4)])
    contacts = default_estimator().process(both).contacts
    assert len(contacts) == 1 and abs(contacts[0].x_mm - 50) < 2


def test_with_contact_size_scales_depth_geometry():
    # A 80 mm contact, estimated as if it were 100 mm, comes out too far; told its size, right.
    frame = render([(0.0, 0.0, 40.0)], contact_size=80.0, noise=1.0)
    wrong = default_estimator(100.0).process(frame).contacts[0]
    right = default_estimator(100.0).with_contact_size(80.0).process(frame).contacts[0]
    assert abs(right.z_mm - 40.0) < 2.0
    assert wrong.z_mm < 0.5  # clamped: a 100 mm contact that small would lie below the mat


def test_paper_mode_detects_and_orders_like_the_paper():
    est = Estimator(CAMERA, Correction.nominal("paper", MAT_DISTANCE, 100.0))
    contacts = est.process(render([(0.0, 0.0, 0.0)], noise=1.0)).contacts
    assert len(contacts) == 1
    c = contacts[0]
    # Uncorrected, at the centre the similarity ratio is nearly right already.
    assert abs(c.x_mm) < 1.5 and abs(c.y_mm) < 1.5 and abs(c.z_mm) < 6.0


def test_paper_points_and_image_undistortion_agree():
    frame = render([(80.0, 60.0, 30.0)], noise=1.0)
    corr = Correction.nominal("paper", MAT_DISTANCE, 100.0)
    a = Estimator(CAMERA, corr).process(frame).contacts[0]
    b = Estimator(CAMERA, corr, EstimatorSettings(paper_undistort="image")).process(frame).contacts[0]
    assert abs(a.x_mm - b.x_mm) < 1.5 and abs(a.y_mm - b.y_mm) < 1.5 and abs(a.z_mm - b.z_mm) < 3.0


def test_bad_frames_are_value_errors():
    est = default_estimator()
    with pytest.raises(ValueError, match="480, 640, 3"):
        est.process(np.zeros((480, 640), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        est.process(np.zeros((480, 640, 3), np.float32))
    with pytest.raises(ValueError, match="positive"):
        est.with_contact_size(float("nan"))


@pytest.mark.parametrize("sole", [(60.0, -40.0, 35.0, 260.0, 100.0, 0.4), (-150.0, 120.0, 70.0, 240.0, 90.0, 2.0)])
def test_a_foot_sole_is_located_at_its_centroid_and_depth_by_its_length(sole):
    x, y, z, length, width, heading = sole
    frame = render([], soles=[sole], noise=1.5, gradient=0.2)
    est = Estimator(CAMERA, Correction.nominal("default", MAT_DISTANCE, 100.0)).with_contact_size(length)
    contacts = est.process(frame).contacts
    assert len(contacts) == 1
    dx, dy = sole_centroid(length, width, heading)
    c = contacts[0]
    assert np.hypot(c.x_mm - (x + dx), c.y_mm - (y + dy)) < 2.0
    assert abs(c.z_mm - z) < 2.5
    assert c.ellipse.major > 2.0 * c.ellipse.minor


def test_a_contact_inside_the_hole_of_a_dark_ring_is_found():
    # The contact is an island in another dark blob's hole: an outer boundary that
    # RETR_EXTERNAL leaves out (this used to raise a KeyError on random-noise frames).
    xyz = (40.0, -30.0, 20.0)
    frame = render([xyz], noise=1.0)
    cx, cy = CAMERA.project(np.array([[xyz[0], xyz[1], MAT_DISTANCE - xyz[2]]]))[0]
    rows, cols = np.mgrid[0:480, 0:640]
    r = np.hypot(cols - cx, rows - cy)
    ring = (r > 45) & (r < 60)
    frame[ring] = (frame[ring] * 0.12).astype(np.uint8)
    contacts = default_estimator().process(frame).contacts
    near = [c for c in contacts if np.hypot(c.x_mm - xyz[0], c.y_mm - xyz[1]) < 2.0]
    assert len(near) == 1 and abs(near[0].z_mm - xyz[2]) < 2.0


@pytest.mark.parametrize("rotvec", [(0.0, 0.0, 0.0), (0.03, -0.02, 0.4)])
def test_the_per_frame_plane_map_agrees_with_the_rays_that_fitting_uses(rotvec):
    # process() looks outline points up in a plane map; measure() + locate_all() (the
    # correction fit's path) unprojects them exactly. Same geometry, same answer up to the
    # lookup's 1/32-pixel grid (a few hundredths of a millimetre, mostly in Z).
    corr = Correction.nominal("default", MAT_DISTANCE, 100.0)
    corr = replace(corr, coefficients={**corr.coefficients, "rot_x": rotvec[0],
                                       "rot_y": rotvec[1], "rot_z": rotvec[2]})
    est = Estimator(CAMERA, corr)
    for xyz in [(0.0, 0.0, 0.0), (150.0, -90.0, 45.0), (-60.0, 280.0, 85.0), (-250.0, -160.0, 10.0)]:
        frame = render([xyz], noise=1.0, rotvec=rotvec)
        fast = est.process(frame).contacts
        exact = est.locate_all(est.measure(frame))
        assert len(fast) == len(exact) == 1
        x, y, z = exact[0]
        np.testing.assert_allclose([fast[0].x_mm, fast[0].y_mm, fast[0].z_mm], [x, y, max(z, 0.0)],
                                   atol=0.05)


@pytest.mark.parametrize("downscale", [1, 2, 3, 8])
def test_any_grid_step_finds_the_same_contact(downscale):
    # The rays' sample window follows the grid step (a coarse outline point lies up to
    # downscale * sqrt(2) px inside the edge); a configured step must not break the finder.
    settings = EstimatorSettings(shadow=ShadowParams(downscale=downscale))
    est = Estimator(CAMERA, Correction.nominal("default", MAT_DISTANCE, 100.0), settings)
    for xyz in [(100.0, 50.0, 30.0), (0.0, -300.0, 30.0)]:
        contacts = est.process(render([xyz], noise=2.0, gradient=0.3)).contacts
        assert len(contacts) == 1
        c = contacts[0]
        assert np.hypot(c.x_mm - xyz[0], c.y_mm - xyz[1]) < 2.0 and abs(c.z_mm - xyz[2]) < 2.0


def test_the_50_percent_edge_does_not_move_with_contrast_or_exposure():
    # The outline sits halfway between the shadow's and the lit mat's levels: a darker or lighter
    # contact, a brighter or dimmer room give the same position and depth.
    est = default_estimator()
    xyz = (120.0, -80.0, 40.0)
    got = np.array([[c.x_mm, c.y_mm, c.z_mm] for level in (0.05, 0.12, 0.2) for lit in (120.0, 220.0)
                    for c in est.process(render([xyz], noise=1.5, shadow_level=level, lit=lit)).contacts])
    assert got.shape == (6, 3)
    assert np.ptp(got[:, :2], axis=0).max() < 0.3 and np.ptp(got[:, 2]) < 0.4
    assert np.abs(got - xyz).max() < 1.0


@pytest.mark.parametrize("method", ["default", "paper"])
def test_a_contact_size_per_frame_equals_an_estimator_built_for_it(method):
    # The session's foot length applied per frame gives exactly what a rebuilt estimator gives.
    frame = render([(-150, 0, 10), (150, 0, 60)], noise=1.0)
    est = Estimator(CAMERA, Correction.nominal(method, MAT_DISTANCE, 100.0))
    assert len(est.process(frame).contacts) == 2
    for size in (90.0, 110.0):
        assert est.process(frame, size).contacts == est.with_contact_size(size).process(frame).contacts
    assert est.process(frame, 100.0).contacts == est.process(frame).contacts


def test_contact_sizes_are_checked():
    frame = render([(0, 0, 20)], noise=1.0)
    est = default_estimator()
    for bad in (0.0, -5.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="contact size"):
            est.process(frame, bad)


def test_paper_mode_times_its_stages():
    est = Estimator(CAMERA, Correction.nominal("paper", MAT_DISTANCE, 100.0))
    assert list(est.process(render([(0, 0, 0)], noise=1.0)).stage_ns) == ["masks", "outlines", "primes", "contacts"]


def test_a_frame_with_padded_rows_gives_the_same_contacts_as_its_copy():
    """A camera's buffer may have padded rows (picamera2's strides), so a frame can be a view:
    the compiled ray stage takes any layout (its signature is fixed at import, a C-only one
    would refuse such a frame), and reads the same pixels."""
    frame = render([(100, 50, 30), (-150, -60, 60)], noise=2.0)
    padded = np.zeros((frame.shape[0], frame.shape[1] + 16, 3), np.uint8)
    padded[:, : frame.shape[1]] = frame
    view = padded[:, : frame.shape[1]]
    assert not view.flags.c_contiguous
    a = default_estimator().process(frame).contacts
    b = default_estimator().process(view).contacts
    assert len(a) == 2 and a == b
