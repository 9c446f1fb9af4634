import numpy as np
import pytest

from estimator.backprojection import (MatPose, locate_contacts, plane_points, plane_shapes,
                                      plane_shapes_of_points, polygon_moments, rotation_matrix)


def circle(cx, cy, r, n=96, start=0.0):
    t = start + np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], axis=1)


def rays_of_plane_points(pts, h):
    p = np.concatenate([pts, np.full((pts.shape[0], 1), h)], axis=1)
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def test_rotation_matrix_is_rodrigues():
    r = rotation_matrix((0.0, 0.0, np.pi / 2))
    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(rotation_matrix((0.1, -0.2, 0.3)) @ rotation_matrix((-0.1, 0.2, -0.3)),
                               np.eye(3), atol=1e-12)


def test_polygon_moments_of_a_rectangle_and_a_circle():
    rect = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 1.0], [0.0, 1.0]])
    c = circle(5.0, -2.0, 3.0)
    m = polygon_moments(np.concatenate([rect, c]), np.array([0, 4]))
    np.testing.assert_allclose(m.centre, [[2.0, 0.5], [5.0, -2.0]], atol=1e-9)
    assert m.length[0] == pytest.approx(4.0)
    assert m.length[1] == pytest.approx(6.0, rel=1e-3)
    assert m.axis_rad[0] % np.pi == pytest.approx(0.0, abs=1e-9)


def test_per_frame_and_batched_measures_agree():
    rng = np.random.default_rng(2)
    sets = [circle(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.1, 0.4),
                   start=rng.uniform(0, 6)) + rng.normal(0, 1e-4, (96, 2)) for _ in range(12)]
    pts = np.concatenate(sets)
    starts = np.arange(12) * 96
    batched = plane_shapes_of_points(pts, starts)
    for i in range(12):
        one = plane_shapes_of_points(sets[i], np.array([0]))
        np.testing.assert_allclose(one.centre[0], batched.centre[i], atol=1e-7)
        assert one.length[0] == pytest.approx(batched.length[i], rel=1e-5)


def test_a_disk_at_height_h_gives_depth_and_position():
    h = 200.0
    outline = circle(30.0, -40.0, 50.0)
    rays = rays_of_plane_points(outline, h)
    pose = MatPose((0.0, 0.0, 0.0), (0.0, 0.0), 255.0, 100.0)
    xyz, shapes = locate_contacts(rays, np.array([0]), pose)
    np.testing.assert_allclose(xyz[0], [30.0, -40.0, 55.0], atol=1e-6)
    assert shapes.ok[0]


def test_rays_that_miss_the_plane_are_left_out_and_too_few_fail():
    r = rotation_matrix((0.0, 0.0, 0.0))
    good = rays_of_plane_points(circle(0.0, 0.0, 50.0, n=20), 200.0)
    grazing = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.01]])
    _, hit = plane_points(np.concatenate([good, grazing]), r)
    assert hit.tolist() == [True] * 20 + [False, False]
    shapes = plane_shapes(np.concatenate([good, grazing, grazing]), np.array([0, 22]), r)
    assert shapes.ok.tolist() == [True, False]
    assert shapes.length[0] * 200.0 == pytest.approx(100.0, rel=1e-3)


def ellipse_outline(a, b, n, phase, angle):
    t = phase + np.linspace(0, 2 * np.pi, n, endpoint=False)
    p = np.stack([a * np.cos(t), b * np.sin(t)], axis=1)
    c, s = np.cos(angle), np.sin(angle)
    return p @ np.array([[c, -s], [s, c]]).T + np.array([0.3, -0.2])


@pytest.mark.parametrize("phase", [0.03, 0.07])
def test_a_soles_length_is_its_ends_not_its_farthest_samples(phase):
    """A sole's length is the extent of its outline along the axis; the outline is sampled every
    few pixels, and where no sample falls on a narrow end the farthest ones fell short of it
    (0.6 mm of a 250 mm sole sampled at 40 points: soles read shorter than the jig, whose length
    is its fitted ellipse's). Both paths (per frame, batched) reach the ends."""
    o = ellipse_outline(125.0, 45.0, 40, phase, 0.3)
    ax = 0.3
    farthest = o @ np.array([np.cos(ax), np.sin(ax)])
    assert farthest.max() - farthest.min() < 249.9  # the samples miss the ends
    one = plane_shapes_of_points(o, np.array([0]))
    batched = plane_shapes_of_points(np.concatenate([o] * 9), np.arange(9) * 40)  # > 8: numpy's path
    for shapes in (one, batched):
        assert shapes.length[0] == pytest.approx(250.0, abs=0.02)
        assert shapes.ends[0].sum() == pytest.approx(250.0, abs=0.02)


def test_an_end_beyond_the_resting_rim_is_taken_as_sampled():
    """Beyond the resting mat's outline an outline's end is the deflected mat's silhouette (or
    the field's edge), not a smooth end: it is not refined between samples, the end inside is."""
    o = ellipse_outline(125.0, 45.0, 40, 0.07, 0.0) + np.array([60.0, 0.0])  # ends at -64.7 and 185.3
    shapes = plane_shapes_of_points(o, np.array([0]), refine_within=150.0)
    assert shapes.centre[0][0] + shapes.ends[0][0] == pytest.approx(o[:, 0].max(), abs=1e-6)  # as sampled
    assert shapes.centre[0][0] - shapes.ends[0][1] == pytest.approx(-64.7, abs=0.02)  # refined
