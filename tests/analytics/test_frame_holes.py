"""Holes in the frame stream (frames dropped by the live loop, lost video) and the per-landing
intensity."""

import pytest

from analytics import AnalyticsSettings, JumpAnalyzer, Landing, SessionTracker
from analytics import energy
from analytics.export import LANDING_COLUMNS, landing_row
from analytics.landings import jump_height_mm
from analytics_sequences import FPS, hops, run, two_feet


def run_dropping(frames, dropped, settings=None):
    """Like ``run``, but frames whose index is in ``dropped`` never reach the analyzer (the
    survivors keep their own indices and times, as from a source that skips)."""
    a = JumpAnalyzer(FPS, settings)
    return [L for k, f in enumerate(frames) if k not in dropped for L in a.update(k, k / FPS, tuple(f)).landings]


def phase_starts(depths):
    return [k for k in range(1, len(depths)) if depths[k] > 0 and depths[k - 1] == 0]


def test_a_hole_hiding_a_contact_phase_leaves_that_flight_unmeasured():
    depths = hops(5)  # flights of 36 frames, contacts of 22
    frames = two_feet(depths)
    clean = [L for _, L in run(frames)]
    starts = phase_starts(depths)
    # the stream loses 40 frames: the end of one flight, a whole bounce, the start of the next flight
    hidden = starts[2]
    dropped = set(range(hidden - 9, hidden + 31))
    got = run_dropping(frames, dropped)
    assert len(got) == len(clean) - 1  # the hidden bounce is lost; the one after it still counts
    after = next(i for i, L in enumerate(got) if L.frame > hidden)
    L = got[after]
    assert L.frame == clean[after + 1].frame
    assert not L.flight_measured
    # before the fix: a "flight" of two flights and a contact, ~1.3 m high
    assert L.flight_time_s is None and L.jump_height_mm is None and L.rsi is None and L.intensity_met is None
    assert L.contact_time_s is not None  # the contact that launched it was seen whole
    assert L.to_dict()["jump_height_mm"] is None and L.to_dict()["flight_measured"] is False
    for other in got[:after] + got[after + 1 :]:
        assert other.flight_measured and other.flight_time_s == pytest.approx(36 / FPS, abs=1.0 / FPS)
    assert [x.jump_index for x in got] == list(range(1, len(got) + 1))


def test_short_drops_keep_flights_measured_and_the_threshold_is_a_setting():
    depths = hops(4)
    frames = two_feet(depths)
    clean = [L for _, L in run(frames)]
    # the live loop falling behind: 6 frames (67 ms, below max_flight_gap_s) lost mid-flight
    dropped = {k - d for k in phase_starts(depths)[1:] for d in range(12, 18)}
    got = run_dropping(frames, dropped)
    assert [L.frame for L in got] == [L.frame for L in clean]
    for L, C in zip(got, clean):
        assert L.flight_measured and L.flight_time_s == pytest.approx(C.flight_time_s, abs=1e-9)
    # the same holes count once the threshold is below them
    strict = run_dropping(frames, dropped, AnalyticsSettings(max_flight_gap_s=0.05))
    assert [L.frame for L in strict] == [L.frame for L in clean]
    assert [L.flight_measured for L in strict] == [True] + [False] * (len(clean) - 1)
    with pytest.raises(ValueError, match="max_flight_gap_s"):
        AnalyticsSettings(max_flight_gap_s=0)


def test_a_hole_inside_a_contact_leaves_the_next_contact_time_unknown():
    depths = hops(4)
    frames = two_feet(depths)
    clean = [L for _, L in run(frames)]
    k0 = phase_starts(depths)[2]
    got = run_dropping(frames, set(range(k0 + 5, k0 + 15)))  # 0.12 s lost inside a bounce (its peak too)
    assert len(got) == len(clean)
    others = [L.frame for L in clean if not k0 <= L.frame <= k0 + 22]
    assert [L.frame for L in got if not k0 <= L.frame <= k0 + 22] == others
    nxt = next(L for L in got if L.frame > k0 + 22)
    assert nxt.contact_time_s is None and nxt.rsi is None and nxt.intensity_met is None
    assert nxt.flight_measured and nxt.jump_height_mm == pytest.approx(jump_height_mm(nxt.flight_time_s))
    assert all(L.contact_time_s is not None for L in got[1:] if L is not nxt)


