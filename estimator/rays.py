"""The shadow finder's full-resolution stage as one compiled function (numba): rays through each
blob's coarse outline, the frame, lit envelope and mat sampled along them, the lit level beyond
the edge, and the sub-pixel crossing of each ray (with the silhouette rule beyond the rim); and
the subsampled grid's mat grown beyond the rim where a deep press pulls fabric into view
(:func:`follow_fabric`).

Why compiled: written with numpy and OpenCV this stage was ~90 calls a frame on a few thousand
samples, each call's overhead far above its work (a flat profile: interpreter, numpy dispatch,
OpenCV's per-call setup). One call does it all here.

Why these exact operations: every value is the one the numpy/OpenCV version gave, bit for bit
(checked on jig and session frames, every contact field: ``bench/estimator_probe.py compare
--exact``): float32 where that was float32, in the same order (numpy's row sums left to right,
its ``reduceat`` by pairwise summation), and the samples as OpenCV 5's ``remap`` computes them
(bilinear: ``v00 + ax (v01 - v00)`` per row then between rows as fused multiply-adds, uint8
rounded to nearest even; nearest: the coordinate rounded to nearest even; out of the
image: the edge pixel for bilinear, 0 for nearest).

Compiled once per machine and cached beside this file (``cache=True``; where that is not
writable, ``NUMBA_CACHE_DIR`` or numba's user cache directory; where none is, compiled at every
start, never refused): see docs/estimator.md, "Compiled ray stage".
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.core.extending import intrinsic

# Rays go from a blob's centre unless that is more than 60 degrees off the outline's normal.
RADIAL_MIN_COS = 0.5
MIN_TURN_AREA = 24.0  # grid px inside the coarse contour (~400 px): smaller blobs stay radial
MAX_OUTLINE_POINTS = 96  # per blob: enough for a sub-pixel ellipse; more only costs time
# Light through a red fabric stays red, lit or in a contact's shadow (red >= 2.5x green on a lit
# red mat and in a contact's shadow alike); the frame, springs, hem and room behind the rim are not
# (red ~1-1.5x green).
FABRIC_RED_OVER_GREEN = 2.0


def compiled(*signature, **options):
    """``njit(..., cache=True)`` where numba can write a cache, plain ``njit`` where it cannot.

    numba refuses ``cache=True`` outright ("no locator available") when neither this file's
    ``__pycache__`` nor ``NUMBA_CACHE_DIR`` nor the user's cache folder is writable: a read-only
    install with no home, as under systemd's ProtectSystem=strict + ProtectHome=yes. Without
    a cache the function is compiled at every start (seconds), which beats a server that
    cannot import its estimator."""

    def decorate(fn):
        try:
            return njit(*signature, cache=True, **options)(fn)
        except RuntimeError as exc:
            if "no locator available" not in str(exc):
                raise
            return njit(*signature, **options)(fn)

    return decorate


@intrinsic
def _fma(typingctx, a, b, c):
    """a * b + c rounded once (float32), as OpenCV's float remap computes it."""
    sig = types.float32(types.float32, types.float32, types.float32)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@compiled(nogil=True, error_model="numpy", inline="always")
def _hypot(x, y):
    # C's hypotf (what np.hypot calls on float32): the double sum's root, rounded to float32.
    return np.float32(math.sqrt(np.float64(x) * np.float64(x) + np.float64(y) * np.float64(y)))


@compiled(nogil=True, error_model="numpy", inline="always")
def _bilinear_u8(frame, ch, xa, xb, ya, yb, wx, wy):
    # Along each row, then between the rows, with fused multiply-adds; rounded to nearest even.
    f32 = np.float32
    v00, v01 = f32(frame[ya, xa, ch]), f32(frame[ya, xb, ch])
    v10, v11 = f32(frame[yb, xa, ch]), f32(frame[yb, xb, ch])
    i0 = _fma(wx, v01 - v00, v00)
    i1 = _fma(wx, v11 - v10, v10)
    return min(max(np.rint(_fma(wy, i1 - i0, i0)), f32(0.0)), f32(255.0))


