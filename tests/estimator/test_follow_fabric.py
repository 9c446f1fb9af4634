"""The compiled grown mat (estimator.rays.follow_fabric) against its definition by labelling:
the components of ``dark | cand`` holding a candidate, of ``lit | rest`` holding a resting
point (8-connected, cv2.connectedComponents), on random grids with a rim band."""

from __future__ import annotations

import cv2
import numpy as np

from estimator.rays import FABRIC_RED_OVER_GREEN, follow_fabric


def _by_labels(small, green, thr, cand, beyond, rest, kernel):
    fabric = small > green.astype(np.float32) * np.float32(FABRIC_RED_OVER_GREEN)
    below = small < thr
    far, margin = beyond == 2, beyond == 1
    lit_out = fabric & far & ~below
    dark = fabric & ((far & below) | (margin & (small < thr // 2)))
    grow = np.zeros(small.shape, bool)
    n, labels = cv2.connectedComponents((dark | cand).view(np.uint8), connectivity=8)
    seeded = np.zeros(n, bool)
    seeded[labels[cand]] = True
    seeded[0] = False
    grow |= dark & seeded[labels]
    near = cv2.dilate(lit_out.view(np.uint8), kernel) > 0
    lit = lit_out | (fabric & near & margin)
    n, labels = cv2.connectedComponents((lit | (rest > 0)).view(np.uint8), connectivity=8)
    kept = np.zeros(n, bool)
    kept[labels[rest > 0]] = True
    kept[0] = False
    grow |= lit & kept[labels]
    return grow


def test_follow_fabric_is_the_labelled_definition():
    rng = np.random.default_rng(3)
    h, w, d = 40, 44, 3
    yy, xx = np.mgrid[0:h, 0:w]
    r = np.hypot(yy - h / 2, xx - w / 2)
    rest = np.where(r < 13, 255, 0).astype(np.uint8)
    beyond = np.select([r < 13, r < 15, r < 19], [0, 1, 2], 0).astype(np.uint8)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    dy, dx = np.nonzero(kernel)
    dy, dx = dy.astype(np.int64) - 2, dx.astype(np.int64) - 2
    band = np.flatnonzero(beyond).astype(np.int64)
    grown_seen = 0
    for i in range(60):
        frame = rng.integers(0, 256, (h * d + 5, w * d + 9, 3), np.uint8)[:, 2:]  # a view: padded rows
        x0, y0 = 4, 2
        green = np.ascontiguousarray(frame[y0 : y0 + h * d : d, x0 : x0 + w * d : d, 1])
        # Red mostly over green (fabric), some of it dark: lit and dark fabric both occur.
        small = np.clip(green.astype(np.int64) * rng.uniform(1.5, 3.5, (h, w)), 0, 255).astype(np.uint8)
        if i % 10 == 0:
            small = green.copy()  # red no brighter than green: no fabric, nothing grows
        thr = rng.integers(20, 200, (h, w), dtype=np.uint8)
        cand = np.where((rest > 0) & (rng.random((h, w)) < 0.05), 255, 0).astype(np.uint8)
        expected = _by_labels(small, green, thr, cand > 0, beyond, rest, kernel)
        small_mask, outside = rest.copy(), cv2.bitwise_not(rest)
        grown = follow_fabric(frame, x0, y0, d, small, thr, cand, beyond, band, rest, dy, dx,
                              small_mask, outside)
        assert grown == bool(expected.any())
        want = rest.copy()
        want[expected] = 255
        if grown:
            grown_seen += 1
            assert np.array_equal(small_mask, want)
            assert np.array_equal(outside, cv2.bitwise_not(want))
        else:
            assert np.array_equal(small_mask, rest)
    assert 0 < grown_seen < 60