def test_a_hole_does_not_turn_stepping_onto_the_mat_into_a_landing():
    # an empty mat for 2 s, a hole of 0.3 s in it, then someone steps on: the part of the "flight"
    # that was seen is still longer than any flight
    frames = two_feet([35.0] * 60 + [0.0] * 180 + [min(35.0, 2.0 * k) for k in range(1, 120)])
    assert run_dropping(frames, set(range(150, 177))) == []


def unmeasured(t, i):
    return Landing(t_s=t, frame=int(t * 90), x_mm=0.0, y_mm=0.0, depth_mm=100.0, feet=2, foot_ids=(1, 2),
                   contact_time_s=0.25, flight_time_s=None, jump_height_mm=None, rsi=None, jump_index=i,
                   sides=("left", "right"), flight_measured=False)


def measured(t, i, flight=0.4, contact=0.25):
    h = jump_height_mm(flight)
    return Landing(t_s=t, frame=int(t * 90), x_mm=0.0, y_mm=0.0, depth_mm=100.0, feet=2, foot_ids=(1, 2),
                   contact_time_s=contact, flight_time_s=flight, jump_height_mm=h, rsi=h / 1000 / contact,
                   jump_index=i, sides=("left", "right"))


def test_session_figures_skip_unmeasured_heights():
    both = SessionTracker(70.0, start_t_s=0.0)
    only = SessionTracker(70.0, start_t_s=0.0)
    for i in range(1, 61):
        t = 0.65 * i
        flight = 0.4 - 0.001 * i  # tiring
        if i == 30:
            both.add(unmeasured(t, i))
        else:
            both.add(measured(t, i, flight))
            only.add(measured(t, i, flight))
    fb, fo = both.figures(40.0), only.figures(40.0)
    assert fb.jump_count == 60 and fo.jump_count == 59
    assert fb.best_jump_height_mm == pytest.approx(jump_height_mm(0.399))
    for name in ("mean_jump_height_mm", "mean_flight_time_s", "jump_height_slope_mm_per_min",
                 "flight_time_slope_s_per_min", "energy_kcal", "mean_intensity_met", "mean_rsi"):
        assert getattr(fb, name) == pytest.approx(getattr(fo, name)), name
    assert fb.flight_time_slope_s_per_min < 0
    # the interval into the unmeasured landing may span hidden landings: not a rhythm interval
    assert fb.interval_mean_s == pytest.approx(0.65) and fb.interval_sd_s == pytest.approx(0.0, abs=1e-9)
    # a session of unmeasured landings only has no heights, and says so
    none = SessionTracker(70.0, start_t_s=0.0)
    none.add(unmeasured(1.0, 1))
    f = none.figures(2.0)
    assert f.mean_jump_height_mm is None and f.best_jump_height_mm is None and f.mean_flight_time_s is None
    assert f.energy_kcal == pytest.approx(70 * 1.3 * 2 / 3600)


def test_export_row_leaves_unmeasured_cells_empty():
    row = dict(zip(LANDING_COLUMNS, landing_row(unmeasured(1.0, 1), 1.0)))
    assert row["flight_time_s"] == row["jump_height_mm"] == row["rsi"] == row["intensity_met"] == ""
    assert row["flight_measured"] == "0" and row["contact_time_s"] == "0.2500"
    row = dict(zip(LANDING_COLUMNS, landing_row(measured(1.0, 1), 1.0)))
    assert row["flight_measured"] == "1" and row["intensity_met"] == ""  # hand-made: no intensity given


def test_per_landing_intensity_is_the_session_formula_over_the_jumps_cycle():
    s = AnalyticsSettings()
    got = [L for _, L in run(two_feet(hops(8)))]
    assert got[0].intensity_met is None  # its launching contact began before the stream
    bounces = got[1:-1]  # the last one lands into standing but was launched by a bounce too
    for L in got[1:]:
        work = energy.jump_work_j_per_kg(L.jump_height_mm, s.muscle_efficiency)
        assert L.intensity_met == pytest.approx(energy.met(work, L.contact_time_s + L.flight_time_s, s.rest_met))
        assert L.to_dict()["intensity_met"] == L.intensity_met
    # steady bouncing: each jump's intensity is the session's intensity over those jumps
    tracker = SessionTracker(70.0, start_t_s=bounces[0].t_s)
    for L in bounces[1:]:
        tracker.add(L)
    session_met = tracker.figures(bounces[-1].t_s).mean_intensity_met
    for L in bounces[1:]:
        assert L.intensity_met == pytest.approx(session_met, rel=0.03)
    assert 1.3 < session_met < 20
