"""Semi-global matching in one downward sweep over 8-bit costs, with saturating 16-bit sums.

The paths are those a sweep from the top row down can follow, as OpenCV's StereoSGBM (mode
SGBM) takes them: along the row both ways, and from the row above (straight, and with 5
paths the two diagonals). A row's sums are complete once its row paths are done, so its
winners are read at once and no volume of sums is held: the costs are read once.

Path costs are int16, below 255 + P2; the padding either side of the disparities holds
32767 - P1, so adding P1 cannot overflow (P2 <= MAX_P2). Their sum is uint16 and saturates
at 65535 (possible only with P2 above 12,800): a saturated sum never wraps round to look
small. Two threads: ``strips`` bands of rows, each swept by a thread, its downward paths
started ``overlap`` rows above it; the cut depends on ``strips`` alone, never on the thread
count, so the disparities are the same on one thread or two.
"""
from __future__ import annotations

import numpy as np
from fusionstereo.matching.jit import njit, prange

from .paths import SAT, SATURATE, SET, path_start, path_step, path_step3

MAX_P2 = 15300             # 255 + 2 P2 must stay below 2^15 (path costs plus a penalty)
GROUP = 4                  # rows whose paths along the row run side by side


@njit(cache=True, nogil=True)
def _down_edge(C, y, x, D, prev, cur, lp, lc, p1, p2, srow, g):
    """The three downward paths into a row's end x: the diagonal one from outside starts.
    Not inlined (two pixels a row): its three loops over the disparities compile once."""
    W = C.shape[1]
    lc[1, x] = path_step(C, y, x, D, prev, 1, x, cur, 1, x, p1, p2, lp[1, x], srow, g, SET)
    if x == 0:
        lc[0, x] = path_start(C, y, x, D, cur, 0, x, srow, g, SATURATE)
    else:
        lc[0, x] = path_step(C, y, x, D, prev, 0, x - 1, cur, 0, x, p1, p2, lp[0, x - 1], srow,
                             g, SATURATE)
    if x == W - 1:
        lc[2, x] = path_start(C, y, x, D, cur, 2, x, srow, g, SATURATE)
    else:
        lc[2, x] = path_step(C, y, x, D, prev, 2, x + 1, cur, 2, x, p1, p2, lp[2, x + 1], srow,
                             g, SATURATE)


@njit(cache=True, nogil=True)
def _down_first(C, y, D, cur, lc, diagonal, srow, g):
    """A band's first row: every downward path starts there."""
    W = C.shape[1]
    for x in range(W):
        lc[1, x] = path_start(C, y, x, D, cur, 1, x, srow, g, SET)
        if diagonal:
            lc[0, x] = path_start(C, y, x, D, cur, 0, x, srow, g, SATURATE)
            lc[2, x] = path_start(C, y, x, D, cur, 2, x, srow, g, SATURATE)


@njit(cache=True, nogil=True, inline="always")
def _down_row(C, y, D, first, prev, cur, lp, lc, diagonal, p1, p2, srow, g):
    """The downward paths into row y (from the row above: k = 1 straight, with ``diagonal``
    k = 0 from the upper left and k = 2 from the upper right), their sum into srow[g]."""
    W = C.shape[1]
    if first:
        _down_first(C, y, D, cur, lc, diagonal, srow, g)
    elif diagonal and W > 2:
        _down_edge(C, y, 0, D, prev, cur, lp, lc, p1, p2, srow, g)
        for x in range(1, W - 1):
            lc[0, x], lc[1, x], lc[2, x] = path_step3(C, y, x, D, prev, cur, 0, p1, p2,
                                                      lp[0, x - 1], lp[1, x], lp[2, x + 1],
                                                      srow, g, SET)
        _down_edge(C, y, W - 1, D, prev, cur, lp, lc, p1, p2, srow, g)
    elif diagonal:              # a row of one or two pixels: each is an end
        for x in range(W):
            _down_edge(C, y, x, D, prev, cur, lp, lc, p1, p2, srow, g)
    else:
        for x in range(W):
            lc[1, x] = path_step(C, y, x, D, prev, 1, x, cur, 1, x, p1, p2, lp[1, x], srow, g, SET)


