import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator.ellipse import fit_ellipse, fit_ellipses, image_ellipse


def ellipse_points(cx, cy, a, b, ang, n=60, noise=0.0, seed=0):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x = cx + a * np.cos(t) * np.cos(ang) - b * np.sin(t) * np.sin(ang)
    y = cy + a * np.cos(t) * np.sin(ang) + b * np.sin(t) * np.cos(ang)
    p = np.stack([x, y], axis=1)
    return p + np.random.default_rng(seed).normal(0, noise, p.shape)


@settings(max_examples=40, deadline=None)
@given(cx=st.floats(-500, 500), cy=st.floats(-500, 500), a=st.floats(2, 200),
       ratio=st.floats(0.2, 0.95), ang=st.floats(0, np.pi))
def test_exact_points_give_the_ellipse_back(cx, cy, a, ratio, ang):
    f = fit_ellipse(ellipse_points(cx, cy, a, a * ratio, ang))
    assert f.ok[0]
    assert f.centre[0] == pytest.approx([cx, cy], abs=1e-6 * max(1, a))
    assert f.major[0] == pytest.approx(2 * a, rel=1e-6)
    assert f.minor[0] == pytest.approx(2 * a * ratio, rel=1e-6)
    d = (f.angle_rad[0] - ang) % np.pi
    assert min(d, np.pi - d) < 1e-5


def test_batched_fits_match_single_fits_and_flag_degenerate_sets():
    a = ellipse_points(10, 20, 30, 10, 0.4, noise=0.2)
    b = ellipse_points(-5, 3, 8, 7, 1.0, n=20, noise=0.05, seed=1)
    line = np.stack([np.arange(10.0), 2 * np.arange(10.0)], axis=1)
    fits = fit_ellipses(np.concatenate([a, b, line]), np.array([0, a.shape[0], a.shape[0] + b.shape[0]]))
    assert fits.ok.tolist() == [True, True, False]
    single = fit_ellipse(b)
    assert fits.centre[1] == pytest.approx(single.centre[0])
    assert fits.rms[0] == pytest.approx(0.2, rel=0.3)


def test_image_ellipse_angle_is_counter_clockwise_as_seen():
    # Major axis pointing up-right on screen: +col, -row.
    e = image_ellipse(0, 0, 10, 5, np.arctan2(-1.0, 1.0))
    assert e.angle_deg == pytest.approx(45.0)
    assert image_ellipse(0, 0, 10, 5, np.arctan2(1.0, 1.0)).angle_deg == pytest.approx(135.0)
