"""Session figures on hand-made landings with exact answers."""

import math

import pytest

from analytics import AnalyticsSettings, Landing, SessionTracker
from analytics import energy
from analytics.landings import G_M_S2, jump_height_mm


def landing(t, i=1, x=0.0, y=0.0, depth=100.0, flight=0.4, contact=0.25, feet=2, sides=("left", "right"), ld=None, rd=None):
    h = jump_height_mm(flight)
    return Landing(t_s=t, frame=int(t * 90), x_mm=x, y_mm=y, depth_mm=depth, feet=feet, foot_ids=tuple(range(1, feet + 1)),
                   contact_time_s=contact, flight_time_s=flight, jump_height_mm=h, rsi=h / 1000 / contact,
                   jump_index=i, sides=sides, left_depth_mm=ld, right_depth_mm=rd)


def test_empty_session():
    f = SessionTracker(70.0, start_t_s=0.0).figures(10.0)
    assert f.jump_count == 0 and f.jumps_per_min == 0 and f.mean_jump_height_mm is None
    assert f.intensity_met == pytest.approx(AnalyticsSettings().rest_met)
    assert f.intensity_zone == "sedentary"
    assert f.energy_kcal == pytest.approx(70 * 1.3 * 10 / 3600)
    d = f.to_dict()
    assert d["jump_count"] == 0 and d["ellipse95_major_mm"] is None


def test_regular_rhythm_on_target():
    tr = SessionTracker(70.0, target_bpm=120, start_t_s=0.0)
    for i in range(1, 61):
        tr.add(landing(0.5 * i, i))
    f = tr.figures(30.0)
    assert f.jump_count == 60 and f.duration_s == 30.0
    assert f.jumps_per_min == pytest.approx(120.0)
    assert f.jumps_per_min_rolling == pytest.approx(120.0)
    assert f.bpm == pytest.approx(120.0)
    assert f.interval_mean_s == pytest.approx(0.5) and f.interval_sd_s == pytest.approx(0.0, abs=1e-9)
    assert f.interval_cv_pct == pytest.approx(0.0, abs=1e-6)
    assert f.bpm_error == pytest.approx(0.0, abs=1e-6) and f.on_beat_pct == 100.0
    assert f.mean_jump_height_mm == pytest.approx(jump_height_mm(0.4))


def test_off_target_rhythm():
    tr = SessionTracker(None, target_bpm=100, start_t_s=0.0)
    for i in range(1, 21):
        tr.add(landing(0.5 * i, i))
    f = tr.figures(10.0)
    assert f.bpm_error == pytest.approx(20.0) and f.on_beat_pct == 0.0
    assert f.energy_kcal is None


def test_rolling_rate_decays_after_stopping_and_pauses_break_rhythm():
    tr = SessionTracker(70.0, start_t_s=0.0)
    for i in range(1, 31):
        tr.add(landing(0.5 * i, i))
    assert tr.figures(15.0).jumps_per_min_rolling == pytest.approx(120.0)
    later = tr.figures(40.0)
    assert later.jumps_per_min_rolling == 0.0 and later.bpm is None
    tr.add(landing(45.0, 31))
    tr.add(landing(45.5, 32))
    f = tr.figures(46.0)
    assert f.interval_mean_s == pytest.approx(0.5)  # the 30 s pause is not an interval


def test_energy_and_intensity_formula():
    w = 80.0
    tr = SessionTracker(w, start_t_s=0.0)
    for i in range(1, 31):
        tr.add(landing(0.5 * i, i, flight=0.4))
    h_m = jump_height_mm(0.4) / 1000
    work = 30 * G_M_S2 * h_m / 0.25  # J/kg
    f = tr.figures(15.0)
    assert f.energy_kcal == pytest.approx(w * (1.3 * 15 / 3600 + work / 4184))
    assert f.intensity_met == pytest.approx(1.3 + work / 15 / (4184 / 3600))
    assert f.intensity_zone == energy.zone(f.intensity_met)
    assert f.mean_intensity_met == pytest.approx(f.intensity_met)


@pytest.mark.parametrize("met,name", [(1.0, "sedentary"), (1.6, "light"), (2.99, "light"), (3.0, "moderate"),
                                      (6.0, "vigorous"), (9.5, "high")])
def test_zones(met, name):
    assert energy.zone(met) == name


