"""A contact is on the fabric: the default mode leaves out a shadow located beyond the mat.

The feet bench (bench/feet.py) found 21 extra contacts that were small blobs at the rim (41-133
px) located 400-2000 mm from the centre of a mat 470 mm in radius.
"""

from __future__ import annotations

import math

import numpy as np

from estimator.correction import Correction
from estimator.pipeline import Estimator
from estimator.shadow import Shadow
from tests.estimator.est_scenes import CAMERA, MAT_DISTANCE, render


def _shadow_at(estimator: Estimator, x_mm: float, y_mm: float) -> Shadow:
    """The outline of a 100 mm disc resting on the mat at (x, y), as the camera sees it."""
    pose = estimator.correction.mat_pose()
    t = np.linspace(0, 2 * math.pi, 48, endpoint=False)
    disc = np.stack([x_mm - pose.offset_mm[0] + 50 * np.cos(t), y_mm - pose.offset_mm[1] + 50 * np.sin(t),
                     np.full(t.size, MAT_DISTANCE)], axis=1)
    outline = CAMERA.project(disc).astype(np.float32)
    cx, cy = outline.mean(axis=0)
    return Shadow(outline, 1000.0, 0.1, 1.0, 0.5, (float(cx), float(cy), 20.0, 20.0, 0.0))


def test_a_shadow_located_beyond_the_mat_is_no_contact():
    est = Estimator(CAMERA, Correction.nominal("default", MAT_DISTANCE, 100.0))
    assert len(est.process(render([(300.0, 0.0, 30.0)])).contacts) == 1  # the mat region is found
    mode = est.mode
    # This scene's mat is seen to ~560 mm from its centre (its fabric and hem).
    inside, _ = mode.locate_detected([_shadow_at(est, 400.0, 0.0)], 100.0)
    outside, _ = mode.locate_detected([_shadow_at(est, -600.0, 600.0)], 100.0)
    assert abs(np.hypot(*inside[0, :2]) - 400.0) < 10.0
    assert abs(inside[0, 2]) < 5.0  # at rest: the disc is located where it was drawn
    assert np.isnan(outside).all()


def test_a_contact_placed_beyond_the_mat_under_a_longer_length_is_no_foot():
    """The bound holds after the analyzer places a contact again under its foot's length: 11 of
    the feet bench's 12 extra contacts were rim blobs located inside the reach under the typed
    length and placed beyond it under the longer learned one."""
    from analytics import AnalyticsSettings, JumpAnalyzer
    from estimator.contact import Contact, Ellipse

    est = Estimator(CAMERA, Correction.nominal("default", MAT_DISTANCE, 100.0))
    assert len(est.process(render([(300.0, 0.0, 30.0)])).contacts) == 1  # the mat region is found
    rim, centre = _shadow_at(est, 520.0, 0.0), _shadow_at(est, 0.0, 40.0)
    xyz, planes = est.mode.locate_detected([rim, centre], 100.0)
    reach = planes[0].mat_reach_mm
    assert 520.0 < reach < 1.3 * 520.0 and planes[1].mat_reach_mm == reach
    assert np.isfinite(xyz).all()  # both on the mat under 100 mm
    e = Ellipse(320.0, 240.0, 20.0, 20.0, 0.0)
    contacts = [Contact(*map(float, p), 1000.0, 0.9, e, plane) for p, plane in zip(xyz, planes)]
    for length, n_kept in ((100.0, 2), (130.0, 1)):  # 130 mm: the rim blob 676 mm out
        a = JumpAnalyzer(90.0, AnalyticsSettings(), depth=est.depth_model, foot_length_mm=length,
                         typed=True)
        update = a.update(0, 0.0, contacts)
        assert len(a.last_contacts) == n_kept and len(update.feet) == n_kept
        assert all(np.hypot(c.x_mm, c.y_mm) <= reach for c in a.last_contacts)
    # The dropped blob began no track: in the next frame, with no contact, one foot is held.
    foot_id = a.last_contacts[0].foot_id
    update = a.update(1, 1 / 90.0, [])
    assert [(f.id, f.in_contact) for f in update.feet] == [(foot_id, False)]
