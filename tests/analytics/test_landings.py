"""Each landing rule on a hand-made contact sequence."""

import math

import pytest

from analytics import AnalyticsSettings, JumpAnalyzer
from analytics.landings import jump_height_mm, parabola_peak
from analytics_sequences import FPS, bounce, c, hops, run, two_feet


def test_bounces_give_one_landing_each_at_the_deepest_frame():
    depths = hops(5)
    got = run(two_feet(depths))
    assert len(got) == 6
    peaks = []
    k = 0
    while k < len(depths):
        if depths[k] > 0 and (k == 0 or depths[k - 1] == 0) and k > 50:
            j = k
            while j < len(depths) and depths[j] > 0 and depths[j] != 35.0:
                j += 1
            seg = depths[k:j]
            peaks.append(k + max(range(len(seg)), key=seg.__getitem__))
            k = j
        k += 1
    assert [L.frame for _, L in got] == peaks
    for emitted, L in got:
        assert 1 <= emitted - L.frame <= AnalyticsSettings().max_delay_frames
        assert L.feet == 2 and L.sides == ("left", "right")
    assert [L.jump_index for _, L in got] == [1, 2, 3, 4, 5, 6]


def test_flight_time_and_height_follow_the_gap():
    got = run(two_feet(hops(3, flight_frames=36)))
    for _, L in got:
        # the sine's zeros are half a frame outside the loaded samples: 36 frames of flight
        assert L.flight_time_s == pytest.approx(36 / FPS, abs=1.0 / FPS)
        assert L.jump_height_mm == pytest.approx(jump_height_mm(L.flight_time_s))
    # contact time is the bounce that launched the jump: 22 frames; unknown for the first
    assert got[0][1].contact_time_s is None and got[0][1].rsi is None  # standing began with the stream
    for _, L in got[1:]:
        assert L.contact_time_s == pytest.approx(22 / FPS, abs=1.5 / FPS)
        assert L.rsi == pytest.approx(L.jump_height_mm / 1000 / L.contact_time_s)


def test_subframe_peak_time_from_parabola():
    got = run(two_feet(hops(2)))
    for _, L in got:
        assert abs(L.t_s - L.frame / FPS) <= 0.5 / FPS + 1e-9


def test_standing_still_with_noise_is_no_landing():
    import random

    rng = random.Random(1)
    frames = [(c(-90, 0, 35 + rng.gauss(0, 2)), c(90, 0, 35 + rng.gauss(0, 2))) for _ in range(900)]
    assert run(frames) == []


def test_weight_shifting_is_no_landing():
    frames = []
    for k in range(900):
        s = math.sin(2 * math.pi * k / 180)
        frames.append((c(-90, 0, 35 * (1 + 0.9 * s)), c(90, 0, 35 * (1 - 0.9 * s))))
    assert run(frames) == []


def test_walking_is_no_landing():
    frames = []
    for k in range(900):
        phase = (k % 60) / 60
        left = 60 * math.sin(math.pi * phase * 1.1) if phase < 1 / 1.1 else 0.0
        right = 60 * math.sin(math.pi * ((phase + 0.5) % 1) * 1.1) if ((phase + 0.5) % 1) < 1 / 1.1 else 0.0
        frames.append(tuple(x for x in (c(-90, 0, left) if left > 1 else None, c(90, 0, right) if right > 1 else None) if x))
    # the feet alternate, and some foot always carries weight: no flight
    assert all(any(x.z_mm >= 8 for x in f) for f in frames)
    assert run(frames) == []


def test_noise_blips_in_flight_and_on_an_empty_mat_are_no_landing():
    import random

    rng = random.Random(2)
    frames = [() for _ in range(900)]
    for k in range(0, 900, 13):
        frames[k] = (c(rng.uniform(-300, 300), rng.uniform(-300, 300), rng.uniform(0, 60)),)
    assert run(frames) == []
    # and blips in the flights of a real session add no landing and do not split the flights
    depths = hops(4)
    clean = two_feet(depths)
    noisy = list(clean)
    for k, z in enumerate(depths):
        if z == 0 and k % 11 == 0:
            noisy[k] = (c(250, -200, 40),)
    assert len(run(noisy)) == len(run(clean)) == 5


def test_a_pause_between_series():
    depths = hops(3) + hops(3)[30:]
    got = run(two_feet(depths))
    assert len(got) == 8  # 4 + 4: the stand between makes no landing, the jump out of it does


def test_a_lost_frame_inside_a_contact_is_one_landing():
    depths = hops(4)
    frames = two_feet(depths)
    # drop one frame in the middle of every bounce (and one foot in another frame)
    for k in range(1, len(depths) - 1):
        if depths[k] > 60 and depths[k - 1] < depths[k] and depths[k + 1] > depths[k] and k % 2 == 0:
            frames[k] = ()
    assert len(run(frames)) == 5


def test_a_single_foot_landing_is_a_landing_with_one_foot():
    depths = hops(3)
    frames = [(c(40, 0, z),) if z > 0 else () for z in depths]
    got = run(frames)
    assert len(got) == 4
    assert all(L.feet == 1 and len(L.foot_ids) == 1 for _, L in got)


def test_two_feet_touching_down_apart_count_once():
    depths = hops(3)
    frames = []
    for k, z in enumerate(depths):
        later = depths[k - 3] if k >= 3 else 0.0  # the right foot lands 3 frames (33 ms) later
        frames.append(tuple(x for x in (c(-90, 0, z) if z > 0 else None, c(90, 0, later) if later > 0 else None) if x))
    got = run(frames)
    assert len(got) == 4 and all(L.feet == 2 for _, L in got)


