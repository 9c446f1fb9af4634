import numpy as np

from simulator.live import SimulatedTrampoline


def test_same_seed_same_frames_and_truth():
    a, b = SimulatedTrampoline(seed=5), SimulatedTrampoline(seed=5)
    for _ in range(3):
        fa, fb = a.next_frame(), b.next_frame()
        assert fa.index == fb.index and fa.truth == fb.truth
        assert np.array_equal(fa.image, fb.image)
    assert fa.image.shape == (480, 640, 3) and fa.image.dtype == np.uint8


def test_different_seeds_differ():
    a, b = SimulatedTrampoline(seed=1), SimulatedTrampoline(seed=2)
    assert not np.array_equal(a.next_frame().image, b.next_frame().image)


def test_frame_times_follow_fps():
    sim = SimulatedTrampoline(seed=0, fps=60.0)
    frames = [sim.next_frame() for _ in range(3)]
    assert [f.index for f in frames] == [0, 1, 2]
    assert np.allclose([f.t_s for f in frames], [0, 1 / 60, 2 / 60])
    assert {t.foot for t in frames[0].truth} == {"left", "right"}


def test_robot_jig_other_lighting_differs_and_is_deterministic():
    from simulator.jig import RobotJig
    from simulator.scene import SceneParams, other_lighting

    base = SceneParams()
    a = RobotJig(base, seed=4).render(100.0, 50.0, 30.0)
    b = RobotJig(base, seed=4).render(100.0, 50.0, 30.0)
    c = RobotJig(other_lighting(base), seed=4).render(100.0, 50.0, 30.0)
    assert np.array_equal(a.image, b.image) and a.actual == b.actual
    assert a.commanded == (100.0, 50.0, 30.0) and max(abs(p - q) for p, q in zip(a.actual, a.commanded)) < 1.0
    assert np.abs(a.image.astype(int) - c.image.astype(int)).mean() > 5


def test_random_scenes_are_seeded_plausible_and_render():
    from simulator.scene import random_scene

    a, b, c = random_scene(3), random_scene(3), random_scene(4)
    assert a == b and a != c
    for sc in (a, c):
        assert 240 < sc.trampoline.mat_distance_mm < 270 and 0.35 <= sc.feet.width_ratio <= 0.41
        assert sc.light.mat_bgr[2] > 2.5 * max(sc.light.mat_bgr[:2])  # still a red fabric
    f = SimulatedTrampoline(seed=1, scene=a).next_frame()
    assert f.image.shape == (480, 640, 3) and f.image.std() > 10