def test_dispersion_ellipse_and_drift():
    tr = SessionTracker(70.0, start_t_s=0.0)
    pts = [(110.0, 20.0), (90.0, 20.0), (100.0, 25.0), (100.0, 15.0)]  # centre (100, 20); a = 10, b = 5
    for i, (x, y) in enumerate(pts, 1):
        tr.add(landing(0.5 * i, i, x=x, y=y))
    f = tr.figures(2.0)
    assert (f.mean_x_mm, f.mean_y_mm) == pytest.approx((100.0, 20.0))
    assert f.centre_offset_mm == pytest.approx(math.hypot(100, 20))
    assert f.ellipse95_major_mm == pytest.approx(math.sqrt(5.991464547107979 * 2 * 100 / 3))
    assert f.ellipse95_minor_mm == pytest.approx(math.sqrt(5.991464547107979 * 2 * 25 / 3))
    assert f.ellipse95_angle_deg == pytest.approx(0.0, abs=1e-6) or f.ellipse95_angle_deg == pytest.approx(180.0)
    assert f.ellipse95_area_cm2 == pytest.approx(math.pi * f.ellipse95_major_mm * f.ellipse95_minor_mm / 100)


def test_symmetry_counts_and_index():
    tr = SessionTracker(70.0, start_t_s=0.0)
    tr.add(landing(0.5, 1, ld=110.0, rd=90.0))
    tr.add(landing(1.0, 2, ld=110.0, rd=90.0))
    tr.add(landing(1.5, 3, feet=1, sides=("left",)))
    tr.add(landing(2.0, 4, feet=1, sides=("right",)))
    tr.add(landing(2.5, 5, feet=1, sides=("right",)))
    f = tr.figures(3.0)
    assert f.two_foot_landings == 2 and f.left_landings == 1 and f.right_landings == 2
    assert f.depth_symmetry_pct == pytest.approx(20.0)


def test_fatigue_slopes():
    tr = SessionTracker(70.0, start_t_s=0.0)
    for i in range(121):  # one minute, flight 0.40 -> 0.30 s, depth 120 -> 100 mm
        t = 0.5 * i
        tr.add(landing(t, i + 1, flight=0.4 - 0.1 * t / 60, depth=120 - 20 * t / 60))
    f = tr.figures(60.0)
    assert f.flight_time_slope_s_per_min == pytest.approx(-0.1)
    assert f.depth_slope_mm_per_min == pytest.approx(-20.0)
    assert f.jump_height_slope_mm_per_min < 0
    short = SessionTracker(70.0, start_t_s=0.0)
    for i in range(5):
        short.add(landing(0.5 * (i + 1), i + 1))
    assert short.figures(3.0).flight_time_slope_s_per_min is None  # too short to say


def test_figures_ignore_landings_after_now_and_start_defaults():
    tr = SessionTracker(70.0)
    tr.add(landing(5.0, 1))
    tr.add(landing(6.0, 2))
    assert tr.start_t_s == 5.0
    assert tr.figures(5.5).jump_count == 1


def test_misuse():
    with pytest.raises(ValueError, match="weight_kg"):
        SessionTracker(0)
    with pytest.raises(ValueError, match="target_bpm"):
        SessionTracker(70, target_bpm=-5)
    tr = SessionTracker(70)
    tr.add(landing(2.0))
    with pytest.raises(ValueError, match="before"):
        tr.add(landing(1.0))
    with pytest.raises(ValueError, match="now_t_s"):
        tr.figures(float("nan"))


@pytest.mark.parametrize("height_mm,expected_met", [(50.0, 4.7), (150.0, 11.4)])
def test_documented_sanity_figures(height_mm, expected_met):
    # docs/analytics.md: bouncing at 120/min at these heights
    work = 120 * energy.jump_work_j_per_kg(height_mm, 0.25)
    assert energy.met(work, 60.0, 1.3) == pytest.approx(expected_met, abs=0.05)


def test_a_jump_out_of_standing_is_no_rhythm_interval():
    tr = SessionTracker(70.0, start_t_s=0.0)
    for i in range(1, 11):
        tr.add(landing(0.5 * i, i))
    tr.add(landing(7.0, 11, contact=1.6))  # stood 1.6 s, then jumped: 2.0 s after the last landing
    for i in range(12, 20):
        tr.add(landing(7.0 + 0.5 * (i - 11), i))
    f = tr.figures(11.0)
    assert f.interval_mean_s == pytest.approx(0.5) and f.interval_cv_pct == pytest.approx(0.0, abs=1e-6)
