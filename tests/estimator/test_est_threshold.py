import numpy as np
import pytest

from estimator.threshold import class_means, otsu_threshold


def test_two_modes_with_a_gap_split_between_them():
    hist = np.zeros(256)
    hist[40:50] = 100
    hist[200:220] = 50
    t = otsu_threshold(hist)
    assert 49 <= t < 200
    lo, hi = class_means(hist, t)
    assert lo == pytest.approx(44.5) and hi == pytest.approx(209.5)


def test_matches_opencv_on_an_image():
    import cv2

    rng = np.random.default_rng(1)
    img = np.concatenate([rng.normal(60, 10, 3000), rng.normal(170, 20, 7000)])
    img = np.clip(img, 0, 255).astype(np.uint8).reshape(100, 100)
    cv_t, _ = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    hist = np.bincount(img.ravel(), minlength=256)
    assert otsu_threshold(hist) == int(cv_t)


def test_unequal_classes_known_answer():
    # Levels 0 (x3) and 3 (x1): any split in 0..2 separates them; the first is returned.
    assert otsu_threshold(np.array([3, 0, 0, 1])) == 0


def test_single_level_has_no_split():
    with pytest.raises(ValueError, match="two occupied"):
        otsu_threshold(np.array([0, 5, 0]))
