"""The analyzer against the simulator's own jumper and landing truth (no rendering): contacts are
the truth feet in contact, with the simulator's depths, positions and sides."""

import numpy as np
import pytest

from analytics import JumpAnalyzer, SessionTracker
from estimator.contact import Contact, Ellipse

E = Ellipse(320.0, 240.0, 60.0, 30.0, 0.0)


def simulated(seed, seconds, z_noise=0.0):
    from simulator.live import SimulatedTrampoline
    from simulator.truth import landings_from_frames

    sim = SimulatedTrampoline(seed=seed)
    rng = np.random.default_rng(seed)
    truths, frames = [], []
    for k in range(int(seconds * sim.fps)):
        feet = sim.truth(k)
        truths.append(feet)
        contacts = tuple(
            Contact(f.x_mm, f.y_mm, max(0.0, f.z_mm + float(rng.normal(0, z_noise))), 2000.0 + 20 * f.z_mm, 0.9, E)
            for f in feet
            if f.in_contact
        )
        frames.append((k, k / sim.fps, tuple(sorted(contacts, key=lambda c: -c.area_px))))
    return sim.fps, frames, landings_from_frames(truths, sim.fps)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_every_simulated_landing_is_found_at_its_frame(seed):
    fps, frames, truth = simulated(seed, 40.0)
    assert len(truth) >= 20
    a = JumpAnalyzer(fps)
    got = [L for k, t, c in frames for L in a.update(k, t, c).landings]
    last_complete = truth[-1].contact_end_frame
    got = [L for L in got if L.frame <= last_complete]  # the truth leaves out a phase cut by the end
    assert len(got) == len(truth)
    for L, T in zip(got, truth):
        assert abs(L.frame - T.frame) <= 1
        assert L.feet == T.feet
        # the truth counts whole frames without contact: the flight itself is within a frame of it
        assert L.flight_time_s == pytest.approx(T.flight_time_s, abs=1.5 / fps)
    tracker = SessionTracker(70.0, start_t_s=0.0)
    for L in got:
        tracker.add(L)
    assert tracker.figures(40.0).jump_count == len(truth)


@pytest.mark.slow
def test_simulated_landings_with_depth_noise():
    fps, frames, truth = simulated(2, 40.0, z_noise=1.5)
    a = JumpAnalyzer(fps)
    got = [L for k, t, c in frames for L in a.update(k, t, c).landings]
    got = [L for L in got if L.frame <= truth[-1].contact_end_frame]
    assert len(got) == len(truth)
    errors = sorted(abs(L.frame - T.frame) for L, T in zip(got, truth))
    assert errors[len(errors) // 2] <= 1 and errors[-1] <= 3