@njit(cache=True, nogil=True, inline="always")
def _row_paths(C, y0, n, D, ha, hb, low, p1, p2, srow):
    """The paths along rows y0 .. y0 + n - 1 both ways, all 2 n side by side: a path along a
    row is a chain of dependent steps, and independent chains overlap in the processor.
    Row g's left-to-right path is entry 2 g of ha / hb, its right-to-left one 2 g + 1 (ha
    holds the last path costs at even steps, hb at odd ones: never swapped, as a swap is an
    alias and costs numba its no-alias loops). Added into srow[g], saturating."""
    W = C.shape[1]
    for g in range(n):
        low[2 * g] = path_start(C, y0 + g, 0, D, ha, 2 * g, 0, srow, g, SATURATE)
        low[2 * g + 1] = path_start(C, y0 + g, W - 1, D, ha, 2 * g + 1, 0, srow, g, SATURATE)
    for x in range(1, W):
        xr = W - 1 - x
        if x % 2 == 1:
            for g in range(n):
                low[2 * g] = path_step(C, y0 + g, x, D, ha, 2 * g, 0, hb, 2 * g, 0, p1, p2,
                                   low[2 * g], srow, g, SATURATE)
                low[2 * g + 1] = path_step(C, y0 + g, xr, D, ha, 2 * g + 1, 0, hb, 2 * g + 1, 0,
                                       p1, p2, low[2 * g + 1], srow, g, SATURATE)
        else:
            for g in range(n):
                low[2 * g] = path_step(C, y0 + g, x, D, hb, 2 * g, 0, ha, 2 * g, 0, p1, p2,
                                   low[2 * g], srow, g, SATURATE)
                low[2 * g + 1] = path_step(C, y0 + g, xr, D, hb, 2 * g + 1, 0, ha, 2 * g + 1, 0,
                                       p1, p2, low[2 * g + 1], srow, g, SATURATE)


@njit(cache=True, nogil=True, inline="always")
def _least(srow, g, x, D):
    """(least of the uint16 sums srow[g, x, :D], the first index at it) by one minimum of the
    sums packed above their index (it vectorises; a minimum and then a scan would not)."""
    key = np.uint32(0xFFFFFFFF)
    for i in range(D):
        key = np.uint32(min(key, np.uint32(np.uint32(srow[g, x, i]) * np.uint32(65536)
                                       + np.uint32(i))))
    return np.int64(key >> np.uint32(16)), np.int64(key & np.uint32(0xFFFF))


@njit(cache=True, nogil=True)
def _right_keys(srow, g, x, lo, n, rkey, j0):
    """rkey[j0 + k] = min(rkey[j0 + k], sum << 16 | d) for d = lo + k, k < n, the sums
    srow[g, x, d]. Not inlined, and indexed by unsigned integers (no wraparound test), so
    that LLVM vectorises it: inlined into the loop over x, it ran at scalar speed."""
    for k in range(n):
        d = np.uint64(lo) + np.uint64(k)
        key = np.uint32(np.uint32(srow[g, x, d]) * np.uint32(65536) + np.uint32(d))
        i = np.uint64(j0) + np.uint64(k)
        rkey[i] = min(rkey[i], key)


@njit(cache=True, nogil=True, inline="always")
def _winners(srow, g, y, D, dmin, defined, ratio, kept, rkey, left, right):
    """Row y's left disparities (argmin of the sums srow[g]; ties the smaller; NaN where
    nothing is defined or the uniqueness ``ratio`` fails) and its right ones, the argmin
    over d of the sum at left pixel xr + dmin + d (Hirschmueller's section 3.4), read from
    the same sums. rkey is indexed by W - 1 - xr: a pixel's keys then run forwards."""
    W = srow.shape[1]
    for j in range(W):
        rkey[j] = np.uint32(0xFFFFFFFF)
    for x in range(W):
        if not defined[y, x]:
            continue
        best, arg = _least(srow, g, x, D)
        ok = True
        if ratio > 0:
            # the sums copied with the winner and its neighbours masked, then one minimum
            for d in range(D):
                kept[d + 1] = srow[g, x, d]
            kept[arg] = kept[arg + 1] = kept[arg + 2] = np.uint16(SAT)
            second = np.uint16(SAT)
            for d in range(D):
                second = min(second, kept[d + 1])
            ok = np.float64(best) * (1.0 + ratio) < np.float64(second)
        if ok:
            left[y, x] = np.float32(dmin + arg)
        # right pixel xr = x - dmin - d inside the row: d in [lo, hi)
        lo = max(0, x - dmin - W + 1)
        hi = min(D, x - dmin + 1)
        if hi > lo:
            _right_keys(srow, g, x, lo, hi - lo, rkey, W - 1 - x + dmin + lo)
    for xr in range(W):
        k = rkey[W - 1 - xr]
        if k != np.uint32(0xFFFFFFFF):
            right[y, xr] = np.float32(dmin + np.int64(k & np.uint32(0xFFFF)))


