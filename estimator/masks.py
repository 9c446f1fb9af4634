"""The paper's mask stages (Section II-B), one function each, on 8-bit images.

Masks are ``uint8`` images of 0 and 255 with the frame's shape ``(H, W)``.
"""

from __future__ import annotations

import cv2
import numpy as np

from estimator.threshold import class_means, otsu_threshold

# A red mat stands out in V (Red - Y) by far more than this; less means no mat is in view
# (a black, white or covered frame), and then there is nothing to look for.
MIN_MAT_V_CONTRAST = 12.0
# The lit mat fills a sizeable part of the view; a tiny red blob is not a mat.
MIN_MAT_FRACTION = 0.02
# Inside its outline the mat is red except where feet shadow it (two feet pressed 140 mm deep at
# the centre leave 0.82 of it red); an "outline" around a speckle of red and not-red pixels
# (sensor noise, a glitching camera: 0.51) is no mat, and a region found there would be kept
# for mat_refresh_frames and turn the dark surround into contacts on the frames that follow.
MIN_MAT_SOLIDITY = 0.6


def bgr_to_yuv(frame_bgr: np.ndarray, dst: np.ndarray | None = None) -> np.ndarray:
    """Eq. (1): BGR ``(H, W, 3)`` uint8 to YUV ``(H, W, 3)`` uint8 (U, V offset by 128)."""
    return cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2YUV, dst=dst)


def trampoline_mask(v: np.ndarray, rim_margin_px: int = 4) -> np.ndarray:
    """The red pad: Otsu on the V channel ``(H, W)``, its largest component, filled.

    The paper takes the Otsu split as the region of interest; the foot shadow is dark and so not
    red, so the region is filled (its outer contour drawn solid) for the shadow to stay inside it.
    The outermost ``rim_margin_px`` (pixels mixing mat, springs and frame) are left out, or they
    would be the dark class of the foot mask's Otsu split on an empty mat.
    An image without a distinctly red region, or whose red outline holds mostly pixels that
    are not red (noise), gives an all-zero mask.
    """
    mask, _ = trampoline_outline(v)
    if rim_margin_px > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * rim_margin_px + 1,) * 2)
        mask = cv2.erode(mask, k)
    return mask


