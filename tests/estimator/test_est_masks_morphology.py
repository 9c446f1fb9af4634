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


def region_by_opencv(frame, rim_margin_px, within):
    """find_mat_region as written with OpenCV's morphology (before the by-rows path)."""
    import math

    from estimator.masks import bgr_to_yuv, trampoline_mask
    from estimator.shadow import BEYOND_RIM_SHARE

    v = bgr_to_yuv(frame)[:, :, 2].copy()
    mask = trampoline_mask(v, rim_margin_px=0)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    full = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(full, [cv2.convexHull(max(contours, key=cv2.contourArea))], -1, 255, thickness=cv2.FILLED)
    hull_mask = full.copy()
    if rim_margin_px > 0:
        full = cv2.erode(full, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * rim_margin_px + 1,) * 2))
    if within is not None:
        full = cv2.bitwise_and(full, within)
    x, y, w, h = cv2.boundingRect(full)
    band = int(math.ceil(BEYOND_RIM_SHARE * math.sqrt(cv2.countNonZero(full) / math.pi)))
    reach = cv2.dilate(hull_mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * band + 1,) * 2))
    if within is not None:
        reach = cv2.bitwise_and(reach, within)
    margin = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * max(rim_margin_px, 1) + 1,) * 2)
    beyond = np.where(cv2.dilate(hull_mask, margin) > 0, np.uint8(1), np.uint8(2))
    beyond[(reach == 0) | (full > 0)] = 0
    rx, ry, rw, rh = cv2.boundingRect(reach)
    left = min(8 * math.ceil(max(x - rx, 0) / 8), 8 * (x // 8))
    top = min(8 * math.ceil(max(y - ry, 0) / 8), 8 * (y // 8))
    x0, y0 = x - left, y - top
    x1, y1 = min(max(x + w, rx + rw), full.shape[1]), min(max(y + h, ry + rh), full.shape[0])
    return (x0, y0, x1, y1), full[y0:y1, x0:x1], beyond[y0:y1, x0:x1]


@pytest.mark.parametrize("seed", range(6))
def test_mat_region_is_the_one_opencvs_morphology_gives(seed):
    from estimator.shadow import find_mat_region

    rng = np.random.default_rng(seed)
    frame = rng.integers(40, 90, (240, 320, 3), dtype=np.uint8)  # a textured room
    centre = (int(rng.uniform(100, 220)), int(rng.uniform(80, 160)))
    axes = (int(rng.uniform(60, 170)), int(rng.uniform(50, 130)))  # may leave the image
    cv2.ellipse(frame, centre, axes, float(rng.uniform(0, 180)), 0, 360, (30, 40, 210), -1)
    for _ in range(2):  # feet, one maybe at the rim
        cv2.circle(frame, (centre[0] + int(rng.uniform(-axes[0], axes[0])), centre[1]), 15, (10, 10, 40), -1)
    within = np.zeros((240, 320), np.uint8)
    cv2.circle(within, (160, 120), 150, 255, -1)
    for rim, field in ((0, None), (4, None), (4, within), (9, within)):
        expected = region_by_opencv(frame, rim, field)
        region = find_mat_region(frame, rim, field)
        assert region.box == expected[0]
        assert np.array_equal(region.mask, expected[1]) and np.array_equal(region.beyond, expected[2])