@compiled(nogil=True, error_model="numpy", inline="always")
def _floor(x):
    # math.floor without libm's floorf call (4 a sample); exact for |x| < 2**31.
    i = int(x)
    return i - 1 if np.float32(i) > x else i


@compiled(nogil=True, error_model="numpy", inline="always")
def _clip01(v):
    return min(max(v, np.float32(0.0)), np.float32(1.0))


@compiled(nogil=True, error_model="numpy")
def _fabric_ray(red, green, fabric):
    # Fabric by colour, and a ray leaves it where two samples in a row are not fabric (at the
    # first of them): in a contact's shadow (red ~25 over green ~10 DN) one sample in ten fails
    # the colour by sensor noise alone.
    for j in range(red.size):
        fabric[j] = red[j] > np.float32(FABRIC_RED_OVER_GREEN) * green[j]
    for j in range(red.size - 1):
        fabric[j] = fabric[j] or fabric[j + 1]


@compiled(nogil=True, error_model="numpy")
def fabric_along(samples_bgr):
    """Which samples ``(M, S, 3)`` uint8 BGR along rays are fabric (``(M, S)`` bool), as
    :func:`trace_rays` tells them beyond the resting rim."""
    m, n = samples_bgr.shape[0], samples_bgr.shape[1]
    fabric = np.empty((m, n), np.bool_)
    for r in range(m):
        _fabric_ray(samples_bgr[r, :, 2].astype(np.float32), samples_bgr[r, :, 1].astype(np.float32),
                    fabric[r])
    return fabric