def trampoline_outline(v: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`trampoline_mask` without a rim margin, and the outer contour it is filled from
    (None when the mask is empty): the mat region's hull is taken from it."""
    hist = cv2.calcHist([v], [0], None, [256], [0, 256]).ravel()
    mask = np.zeros(v.shape, np.uint8)
    if np.count_nonzero(hist) < 2:
        return mask, None
    t = otsu_threshold(hist)
    lo, hi = class_means(hist, t)
    if hi - lo < MIN_MAT_V_CONTRAST:
        return mask, None
    binary = cv2.compare(v, t, cv2.CMP_GT)
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return mask, None
    largest = max(contours, key=cv2.contourArea)
    if cv2.contourArea(largest) < MIN_MAT_FRACTION * v.size:
        return mask, None
    cv2.drawContours(mask, [largest], -1, 255, thickness=cv2.FILLED)
    if cv2.countNonZero(cv2.bitwise_and(binary, mask)) < MIN_MAT_SOLIDITY * cv2.countNonZero(mask):
        mask[:] = 0
        return mask, None
    return mask, largest


def gray_adjusted(yuv: np.ndarray) -> np.ndarray:
    """Eq. (2): ``Gray_adj = V - U + Y`` with saturating 8-bit arithmetic, ``(H, W)`` uint8."""
    y, u, v = cv2.split(yuv)
    return cv2.add(cv2.subtract(v, u), y)


def amplify_contrast(gray: np.ndarray, gain: float = 2.0, mask: np.ndarray | None = None) -> np.ndarray:
    """Contrast control: ``pivot + gain * (gray - pivot)``, saturated to 8 bits, where the pivot
    is the mean of ``gray`` inside ``mask`` (the mat) so the stretch is centred on the mat."""
    if gain <= 0:
        raise ValueError(f"amplify_contrast: gain must be positive, got {gain}")
    pivot = float(cv2.mean(gray, mask=mask)[0]) if mask is not None else 128.0
    return cv2.addWeighted(gray, gain, gray, 0.0, pivot * (1.0 - gain))


def foot_mask(gray: np.ndarray, within: np.ndarray | None = None, min_contrast: float = 0.6) -> np.ndarray:
    """The foot shadow: the DARK class of Otsu's split of ``gray`` (the whole image, as in the
    paper, or only the pixels of the mask ``within``); Eq. (3) then keeps the part on the mat.

    Over the whole image the split falls between the dark surroundings and shadow on one side
    and the lit mat and room on the other, which keeps a lighting gradient across the mat out
    of the foot mask; restricted to the mat, the gradient itself is what Otsu splits.
    A split whose dark class is not clearly darker than the bright one (dark mean above
    ``min_contrast`` times the bright mean) is texture, not a foot: no mask.
    """
    hist = cv2.calcHist([gray], [0], within, [256], [0, 256]).ravel()
    mask = np.zeros(gray.shape, np.uint8)
    if np.count_nonzero(hist) < 2:
        return mask
    t = otsu_threshold(hist)
    lo, hi = class_means(hist, t)
    if lo > min_contrast * hi:
        return mask
    return cv2.compare(gray, t, cv2.CMP_LE)


def contact_mask(foot: np.ndarray, trampoline: np.ndarray) -> np.ndarray:
    """Eq. (3): ``Dst = Mask_foot AND Mask_trampoline``."""
    return cv2.bitwise_and(foot, trampoline)


# Morphology with a large elliptic kernel costs OpenCV ~0.25 ms per kernel row on a full frame
# (the mat region's 41 px band: ~10 ms, a 15 ms frame every mat refresh). A mask made of one run
# of pixels per row (a filled convex outline) is dilated or eroded exactly by its rows' ends.
_BIG = 1 << 30


def _row_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Each row's first and last set column ``(H,)`` int32 of a mask whose every row has some,
    or None when a row has none or more than one run."""
    on = mask != 0
    first = np.argmax(on, axis=1).astype(np.int32)
    last = np.int32(mask.shape[1] - 1) - np.argmax(cv2.flip(on.view(np.uint8), 1).view(bool), axis=1).astype(np.int32)
    count = cv2.reduce(on.view(np.uint8), 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel()
    if not (count.all() and np.array_equal(count, last - first + 1)):
        return None
    return first, last


def _windows(values: np.ndarray, width: int) -> np.ndarray:
    """``(width, N - width + 1)`` read-only view whose column i is ``values[i : i + width]``
    (reduced over axis 0: row against row, fast; sliding_window_view's layout reduces slowly)."""
    step = values.strides[0]
    return np.lib.stride_tricks.as_strided(values, (width, values.size - width + 1), (step, step),
                                           writeable=False)


MaskRuns = tuple[int, int, np.ndarray, np.ndarray]  # box's left, top; each row's first, last


def mask_runs(mask: np.ndarray) -> MaskRuns | None:
    """The runs of a mask whose bounding box has one run per row (a filled convex outline), for
    :func:`ellipse_morphology`; None for any other mask."""
    x, y, bw, bh = cv2.boundingRect(mask)
    runs = _row_runs(mask[y : y + bh, x : x + bw]) if bw > 0 else None
    return None if runs is None else (x, y, runs[0] + np.int32(x), runs[1] + np.int32(x))


def ellipse_morphology(mask: np.ndarray, radius: int, dilate: bool,
                       runs: MaskRuns | None) -> np.ndarray:
    """``cv2.dilate`` or ``cv2.erode`` of a uint8 0/255 ``mask`` with OpenCV's elliptic kernel of
    size ``2 radius + 1``, the same pixels; by the rows' ``runs`` (:func:`mask_runs` of the
    mask, computed once for several calls) when given (and, to dilate, when consecutive rows
    touch: then the kernel's rows placed on them join into one run per output row); by OpenCV
    otherwise."""
    h, w = mask.shape
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1,) * 2)
    if runs is not None and radius > 0:
        _, y, first, last = runs
        bh = first.size
        # Each of the kernel's rows is one run centred on its anchor (getStructuringElement).
        half = (np.count_nonzero(k, axis=1) // 2).astype(np.int32)[:, None]
        win = 2 * radius + 1
        if dilate and bool(np.all(first[1:] <= last[:-1] + 1) and np.all(first[:-1] <= last[1:] + 1)):
            # Output rows y - r .. y + bh - 1 + r: kernel row j on mask row (output row + j - r).
            pad = np.full(2 * radius, _BIG, np.int32)
            lo = (_windows(np.concatenate([pad, first, pad]), win) - half).min(axis=0)
            hi = (_windows(np.concatenate([-pad, last, -pad]), win) + half).max(axis=0)
            return _paint_runs(lo, hi, y - radius, (h, w))
        if not dilate:
            # Beyond the image counts as set (OpenCV's default border for erosion): a run
            # reaching the image's edge goes on beyond it, and so do rows beyond the image;
            # an empty row inside the image (beyond the box) sets nothing within reach.
            first = np.where(first == 0, np.int32(-_BIG), first)
            last = np.where(last == w - 1, np.int32(_BIG), last)
            top = np.full(radius, -_BIG if y == 0 else _BIG, np.int32)
            bottom = np.full(radius, -_BIG if y + bh == h else _BIG, np.int32)
            lo = (_windows(np.concatenate([top, first, bottom]), win) + half).max(axis=0)
            hi = (_windows(np.concatenate([-top, last, -bottom]), win) - half).min(axis=0)
            return _paint_runs(lo, hi, y, (h, w))
    return cv2.dilate(mask, k) if dilate else cv2.erode(mask, k)


def _paint_runs(lo: np.ndarray, hi: np.ndarray, top: int, shape: tuple[int, int]) -> np.ndarray:
    """A 0/255 mask of ``shape`` whose row ``top + i`` holds the run ``lo[i]..hi[i]`` (clipped
    to the image; none where ``lo > hi``), the rows not given empty."""
    h, w = shape
    out = np.zeros(shape, np.uint8)
    a, b = max(top, 0), min(top + lo.size, h)
    if a >= b:
        return out
    lo = np.maximum(lo[a - top : b - top], 0)
    hi = np.minimum(hi[a - top : b - top], w - 1)
    empty = lo > hi
    if empty.all():
        return out
    x0, x1 = int(lo[~empty].min()), int(hi[~empty].max()) + 1
    width = x1 - x0
    lo = np.where(empty, width, lo - x0)  # an empty row: a run of none at its end
    hi = np.where(empty, width - 1, hi - x0)
    # Run-length decoding: zeros up to each run, the run, zeros to the row's end.
    counts = np.empty(2 * lo.size + 1, np.int64)
    counts[0] = lo[0]
    counts[1:-1:2] = hi - lo + 1
    counts[2:-1:2] = width - 1 - hi[:-1] + lo[1:]
    counts[-1] = width - 1 - hi[-1]
    values = np.zeros(counts.size, np.uint8)
    values[1::2] = 255
    out[a:b, x0:x1] = np.repeat(values, counts).reshape(b - a, width)
    return out


def dilate_ellipse(mask: np.ndarray, radius: int) -> np.ndarray:
    """``cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 r + 1,) * 2))``, the
    same pixels, fast for a filled convex outline."""
    return ellipse_morphology(mask, radius, True, mask_runs(mask))


def erode_ellipse(mask: np.ndarray, radius: int) -> np.ndarray:
    """``cv2.erode`` with the same kernel (beyond the image counts as set, as in OpenCV), the
    same pixels, fast for a filled convex outline."""
    return ellipse_morphology(mask, radius, False, mask_runs(mask))
