"""The room behind the springs is no contact: the band beyond the mat's rim, followed by the
fabric's colour during a press at the rim, also takes in whatever red lies behind the springs.
On the paper protocol's generalisation set of seed 5 (`trampoline reproduce --seed 5
--unseen-seed 6`: other lighting, dim) a dark red sofa there was read as contacts 80-180 mm deep
in 7 of its 2400 frames."""

from __future__ import annotations

import math
from pathlib import Path

from estimator.pipeline import Estimator
from formats.camera_file import load_camera
from formats.correction_file import load_correction
from simulator.jig import RobotJig
from simulator.scene import SceneParams, other_lighting

SIM = Path(__file__).resolve().parents[2] / "config" / "sim"


def test_a_dark_red_sofa_behind_the_springs_is_no_contact():
    scene = other_lighting(SceneParams(scene_seed=5), scene_seed=1006)
    jig = RobotJig(scene, seed=1006, robot_base_deg=220.0)  # that set's jig, as reproduce renders it
    est = Estimator(load_camera(SIM / "camera.json"), load_correction(SIM / "correction.json"))
    ref = (-84.524, -181.262, 60.0)  # one of that set's references (an extra on its 16th frame)
    grown = 0
    for _ in range(20):
        contacts = est.process(jig.render(*ref).image).contacts
        grown += est.mode._finder._grown  # the premise: the band beyond the rim was followed
        assert len(contacts) == 1, [(round(c.x_mm), round(c.y_mm), round(c.z_mm), round(c.confidence, 2))
                                    for c in contacts]
        c = contacts[0]
        assert math.hypot(c.x_mm - ref[0], c.y_mm - ref[1]) < 3.0 and abs(c.z_mm - ref[2]) < 3.0
    assert grown >= 1
