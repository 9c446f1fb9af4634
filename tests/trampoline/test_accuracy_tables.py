"""estimator.evaluation on hand-made arrays with exact answers."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator.evaluation import evaluate, group_references, match_contacts, rmse_axes


def test_rmse_axes_exact():
    e = np.array([[3.0, 0.0, 4.0], [-3.0, 0.0, -4.0]])
    r = rmse_axes(e)
    assert (r.x, r.y, r.z) == (3.0, 0.0, 4.0)
    assert r.d3 == pytest.approx(5.0)
    assert r.xyz == pytest.approx(5.0 / math.sqrt(3))


def test_rmse_axes_ignores_nan_rows_and_is_nan_when_empty():
    assert rmse_axes(np.array([[1.0, 1.0, 1.0], [np.nan] * 3])).x == 1.0
    assert math.isnan(rmse_axes(np.empty((0, 3))).d3)


def test_match_pairs_nearest_and_counts_misses_and_extras():
    truth_frames = np.array([0, 0, 1, 2])
    truth = np.array([[0.0, 0, 0], [100, 0, 0], [50, 50, 10], [np.nan] * 3])
    est_frames = np.array([0, 0, 1, 2])
    # frame 0: estimates listed in the other order; frame 1: no contact found; frame 2: a ghost
    est = np.array([[101.0, 0, 1], [1.0, 0, 0], [np.nan] * 3, [5.0, 5, 0]])
    matched, extras = match_contacts(truth_frames, truth, est_frames, est)
    np.testing.assert_array_equal(matched[0], [1, 0, 0])
    np.testing.assert_array_equal(matched[1], [101, 0, 1])
    assert np.isnan(matched[2]).all() and np.isnan(matched[3]).all()
    assert extras == 1


def test_group_references_clusters_within_tolerance():
    pts = np.array([[0, 0, 0], [1, 0, 0], [100, 0, 0], [0.5, 0.5, 30], [np.nan] * 3, [99, 1, 0.5]])
    labels, centres = group_references(pts, tolerance_mm=5)
    assert labels.tolist() == [0, 0, 1, 2, -1, 1]
    np.testing.assert_allclose(centres[1], [99.5, 0.5, 0.25])


def _protocol_truth():
    """Two reference positions at 0 and 300 mm, two depths each, 4 frames per reference."""
    refs = [(0, 0, 0), (0, 0, 30), (300, 0, 0), (300, 0, 30)]
    frames, truth = [], []
    for k, r in enumerate(refs):
        for i in range(4):
            frames.append(10 * k + i)
            truth.append(r)
    return np.array(frames), np.array(truth, dtype=float)


def test_tables_exact_on_known_errors():
    frames, truth = _protocol_truth()
    est = truth.copy()
    # reference 0 has X error +-1; reference 3 has Z error +-2 and one miss
    est[0:4, 0] += [1, -1, 1, -1]
    est[12:16, 2] += [2, -2, 2, -2]
    est[15] = np.nan
    ev = evaluate(frames, truth, frames, est)
    assert len(ev.references) == 4
    r0 = ev.references[0]
    assert (r0.x_mm, r0.z_mm, r0.frames, r0.misses) == (0, 0, 4, 0)
    assert r0.rmse.x == pytest.approx(1.0) and r0.rmse.d3 == pytest.approx(1.0)
    r3 = ev.references[3]
    assert (r3.planar_mm, r3.z_mm, r3.misses) == (300, 30, 1)
    assert r3.rmse.z == pytest.approx(2.0)
    assert ev.summary["max"].d3 == pytest.approx(2.0)
    assert ev.summary["min"].d3 == pytest.approx(0.0)
    assert ev.summary["average"].d3 == pytest.approx(0.75)
    assert [g.value_mm for g in ev.by_distance] == [0, 300]
    assert ev.by_distance[0].rmse.x == pytest.approx(0.5) and ev.by_distance[0].references == 2
    assert [g.value_mm for g in ev.by_depth] == [0, 30]
    assert ev.by_depth[1].rmse.z == pytest.approx(1.0)
    assert ev.misses == 1 and ev.truth_contacts == 16 and ev.miss_rate == pytest.approx(1 / 16)
    d = ev.to_dict()
    assert d["references"][3]["misses"] == 1


def test_fully_missed_reference_is_nan_not_zero():
    frames, truth = _protocol_truth()
    est = truth.copy()
    est[0:4] = np.nan
    ev = evaluate(frames, truth, frames, est)
    assert math.isnan(ev.references[0].rmse.d3)
    assert ev.summary["average"].d3 == pytest.approx(0.0)  # over the references that have estimates
    assert ev.to_dict()["references"][0]["rmse"]["d3"] is None
    assert ev.miss_rate == pytest.approx(0.25)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-300, 300), st.floats(-300, 300), st.floats(0, 90)), min_size=1, max_size=30),
    st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5),
)
def test_constant_offset_gives_that_rmse_everywhere(points, dx, dy, dz):
    truth = np.array(points)
    frames = np.arange(len(truth))
    ev = evaluate(frames, truth, frames, truth + [dx, dy, dz])
    expected = math.sqrt(dx * dx + dy * dy + dz * dz)
    for r in ev.references:
        assert r.rmse.d3 == pytest.approx(expected, abs=1e-9)
    assert ev.misses == 0 and ev.extras == 0
    assert ev.summary["average"].x == pytest.approx(abs(dx), abs=1e-9)


def test_bad_arguments_raise_value_error():
    with pytest.raises(ValueError, match="tolerance"):
        group_references(np.zeros((1, 3)), tolerance_mm=0)
    with pytest.raises(ValueError, match="same length"):
        match_contacts(np.array([0, 1]), np.zeros((1, 3)), np.array([0]), np.zeros((1, 3)))
