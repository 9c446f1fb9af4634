"""The mat region's morphology by rows (estimator.masks.dilate_ellipse / erode_ellipse) gives
OpenCV's very pixels, on the filled outlines it is fast for and on the masks it hands to OpenCV."""

import cv2
import numpy as np
import pytest

from estimator.masks import dilate_ellipse, erode_ellipse


def masks(seed: int, count: int):
    rng = np.random.default_rng(seed)
    h, w = 120, 160
    for i in range(count):
        m = np.zeros((h, w), np.uint8)
        pts = rng.uniform([-30, -30], [w + 30, h + 30], (int(rng.integers(3, 10)), 2)).astype(np.int32)
        kind = i % 5
        if kind == 0:  # a filled convex outline, maybe cut by the image's edges
            cv2.drawContours(m, [cv2.convexHull(pts)], -1, 255, thickness=cv2.FILLED)
        elif kind == 1:
            cv2.circle(m, (int(rng.uniform(0, w)), int(rng.uniform(0, h))), int(rng.uniform(0, 90)), 255, -1)
        elif kind == 2:  # any polygon: rows of several runs, rows apart
            cv2.fillPoly(m, [pts], 255)
        elif kind == 3:  # two disks: a gap of empty rows, or two runs in a row
            for _ in range(2):
                cv2.circle(m, (int(rng.uniform(0, w)), int(rng.uniform(0, h))), int(rng.uniform(2, 30)), 255, -1)
        else:  # speckle
            m[rng.uniform(size=(h, w)) < 0.02] = 255
        yield m
    yield np.zeros((h, w), np.uint8)
    yield np.full((h, w), 255, np.uint8)
    yield np.pad(np.full((h - 2, w - 2), 255, np.uint8), 1)


@pytest.mark.parametrize("radius", [1, 2, 4, 7, 20, 41])
def test_dilate_and_erode_by_rows_are_opencvs(radius):
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1,) * 2)
    for m in masks(radius, 60):
        assert np.array_equal(dilate_ellipse(m, radius), cv2.dilate(m, kernel))
        assert np.array_equal(erode_ellipse(m, radius), cv2.erode(m, kernel))


def test_radius_zero_is_the_mask():
    m = next(masks(0, 1))
    assert np.array_equal(dilate_ellipse(m, 0), m) and np.array_equal(erode_ellipse(m, 0), m)