@compiled(nogil=True, error_model="numpy")
def _pairwise(v, lo, n):
    """numpy's pairwise float32 sum of ``v[lo:lo + n]`` (what its reductions use)."""
    if n < 8:
        res = np.float32(0.0)
        for i in range(n):
            res += v[lo + i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = v[lo], v[lo + 1], v[lo + 2], v[lo + 3]
        r4, r5, r6, r7 = v[lo + 4], v[lo + 5], v[lo + 6], v[lo + 7]
        i = 8
        while i < n - n % 8:
            r0 += v[lo + i]
            r1 += v[lo + i + 1]
            r2 += v[lo + i + 2]
            r3 += v[lo + i + 3]
            r4 += v[lo + i + 4]
            r5 += v[lo + i + 5]
            r6 += v[lo + i + 6]
            r7 += v[lo + i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += v[lo + i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise(v, lo, n2) + _pairwise(v, lo + n2, n - n2)


# Compiled (or loaded from the cache) when this module is imported, not at the first frame: a
# server pays it while starting, before it listens, and not with the GIL held mid-stream.
# Any array layout: a frame may be a view.
_TRACE_RAYS = (
    "Tuple((float32[:, ::1], boolean[::1], int64[::1], int64[::1], float64[::1]))("
    "uint8[:, :, :], float32[:, :], uint8[:, :], boolean, int32[:, :], int64[:], float32[:, :],"
    " float64[:], float32[:], int64, float32[:], int64, float64)")


@compiled(_TRACE_RAYS, nogil=True, error_model="numpy")
def trace_rays(frame, env, mat, grown, points, lengths, centres, cores, origin, downscale,
               offsets, edge, contact_ratio):
    """Every blob's rays in one pass.

    ``frame (H, W, 3)`` uint8 BGR; ``env (h, w)`` float32, the lit envelope on the subsampled
    grid (its sample (i, j) is pixel (d j, d i) of the mat region); ``mat`` uint8 over the mat
    region's box: without ``grown`` the mat mask (nonzero on the mat), with it the joint code
    (255 the resting mat, 1 the band beyond it, else 0). ``points (N, 2)`` int32, the blobs'
    outer contours on the grid, concatenated, ``lengths (B,)`` each one's point count;
    ``centres (B, 2)`` float32 frame pixels; ``cores (B,)`` float64; ``origin (2,)`` float32,
    the region's box corner; ``offsets (S,)`` float32 sample positions along a ray, the first
    ``edge`` searched for the crossing, the rest read the lit mat beyond it.

    Returns ``outline (M, 2)`` float32 (each ray's crossing; meaningful where ``ok``), ``ok
    (M,)`` bool, ``sizes (B,)`` rays per blob, ``n_lit (B,)`` lit samples per blob and ``lits
    (B,)`` its mean lit level."""
    f32 = np.float32
    d = downscale
    nb = lengths.size
    n_samples = offsets.size
    h, w = frame.shape[0], frame.shape[1]
    eh, ew = env.shape
    mh, mw = mat.shape
    ratio = f32(contact_ratio)
    tiny = f32(1e-6)
    sizes = np.empty(nb, np.int64)
    total = 0
    for b in range(nb):
        sizes[b] = min(MAX_OUTLINE_POINTS, d * lengths[b])
        total += sizes[b]
    pts = np.empty((total, 2), np.float32)
    unit = np.empty((total, 2), np.float32)
    blob_of = np.empty(total, np.int64)
    # Rays: the contour densified d-fold (evenly along it), from the blob's centre, or along the
    # outline's outward normal where that is more than 60 degrees off the radial direction (a bare
    # foot's arch, a sole bent by the lens near the rim: a ray from the centre starts outside the
    # shadow or crosses lit mat there). OpenCV's outer contours run counter-clockwise on screen:
    # the outward side is to the right of the way they go.
    start = 0
    m = 0
    for b in range(nb):
        n = lengths[b]
        k = sizes[b]
        area = 0.0  # cv2.contourArea (whole numbers: exact in any order)
        px, py = points[start + n - 1, 0], points[start + n - 1, 1]
        for i in range(n):
            qx, qy = points[start + i, 0], points[start + i, 1]
            area += np.float64(px) * qy - np.float64(py) * qx
            px, py = qx, qy
        # A small or thin blob's contour gives no direction worth following (a sliver along the
        # rim, its two sides a grid step apart): only radial rays there.
        turns = abs(area * 0.5) >= MIN_TURN_AREA
        step = f32(n / k)
        cx, cy = centres[b, 0], centres[b, 1]
        for i in range(k):
            t = f32(i) * step
            i0 = int(t)
            frac = t - f32(i0)
            ax, ay = f32(points[start + i0, 0]), f32(points[start + i0, 1])
            i1 = start + (i0 + 1) % n
            x = (ax + (f32(points[i1, 0]) - ax) * frac) * f32(d) + origin[0]
            y = (ay + (f32(points[i1, 1]) - ay) * frac) * f32(d) + origin[1]
            pts[m, 0], pts[m, 1] = x, y
            dx, dy = x - cx, y - cy
            norm = max(_hypot(dx, dy), tiny)  # a point at the centre: no direction, no edge
            ux, uy = dx / norm, dy / norm
            if turns:
                ia, ib = start + (i0 + 2) % n, start + (i0 - 2) % n
                tx = f32(points[ia, 0]) - f32(points[ib, 0])
                ty = f32(points[ia, 1]) - f32(points[ib, 1])
                nx, ny = -ty, tx
                nn = _hypot(nx, ny)
                nx, ny = nx / max(nn, tiny), ny / max(nn, tiny)
                # (Not at a spur of the coarse contour, out and back along itself.)
                if nn >= f32(2.0) and ux * nx + uy * ny < f32(RADIAL_MIN_COS):
                    ux, uy = nx, ny
            unit[m, 0], unit[m, 1] = ux, uy
            blob_of[m] = b
            m += 1
        start += n
    # Samples along each ray: red (and green beyond the rim) bilinear from the frame, the lit
    # envelope bilinear from the grid, the mat nearest; their ratio s = red / envelope.
    s = np.empty((total, n_samples), np.float32)
    on = np.empty((total, n_samples), np.bool_)
    out = np.zeros((total, n_samples), np.bool_)  # beyond the resting outline (grown only)
    inv_d = f32(1.0 / d)
    fabric = np.empty(n_samples, np.bool_)
    code = np.empty(n_samples, np.uint8)
    reds = np.empty(n_samples, np.float32)
    greens = np.empty(n_samples, np.float32)
    for r in range(total):
        for j in range(n_samples):
            mx = pts[r, 0] + unit[r, 0] * offsets[j]
            my = pts[r, 1] + unit[r, 1] * offsets[j]
            # The frame, bilinear, its edge pixel repeated beyond it.
            fx, fy = _floor(mx), _floor(my)
            wx, wy = mx - f32(fx), my - f32(fy)
            x0, y0 = int(fx), int(fy)
            xa, xb = min(max(x0, 0), w - 1), min(max(x0 + 1, 0), w - 1)
            ya, yb = min(max(y0, 0), h - 1), min(max(y0 + 1, 0), h - 1)
            red = _bilinear_u8(frame, 2, xa, xb, ya, yb, wx, wy)
            rx, ry = mx - origin[0], my - origin[1]
            # The envelope: float32 bilinear with fused multiply-adds.
            gx, gy = rx * inv_d, ry * inv_d
            fx, fy = _floor(gx), _floor(gy)
            ex, ey = gx - f32(fx), gy - f32(fy)
            x0, y0 = int(fx), int(fy)
            ea, eb = min(max(x0, 0), ew - 1), min(max(x0 + 1, 0), ew - 1)
            ec, ed = min(max(y0, 0), eh - 1), min(max(y0 + 1, 0), eh - 1)
            e0 = _fma(ex, env[ec, eb] - env[ec, ea], env[ec, ea])
            e1 = _fma(ex, env[ed, eb] - env[ed, ea], env[ed, ea])
            s[r, j] = red / _fma(ey, e1 - e0, e0)
            # The mat, nearest, 0 beyond the box.
            nx, ny = int(np.rint(rx)), int(np.rint(ry))
            c = mat[ny, nx] if 0 <= nx < mw and 0 <= ny < mh else np.uint8(0)
            if grown:
                code[j] = c
                reds[j] = red
                greens[j] = _bilinear_u8(frame, 1, xa, xb, ya, yb, wx, wy)
            else:
                on[r, j] = c != 0
        if grown:
            # Beyond the resting outline: on the mat where the fabric is.
            _fabric_ray(reds, greens, fabric)
            for j in range(n_samples):
                out[r, j] = code[j] == 1
                on[r, j] = code[j] == 255 or (out[r, j] and fabric[j])
    # The lit mat beyond the edge: samples on the mat and out of any shadow; its level per blob
    # (row sums left to right, then numpy's reduceat: the first row plus the pairwise sum of the
    # rest, all float32).
    row = np.empty(total, np.float32)
    n_lit = np.zeros(nb, np.int64)
    for r in range(total):
        acc = f32(0.0)
        for j in range(edge, n_samples):
            if on[r, j] and s[r, j] >= ratio:
                n_lit[blob_of[r]] += 1
                acc += s[r, j]
        row[r] = acc
    lits = np.empty(nb, np.float64)
    levels = np.empty(nb, np.float32)
    core32 = np.empty(nb, np.float32)
    a = 0
    for b in range(nb):
        k = sizes[b]
        total_lit = row[a] + _pairwise(row, a + 1, k - 1) if k > 1 else row[a]
        lits[b] = np.float64(total_lit) / max(n_lit[b], 1)
        levels[b] = f32(0.5 * (cores[b] + lits[b]))
        core32[b] = f32(cores[b])
        a += k
    # Each ray's crossing: where the ratio first rises through the blob's level (halfway between
    # its core and the lit mat) within the first ``edge`` samples, starting below it, with both
    # samples on the mat; linear between the two.
    outline = np.empty((total, 2), np.float32)
    ok = np.zeros(total, np.bool_)
    for r in range(total):
        level = levels[blob_of[r]]
        jj = 0
        while jj < edge and s[r, jj] < level:
            jj += 1
        below0 = s[r, 0] < level
        if jj == edge:
            jj = 0  # (all below: no crossing)
        found = below0 and jj > 0 and on[r, jj - 1] and on[r, jj]
        t = f32(0.0)
        if found:
            s0, s1 = s[r, jj - 1], s[r, jj]
            t = offsets[jj - 1] + _clip01((level - s0) / max(s1 - s0, f32(1e-9)))
        if grown:
            # Beyond the resting outline, a ray that leaves the fabric while still in the shadow
            # meets the deflected mat's silhouette (the fabric beyond a deep sole rises steeper
            # than the ray and is hidden behind it): the edge is there, halfway between the last
            # fabric and the first other sample. Unless the ray rose on the fabric before leaving
            # it by more than half the way from the core to the level: lit fabric beyond the
            # sole, a strip too narrow to reach the level through the blur; the edge is then the
            # rise to it (halfway between the core and the strip's peak).
            kk = 0
            while kk < edge and on[r, kk]:
                kk += 1
            if kk < edge and kk > 0 and below0 and s[r, kk - 1] < level and (kk < jj or jj == 0) \
                    and out[r, kk]:
                core = core32[blob_of[r]]
                t = offsets[kk - 1] + f32(0.5)
                peak = s[r, 0]
                for i in range(1, kk):
                    peak = max(peak, s[r, i])
                if peak - core > f32(0.5) * (level - core):
                    half = f32(0.5) * (core + peak)
                    i = 1
                    while i < kk and not s[r, i] >= half:
                        i += 1
                    if i < kk:
                        sa, sb = s[r, i - 1], s[r, i]
                        t = offsets[i - 1] + _clip01((half - sa) / max(sb - sa, f32(1e-9)))
                found = True
        ok[r] = found
        outline[r, 0] = pts[r, 0] + unit[r, 0] * t
        outline[r, 1] = pts[r, 1] + unit[r, 1] * t
    return outline, ok, sizes, n_lit, lits


@compiled(nogil=True, error_model="numpy", inline="always")
def _flood(reached, bit, passable, also, stack, top, h, w):
    # Everything 8-connected to the points on ``stack[:top]`` through ``passable | also``: ``bit``.
    while top > 0:
        top -= 1
        y, x = divmod(stack[top], w)
        for yy in range(max(y - 1, 0), min(y + 2, h)):
            for xx in range(max(x - 1, 0), min(x + 2, w)):
                if (passable[yy, xx] or also[yy, xx]) and not reached[yy, xx] & bit:
                    reached[yy, xx] |= bit
                    stack[top] = yy * w + xx
                    top += 1


_FOLLOW_FABRIC = ("boolean(uint8[:, :, :], int64, int64, int64, uint8[:, :], uint8[:, :], uint8[:, :],"
                  " uint8[:, :], int64[:], uint8[:, :], int64[:], int64[:], uint8[:, :], uint8[:, :])")


@compiled(_FOLLOW_FABRIC, nogil=True, error_model="numpy")
def follow_fabric(frame, x0, y0, d, small, thr, cand, beyond, band, rest, kernel_dy, kernel_dx,
                  small_mask, outside):
    """The shadow finder's grown mat (``ShadowFinder._follow_fabric``): on the subsampled grid
    (``small`` the red channel, ``thr`` the contact level, ``cand`` the candidates, ``beyond``
    the band beyond the resting outline: 1 the rim's margin, 2 farther, ``band`` its points
    (flat indices); ``rest`` the resting mat), the fabric beyond the rim that is lit and joined
    to the resting mat (a lit point of the far band, fabric of the margin within the dilation
    ``kernel_dy/dx`` offsets of one), and the dark fabric joined to a candidate. Where any:
    ``small_mask`` becomes the resting mat and them (255), ``outside`` its complement, and True.

    Compiled for the same reason as :func:`trace_rays`: ~20 numpy/OpenCV calls on a grid of a
    few thousand points (two labellings, a dilation), ~200 us a call. The same sets as labelling ``dark | cand`` and ``lit | rest`` (8-connected) and keeping the
    components that hold a candidate, a resting point: a flood from those, without labels."""
    h, w = small.shape
    fabric = np.zeros((h, w), np.bool_)
    dark = np.zeros((h, w), np.bool_)
    lit = np.zeros((h, w), np.bool_)
    lit_out = np.zeros((h, w), np.bool_)
    reached = np.zeros((h, w), np.uint8)
    stack = np.empty(h * w, np.int64)
    ratio = np.float32(FABRIC_RED_OVER_GREEN)
    n_lit_out = 0
    n_dark = 0
    for i in band:  # fabric counts only beyond the resting outline
        y, x = divmod(i, w)
        s = small[y, x]
        fabric[y, x] = f = s > np.float32(frame[y0 + y * d, x0 + x * d, 1]) * ratio
        if not f:
            continue
        b = beyond[y, x]
        below = s < thr[y, x]
        if b == 2 and not below:
            lit[y, x] = lit_out[y, x] = True
            n_lit_out += 1
        # The rim margin's own pixels (mat mixed with the dark hem) are red and darker all along
        # the rim, down to about half the contact level: a shadow there only if darker still
        # (a sole lets through 0.1-0.2 of the light), else the margin, joined to a sole at the
        # rim, grew a spur along the rim into the blob.
        if (b == 2 and below) or (b == 1 and s < thr[y, x] // 2):
            dark[y, x] = True
            n_dark += 1
    if n_dark:
        # Dark fabric joined to a candidate: flooded from the candidates through dark | cand.
        top = 0
        for y in range(h):
            for x in range(w):
                if cand[y, x]:
                    reached[y, x] = 1
                    stack[top] = y * w + x
                    top += 1
        _flood(reached, 1, dark, cand, stack, top, h, w)
    if n_lit_out:
        # Margin fabric near lit fabric of the far band (a dilation: out of the grid counts for
        # nothing), then lit points whose component in lit alone touches the resting mat (the
        # same as the component of lit | rest holding a resting point).
        for i in band:
            y, x = divmod(i, w)
            if lit_out[y, x]:
                for k in range(kernel_dy.size):
                    yy, xx = y - kernel_dy[k], x - kernel_dx[k]
                    if 0 <= yy < h and 0 <= xx < w and beyond[yy, xx] == 1 and fabric[yy, xx]:
                        lit[yy, xx] = True
        top = 0
        for i in band:
            y, x = divmod(i, w)
            if not lit[y, x]:
                continue
            touches = False
            for yy in range(max(y - 1, 0), min(y + 2, h)):
                for xx in range(max(x - 1, 0), min(x + 2, w)):
                    touches = touches or rest[yy, xx] > 0
            if touches:
                reached[y, x] |= 2
                stack[top] = i
                top += 1
        _flood(reached, 2, lit, lit, stack, top, h, w)
    grown = False
    for i in band:
        y, x = divmod(i, w)
        if (dark[y, x] and reached[y, x] & 1) or (lit[y, x] and reached[y, x] & 2):
            grown = True
            break
    if grown:
        for y in range(h):
            for x in range(w):
                small_mask[y, x] = rest[y, x]
        for i in band:
            y, x = divmod(i, w)
            if (dark[y, x] and reached[y, x] & 1) or (lit[y, x] and reached[y, x] & 2):
                small_mask[y, x] = 255
        for y in range(h):
            for x in range(w):
                outside[y, x] = 255 - small_mask[y, x]
    return grown
