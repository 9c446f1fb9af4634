"""The shadow finder's per-frame shortcuts give OpenCV's very values: the candidate threshold by
one table lookup (instead of threshold then convertScaleAbs), the blobs' centroids by bincount
over the labels (instead of connectedComponentsWithStats)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from estimator.shadow import ShadowFinder, contact_level_table, find_mat_region
from tests.estimator.est_scenes import render


@pytest.mark.parametrize("min_lit, ratio", [(30.0, 0.55), (0.0, 0.3), (29.5, 0.99), (255.0, 0.5)])
def test_the_contact_level_table_is_opencvs_threshold_then_scale(min_lit, ratio):
    env = np.random.default_rng(0).integers(0, 256, (77, 91), dtype=np.uint8)
    env[0, :] = 255
    env[1, :] = np.arange(91)
    _, lit = cv2.threshold(env, min_lit, 0, cv2.THRESH_TOZERO)
    expected = cv2.convertScaleAbs(lit, alpha=ratio)
    assert np.array_equal(cv2.LUT(env, contact_level_table(min_lit, ratio)), expected)


def test_the_blobs_centres_are_opencvs_centroids():
    frame = render([(-150.0, 40.0, 30.0), (120.0, -90.0, 60.0), (10.0, 160.0, 5.0)], noise=2.0)
    finder = ShadowFinder(find_mat_region(frame))
    blobs = finder.blobs(frame)
    assert blobs is not None and len(blobs.contours) == 3
    _, labels, _, centroids = cv2.connectedComponentsWithStats(finder._cand_small, connectivity=8)
    d = finder.params.downscale
    for contour, centre in zip(blobs.contours, blobs.centres, strict=True):
        cx, cy = contour[0, 0]
        expected = (centroids[labels[cy, cx]] * d + finder.region.box[:2]).astype(np.float32)
        assert np.array_equal(centre, expected)