@njit(cache=True, nogil=True)
def _band(C, D, dmin, defined, p1, p2, diagonal, ratio, y0, y1, ys, S, left, right):
    """Rows y0 .. y1 - 1 of the sweep: their downward paths started at row ys (the rows
    above y0 count only for those), their row paths, each row's winners into left and
    right as its sums are complete (and into S when it has a row per row of C)."""
    W = C.shape[1]
    keep = S.shape[0] == C.shape[0]
    pad = np.int16(32767 - p1)
    va = np.full((3, W, D + 2), pad, np.int16)
    vb = np.full((3, W, D + 2), pad, np.int16)
    la = np.empty((3, W), np.int16)
    lb = np.empty((3, W), np.int16)
    ha = np.full((2 * GROUP, 1, D + 2), pad, np.int16)
    hb = np.full((2 * GROUP, 1, D + 2), pad, np.int16)
    low = np.empty(2 * GROUP, np.int16)
    srow = np.empty((GROUP, W, D), np.uint16)
    kept = np.empty(D + 2, np.uint16)
    rkey = np.empty(W, np.uint32)
    # the rows above the band first (only their downward paths count: into srow[0], which
    # the band's first group overwrites), then the band's rows GROUP at a time; one call
    # of _down_row a turn of the buffers
    gy = y0
    y = ys
    while gy < y1:
        n = min(GROUP, y1 - gy) if y >= y0 else 0
        for g in range(max(n, 1)):
            i = y - ys
            if i % 2 == 0:
                _down_row(C, y, D, i == 0, vb, va, lb, la, diagonal, p1, p2, srow, g)
            else:
                _down_row(C, y, D, i == 0, va, vb, la, lb, diagonal, p1, p2, srow, g)
            y += 1
        if n == 0:
            continue
        _row_paths(C, gy, n, D, ha, hb, low, p1, p2, srow)
        for g in range(n):
            if keep:
                S[gy + g] = srow[g]
            _winners(srow, g, gy + g, D, dmin, defined, ratio, kept, rkey, left, right)
        gy += n


@njit(cache=True, nogil=True, parallel=True, compile_seconds=30)
def sweep(C, D, dmin, defined, p1, p2, diagonal, ratio, strips, overlap, S):
    """Left and right disparities (H x W float32, NaN unknown) from costs C (H x W x D' uint8,
    its first D entries read, entry d = disparity dmin + d) by one downward sweep of the 3
    or (``diagonal``) 5 paths with penalties p1 <= p2 (int16, p2 <= MAX_P2).

    ``S``: H x W x D uint16 to receive every row's sums (a test's reference), or 0 x 0 x 0.
    The parallel loop's body is one call of ``_band``, whose rows call ``_down_row`` at one
    place a turn of the buffers, and a row's ends and a band's first row are functions of
    their own: the first compile takes about 30 s on a 2-core host, where the band inlined
    whole into the loop, with four copies of the downward paths, took about 220 s; the
    disparities and the time of a sweep are the same."""
    H, W = C.shape[:2]
    left = np.full((H, W), np.nan, np.float32)
    right = np.full((H, W), np.nan, np.float32)
    for b in prange(strips):
        y0 = b * H // strips
        y1 = (b + 1) * H // strips
        _band(C, D, dmin, defined, p1, p2, diagonal, ratio, y0, y1, max(0, y0 - overlap), S,
              left, right)
    return left, right