def test_foot_at_the_mat_edge_with_flicker():
    depths = hops(3)
    frames = []
    for k, z in enumerate(depths):
        # a foot near the frame's edge: low confidence but kept, lost every 5th frame
        frames.append(() if z == 0 or k % 5 == 0 else (c(520, 310, z, conf=0.3),))
    got = run(frames)
    assert len(got) == 4
    for _, L in got:
        assert math.hypot(L.x_mm - 520, L.y_mm - 310) < 1.0


def test_stepping_onto_an_empty_mat_is_no_landing():
    frames = [()] * 300 + two_feet([min(35.0, 2.0 * k) for k in range(1, 200)])
    assert run(frames) == []


def test_shallow_presses_are_no_landing():
    depths = [0.0] * 40
    for _ in range(5):
        depths += bounce(15.0, 20) + [0.0] * 30
    assert run(two_feet(depths)) == []


def test_parabola_peak():
    assert parabola_peak(1.0, 2.0, 1.0) == (0.0, 2.0)
    d, v = parabola_peak(0.0, 3.0, 2.0)  # y = -2x^2 + x + 3... vertex at x = 0.25
    assert d == pytest.approx(0.25) and v == pytest.approx(3.125)
    assert parabola_peak(1.0, 1.0, 1.0) == (0.0, 1.0)


def test_misuse_raises():
    a = JumpAnalyzer(FPS)
    a.update(0, 0.0, ())
    with pytest.raises(ValueError, match="not after"):
        a.update(0, 0.1, ())
    with pytest.raises(ValueError, match="fps"):
        JumpAnalyzer(0)
    with pytest.raises(ValueError, match="non-finite"):
        a.update(1, 0.2, (c(float("nan"), 0, 1),))


def test_a_deep_foot_lost_just_after_a_false_peak_does_not_fire_early():
    # the left foot presses deeper; it vanishes for two frames on the way down, while the right
    # foot alone is shallower: that drop is no turn
    left = hops(3, peak=150.0)
    right = hops(3, peak=100.0)
    frames = []
    lost = set()
    k = 0
    while k < len(left):
        if left[k] > 110 and k > 60 and left[k + 2] > left[k + 1] and k - max(lost, default=-99) > 30:
            lost |= {k, k + 1}
        k += 1
    for k, (zl, zr) in enumerate(zip(left, right)):
        contacts = []
        if zl > 0 and k not in lost:
            contacts.append(c(-90, 0, zl))
        if zr > 0:
            contacts.append(c(90, 0, zr))
        frames.append(tuple(contacts))
    assert lost
    clean = run(two_feet(left))
    got = run(frames)
    assert [L.frame for _, L in got] == [L.frame for _, L in clean]


def test_frames_dropped_after_a_peak_do_not_lose_the_landing():
    depths = hops(3)
    frames = two_feet(depths)
    clean = run(frames)
    a = JumpAnalyzer(FPS)
    got = []
    skip = {L.frame + d for _, L in clean for d in range(1, 7)}  # the source drops 6 frames after each peak
    for k, f in enumerate(frames):
        if k not in skip:
            got += a.update(k, k / FPS, f).landings
    assert [L.frame for L in got] == [L.frame for _, L in clean]
    assert all(L.emitted_frame == L.frame + 7 for L in got)


def test_a_foot_read_as_shallow_is_still_on_the_mat():
    # an estimator that under-reads a standing foot's depth (here 2 mm) still shows the foot:
    # the other foot stepping down after 0.3 s is a step, not a landing after a flight
    frames = []
    for step in range(6):
        x = -90 if step % 2 else 90
        frames += [(c(-x, 0, 2.0),)] * 27
        frames += [(c(x, 0, z), c(-x, 0, 2.0)) for z in bounce(45.0, 30)]
    assert run(frames) == []
    # and once the mat is seen empty, the same step is a landing
    frames = [(c(90, 0, 35.0),)] * 30 + [()] * 27 + [(c(90, 0, z),) for z in bounce(60.0, 20)] + [(c(90, 0, 35.0),)] * 20
    assert len(run(frames)) == 1


def test_a_bottom_the_estimator_cannot_see_is_predicted_from_the_bounce_before():
    # steady bounces of 22 frames; in the last one the estimate fails past a quarter of the
    # contact (it reads the foot shallower and shallower, as deep shadows can) and recovers on
    # the way up
    depths = hops(4)
    frames = two_feet(depths)
    truth = run(frames)
    starts = [k for k in range(1, len(depths)) if depths[k] > 0 and depths[k - 1] == 0]
    k0 = starts[-2]  # the last full bounce
    for k in range(k0 + 6, k0 + 17):
        read = max(10.0, depths[k0 + 5] - 6.0 * (k - k0 - 5))
        frames[k] = (c(-90, 0, read, conf=0.2), c(90, 0, read, conf=0.2))
    got = run(frames)
    assert len(got) == len(truth)
    # the last landing is the one into standing; the one before it lost its bottom
    assert all(L.peak_measured for i, (_, L) in enumerate(got) if i != len(got) - 2)
    emitted, lost = got[-2]
    assert not lost.peak_measured
    assert abs(lost.frame - truth[-2][1].frame) <= 1
    assert 1 <= emitted - lost.frame <= AnalyticsSettings().max_delay_frames
