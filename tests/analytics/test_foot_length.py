"""The foot-length learner: the length from the apparent size where the mat is at rest."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analytics import AnalyticsSettings, JumpAnalyzer
from analytics.foot_length import FootLengthLearner, check_foot_length
from estimator.contact import Contact, Ellipse, PlaneShape
from estimator.depth import DepthModel, SizeModel

FPS = 90.0
D = 255.0
DEPTH = DepthModel(D, (1.5, -2.0), SizeModel(1.0, 1.2))
ELLIPSE = Ellipse(320.0, 240.0, 100.0, 40.0, 0.0)


def bounces(n_jumps: int, *, peak_mm: float = 90.0, start_s: float = 0.35, seed: int = 0):
    """(t, Z) of a jump session at FPS: a flight, then contacts of half a sine of depth, each
    contact and flight a little longer or shorter (so touchdowns fall anywhere between frames)."""
    rng = np.random.default_rng([seed, 5])
    phases, t = [], start_s
    for _ in range(n_jumps):
        contact = float(rng.uniform(0.26, 0.34))
        phases.append((t, t + contact))
        t += contact + float(rng.uniform(0.25, 0.35))
    frames = []
    k = 0
    while (t := k / FPS) < phases[-1][1] + 0.2:
        z = None
        for a, b in phases:
            if a <= t < b:
                z = peak_mm * math.sin(math.pi * (t - a) / (b - a))
        frames.append((t, z))
        k += 1
    return frames


def plane_of(x: float, y: float, z: float, length: float, width: float, rng, noise: float = 0.001) -> PlaneShape:
    h = D - z
    eff = DEPTH.size.effective(length)
    l_plane = eff / h * (1 + rng.normal(0, noise))
    return PlaneShape((x - DEPTH.offset_mm[0]) / h, (y - DEPTH.offset_mm[1]) / h, l_plane,
                      l_plane * width / length * (1 + rng.normal(0, noise)))


def feed(learner: FootLengthLearner, frames, lengths=(270.0, 262.0), *, toe_first=0, seed=0):
    rng = np.random.default_rng(seed)
    run_frame = 0
    for t, z in frames:
        feet = []
        if z is not None:
            run_frame += 1
            for foot_id, (side, length) in enumerate(zip(("left", "right"), lengths, strict=True), 1):
                p = plane_of(-100.0 if side == "left" else 100.0, 20.0, z, length, 100.0, rng)
                if run_frame <= toe_first:  # only the forefoot down: shorter, as wide
                    p = PlaneShape(p.u, p.v, p.length * 0.7, p.width)
                feet.append((foot_id, side, p, 0.9))
        else:
            run_frame = 0
        learner.observe(t, feet, in_view=bool(feet))


def test_learns_each_foot_from_a_prior_15_percent_off():
    learner = FootLengthLearner(DEPTH, FPS, 0.85 * 266.0, typed=True)
    feed(learner, bounces(6))
    est = {e.foot: e for e in learner.estimates()}
    assert abs(est["left"].length_mm / 270.0 - 1) < 0.01, est
    assert abs(est["right"].length_mm / 262.0 - 1) < 0.01, est
    assert est["left"].state in ("learning", "locked") and est["left"].evidence >= 4
    assert est["left"].sigma_mm < 0.01 * 270.0


def test_toe_first_landings_are_refused_not_learned_short():
    learner = FootLengthLearner(DEPTH, FPS, 260.0, typed=False)
    feed(learner, bounces(8), toe_first=2)
    est = {e.foot: e for e in learner.estimates()}
    assert abs(est["left"].length_mm / 270.0 - 1) < 0.01, est


def test_standing_and_walking_never_teach_and_say_why():
    learner = FootLengthLearner(DEPTH, FPS, 250.0, typed=True)
    rng = np.random.default_rng(1)
    for k in range(400):  # standing, weight shifting: the mat never at rest
        z = 40.0 + 5.0 * math.sin(k / 20.0)
        learner.observe(k / FPS, [(1, "left", plane_of(-100, 0, z, 270, 100, rng), 0.9),
                                  (2, "right", plane_of(100, 0, z, 270, 100, rng), 0.9)], True)
    for e in learner.estimates():
        assert e.state == "prior" and e.length_mm == 250.0 and e.evidence == 0
        assert "rest" in e.note


def test_locks_and_then_stays():
    learner = FootLengthLearner(DEPTH, FPS, 270.0, typed=True)
    feed(learner, bounces(14))
    est = {e.foot: e for e in learner.estimates()}
    assert est["left"].state == "locked", est
    locked = est["left"].length_mm
    feed(learner, bounces(3, start_s=20.0, seed=1), lengths=(300.0, 300.0))
    assert {e.foot: e for e in learner.estimates()}["left"].length_mm == locked


@pytest.mark.parametrize("bad", [99.0, 401.0, float("nan"), "260", True])
def test_foot_length_outside_100_400_is_one_clear_error(bad):
    with pytest.raises(ValueError, match="foot length"):
        check_foot_length(bad)


def test_analyzer_places_contacts_under_the_learned_length():
    """Depths of a session whose typed length is 15 % long: the first contact is off by
    ~15 % of the lens distance, the contacts after a few landings within a millimetre."""
    rng = np.random.default_rng(3)
    a = JumpAnalyzer(FPS, AnalyticsSettings(), depth=DEPTH, foot_length_mm=1.15 * 270.0, typed=True)
    errors = []
    for i, (t, z) in enumerate(bounces(8)):
        contacts = []
        if z is not None:
            for x in (-100.0, 100.0):
                p = plane_of(x, 20.0, z, 270.0, 100.0, rng)
                contacts.append(Contact(0.0, 0.0, 0.0, 5000.0, 0.9, ELLIPSE, p))
        # the raw contact's own position is the estimator's, under some other length
        contacts = [Contact(*DEPTH.locate(c.plane, 100.0)[:2], 0.0, c.area_px, c.confidence,
                            c.ellipse, c.plane) for c in contacts]  # noqa: B023
        a.update(i, t, contacts)
        errors.append([(c.z_mm - z) for c in a.last_contacts] if z is not None else [])
    first_phase = [abs(v) for e in errors[:70] for v in e]  # the first contact, before any evidence
    assert max(first_phase) > 20.0
    late = [abs(v) for e in errors[-60:] for v in e]
    # the learned length is unbiased, ~1 mm (0.4 %) 1-sigma after 8 landings: ~1 mm of depth
    assert late and max(late) < 3.5 and np.mean(late) < 2.5, late
    assert {f.foot for f in a.foot_lengths} == {"left", "right", "both"}


def test_the_learned_length_is_unbiased_over_touchdown_phases():
    """Each end is off by up to half a frame of motion; over many sessions the mean is right."""
    errs = []
    for seed in range(12):
        learner = FootLengthLearner(DEPTH, FPS, 260.0, typed=False)
        feed(learner, bounces(8, seed=seed), seed=seed)
        errs.append({e.foot: e.length_mm for e in learner.estimates()}["left"] - 270.0)
    assert abs(np.mean(errs)) < 0.8 and np.std(errs) < 2.0, errs


def test_frames_missing_at_every_touchdown_say_so_and_keep_the_prior():
    """A loop that processes every 5th frame: the touchdown is never bracketed by a frame."""
    learner = FootLengthLearner(DEPTH, FPS, 255.0, typed=True)
    rng = np.random.default_rng(2)
    for t, z in bounces(6)[::5]:
        feet = [] if z is None else [(1, "left", plane_of(-100, 0, z, 270, 100, rng), 0.9)]
        learner.observe(t, feet, bool(feet))
    for e in learner.estimates():
        assert e.state == "prior" and e.length_mm == 255.0 and "missing" in e.note


def test_a_session_too_short_to_learn_keeps_the_prior_and_says_so():
    """The session stops inside its first contact: nothing is learned, the typed length stays,
    and every foot's figure says why (the issue's bad-input list)."""
    learner = FootLengthLearner(DEPTH, FPS, 250.0, typed=True)
    feed(learner, [f for f in bounces(1) if f[0] < 0.45])
    for e in learner.estimates():
        assert e.state == "prior" and e.length_mm == 250.0 and e.evidence == 0
        assert e.prior_source == "typed" and e.note


def test_a_side_does_not_lock_on_the_other_foots_evidence():
    """A side with too few ends of its own uses both feet's (a stand-in, "left and right may
    differ"); a figures update asking for it then locked the side on that evidence, and it kept
    the other foot's length for good (the feet bench's S0 left: 237.6 mm for 241.1, its own ends
    at 240.0)."""
    learner = FootLengthLearner(DEPTH, FPS, 260.0, typed=False)
    frames = bounces(18)
    rng = np.random.default_rng(4)
    jump, was_down = 0, False
    for t, z in frames:
        feet = []
        if z is not None:
            # Hops on the right foot for the first 8 jumps, then both feet.
            for foot_id, side, length, x in ((1, "left", 262.0, -100.0), (2, "right", 270.0, 100.0)):
                if side == "right" or jump >= 8:
                    feet.append((foot_id, side, plane_of(x, 20.0, z, length, 100.0, rng), 0.9))
        elif was_down:
            jump += 1
            if jump == 8:
                before = {e.foot: e for e in learner.estimates()}  # the figures, mid-session
                assert before["left"].evidence >= 10 and before["right"].state == "locked"
        was_down = z is not None
        learner.observe(t, feet, in_view=bool(feet))
    est = {e.foot: e for e in learner.estimates()}
    assert abs(est["left"].length_mm / 262.0 - 1) < 0.01, est["left"]
    assert abs(est["right"].length_mm / 270.0 - 1) < 0.01, est["right"]


def test_a_locked_length_goes_on_learning_from_later_ends():
    # A length locks once its uncertainty is below foot_lock_sigma_pct (0.5 %), i.e. with up to
    # that error; frozen there it kept it for the session (the feet bench's seed 7: feet locked
    # 0.4-1.0 % short on their first ~10 ends while all their ~60 ends read within ~0.3 %).
    learner = FootLengthLearner(DEPTH, FPS, 250.0, typed=False)
    feed(learner, bounces(10))
    first = {e.foot: e for e in learner.estimates()}["left"]
    assert first.state == "locked", first
    feed(learner, bounces(40, start_s=20.0, seed=1))
    now = {e.foot: e for e in learner.estimates()}["left"]
    assert now.state == "locked" and now.evidence > first.evidence
    assert abs(now.length_mm - 270.0) < abs(first.length_mm - 270.0), (first, now)
    assert abs(now.length_mm / 270.0 - 1) < 0.003 and now.sigma_mm < first.sigma_mm, now
