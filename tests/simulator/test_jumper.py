"""The jumper's truth is consistent: landings at maximum depth after a flight, phases tile the session."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from simulator.jumper import Jumper
from simulator.live import truth_of_feet
from simulator.scene import SceneParams
from simulator.truth import contact_runs, landings_from_frames

FPS = 90.0


def session(seed, seconds):
    j = Jumper(SceneParams(), seed=seed)
    return j, [truth_of_feet(j.state(i / FPS)) for i in range(int(seconds * FPS))]


@pytest.fixture(scope="module")
def long_session():
    return session(3, 90.0)  # a program with every activity in it


def test_landings_are_the_deepest_frame_of_a_contact_phase_after_a_flight(long_session):
    _, frames = long_session
    landings = landings_from_frames(frames, FPS)
    assert len(landings) > 40
    for ld in landings:
        assert not any(f.in_contact for f in frames[ld.contact_start_frame - 1])
        depths = [max((f.z_mm for f in frames[i] if f.in_contact), default=0.0) for i in range(ld.contact_start_frame, ld.contact_end_frame + 1)]
        assert ld.depth_mm == pytest.approx(max(depths))
        assert ld.contact_start_frame <= ld.frame <= ld.contact_end_frame
        assert ld.t_s == pytest.approx(ld.frame / FPS)
        assert 1 <= ld.feet <= 2 and ld.depth_mm > 10.0


def test_flight_and_contact_frames_add_up_to_the_session(long_session):
    _, frames = long_session
    runs = contact_runs(frames)
    contact = sum(b - a + 1 for a, b in runs)
    flight = sum(1 for f in frames if not any(ft.in_contact for ft in f))
    assert contact + flight == len(frames)
    landings = landings_from_frames(frames, FPS)
    # Each landing's flight is the gap since the previous contact phase ended.
    ends = {b: a for a, b in runs}
    for ld in landings:
        prev_end = max(b for a, b in runs if b < ld.contact_start_frame)
        assert ld.flight_time_s == pytest.approx((ld.contact_start_frame - prev_end - 1) / FPS)
        assert ld.contact_time_s == pytest.approx((ld.contact_end_frame - ld.contact_start_frame + 1) / FPS)
    assert ends  # there were contact phases at all


def test_session_has_the_variety_the_product_must_handle(long_session):
    jumper, frames = long_session
    kinds = {p.kind for p in jumper.phases_until(len(frames) / FPS)}
    assert {"stand", "jump", "flight", "walk"} <= kinds
    landings = landings_from_frames(frames, FPS)
    assert any(ld.feet == 1 for ld in landings) and any(ld.feet == 2 for ld in landings)
    flights = [ld.flight_time_s for ld in landings]
    assert max(flights) - min(flights) > 0.1  # varying heights
    xs = [ld.x_mm for ld in landings]
    assert max(xs) - min(xs) > 50.0  # drifting positions


def test_feet_move_physically(long_session):
    _, frames = long_session
    for a, b in zip(frames, frames[1:]):
        for fa, fb in zip(a, b):
            assert fa.foot == fb.foot
            assert math.hypot(fb.x_mm - fa.x_mm, fb.y_mm - fa.y_mm) < 40.0  # < 3.6 m/s
            if fa.in_contact and fb.in_contact:
                assert abs(fb.z_mm - fa.z_mm) < 40.0  # < 3.6 m/s of the mat (landing speeds reach ~2.4 m/s)
            if not fb.in_contact:
                assert fb.z_mm == 0.0 and fb.height_mm > 0.0
            else:
                assert fb.height_mm == 0.0 and 0.0 <= fb.z_mm <= 195.0
            assert math.hypot(fb.x_mm, fb.y_mm) < 470.0 - 100.0


@settings(max_examples=8, deadline=None)
@given(st.integers(min_value=0, max_value=10_000))
def test_truth_is_a_function_of_the_seed(seed):
    _, a = session(seed, 6.0)
    _, b = session(seed, 6.0)
    assert a == b
    for ld in landings_from_frames(a, FPS):
        assert ld.depth_mm == max(f.z_mm for f in a[ld.frame] if f.in_contact)


def test_standing_depth_matches_the_stated_stiffness():
    scene = SceneParams()
    j = Jumper(scene, seed=1)
    feet = j.state(0.2)
    assert all(f.in_contact for f in feet)
    # Two feet share the weight: each sinks less than one foot carrying it all would.
    one_foot = scene.feet.mass_kg * 9.81 / scene.trampoline.centre_stiffness_n_per_mm
    assert 0.35 * one_foot < np.mean([f.depth_mm for f in feet]) < one_foot


def test_program_weights_choose_the_activities():
    from simulator.scene import scene_from_mapping

    only_jumps = scene_from_mapping({"program": {"hop_weight": 0, "walk_weight": 0, "stand_weight": 0}})
    j = Jumper(only_jumps, seed=2)
    kinds = {p.kind for p in j.phases_until(60.0)}
    assert "walk" not in kinds and "hop" not in kinds and "jump" in kinds


def test_scene_overrides_are_checked():
    from simulator.scene import scene_from_mapping

    assert scene_from_mapping({"trampoline": {"mat_distance_mm": 260}}).trampoline.mat_distance_mm == 260.0
    for bad, word in (({"trampoline": {"mat_distance": 1}}, "mat_distance"), ({"feet": {"mass_kg": "heavy"}}, "mass_kg"), ({"light": {"variant": "disco"}}, "variant"), ({"program": {"flight_s": [0.2]}}, "flight_s")):
        with pytest.raises(ValueError, match=word):
            scene_from_mapping(bad)
