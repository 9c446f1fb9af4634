"""Otsu's threshold (Otsu 1979), on a histogram, so it can be restricted to a region."""

from __future__ import annotations

import numpy as np


def otsu_threshold(hist: np.ndarray) -> int:
    """The level ``t`` maximising the between-class variance of the split ``<= t`` / ``> t``.

    ``hist (L,)`` are counts of the levels ``0..L-1``. Among equally good levels (an empty gap
    between two modes) the first is returned, as OpenCV does. A histogram with fewer than two
    occupied levels has no split and raises ``ValueError``.
    """
    h = np.asarray(hist, dtype=np.float64).ravel()
    if h.size < 2 or np.any(h < 0) or not np.all(np.isfinite(h)):
        raise ValueError("otsu_threshold: hist must hold >= 2 finite non-negative counts")
    if np.count_nonzero(h) < 2:
        raise ValueError("otsu_threshold: the histogram has fewer than two occupied levels")
    levels = np.arange(h.size, dtype=np.float64)
    w0 = np.cumsum(h)
    total = w0[-1]
    m0 = np.cumsum(h * levels)
    w1 = total - w0
    with np.errstate(invalid="ignore", divide="ignore"):
        between = (m0[-1] * w0 - m0 * total) ** 2 / (w0 * w1)
    between[(w0 == 0) | (w1 == 0)] = -1.0
    best = between.max()
    # Tolerance for float noise: equally good levels count as ties.
    return int(np.flatnonzero(between >= best * (1 - 1e-12))[0])


def class_means(hist: np.ndarray, threshold: int) -> tuple[float, float]:
    """Mean level of the classes ``<= threshold`` and ``> threshold`` of ``hist``."""
    h = np.asarray(hist, dtype=np.float64).ravel()
    levels = np.arange(h.size, dtype=np.float64)
    lo, hi = h[: threshold + 1], h[threshold + 1 :]
    m_lo = float((lo * levels[: threshold + 1]).sum() / max(lo.sum(), 1e-12))
    m_hi = float((hi * levels[threshold + 1 :]).sum() / max(hi.sum(), 1e-12))
    return m_lo, m_hi
