"""Fused numba kernels of the built-in costs: terms, window or segment sums and the score in one
pass per disparity, so that no term plane is written to memory.

Each kernel takes the features of both views, the disparities and what
:class:`fusionstereo.matching.support.Aggregator` describes (mode, labels, arms, radius), and
writes similarities in [0, 1] (NaN where less than ``min_overlap`` of a region lands inside
the right image) into ``out``: D x H x W in pixel mode, D x 1 x S in segment mode. Disparities
run in parallel. The costs' ``terms``/``finish`` methods stay as the reference that the tests
hold these kernels to.

Terms of the left view alone (L and L^2 of the correlations) and the count of pixels summed
do not depend on the disparity, except where the right image's edge cuts a region: their sums
are computed once (``fixed``), and per disparity only in the band of columns the edge cuts
(in pixel mode) or by taking off the cut pixels (in segment mode).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from fusionstereo import Scores
from fusionstereo.matching.support import (PIXELS, SEGMENTS, Aggregator, hcount_cols, hsum_cols,
                                           scatter_row, segment_sums, vsum_cols, window_sums)

FAST = {"contract"}     # fused multiply-add; no assumption about NaN or reassociation
# A window's grey-level variance per pixel at or below this is flat: float32 sums of 9 equal
# 8-bit values leave about 1e-7 of rounding, one grey level of difference gives 1.4e-5.
FLAT = 1e-6


# -- the scores of one row or of the segments ----------------------------------------------
@njit(cache=True, nogil=True, fastmath=FAST)
def moment_scores_row(sums, totals, min_overlap, zero_mean, out):
    """NCC (``zero_mean`` False) or ZNCC as (1 + z) / 2 from the sums of R, R^2, L R, L,
    L^2 and the count (sums: 6 x M), into out (M). Branch-free, so that it vectorises."""
    M = out.shape[0]
    for m in range(M):
        count = sums[5, m]
        n = max(count, 1.0)
        s1, s3, s4, s0, s2 = sums[0, m], sums[1, m], sums[2, m], sums[3, m], sums[4, m]
        if zero_mean:
            vl = s2 - s0 * s0 / n
            vr = s3 - s1 * s1 / n
            cov = s4 - s0 * s1 / n
            z = cov / np.sqrt(max(vl * vr, 1e-300))
            flat = (n < 2.0) | (vl <= FLAT * n) | (vr <= FLAT * n)
            v = 0.5 if flat else 0.5 * (1.0 + min(1.0, max(-1.0, z)))
        else:
            den = np.sqrt(s2 * s3)
            v = min(1.0, max(0.0, s4 / max(den, 1e-300))) if den > 1e-12 * n else 0.0
        out[m] = v if count >= min_overlap * totals[m] - 1e-9 else np.nan


@njit(cache=True, nogil=True, inline="always")
def exp_neg(t):
    """exp(-t) for t >= 0, to 1e-13 relative (0 beyond t = 64): a degree-9 series of
    exp(-t / 64) raised to the 64th power, in float64. libm's exp does not vectorise; this does."""
    u = min(t, 64.0) * (1.0 / 64.0)
    y = 1.0 - u * (1.0 - u * (1 / 2 - u * (1 / 6 - u * (1 / 24 - u * (1 / 120 - u * (
        1 / 720 - u * (1 / 5040 - u * (1 / 40320 - u * (1 / 362880)))))))))
    for _ in range(6):
        y = y * y
    return y if t < 64.0 else 0.0


@njit(cache=True, nogil=True, fastmath=FAST)
def mean_scores_row(sums, totals, min_overlap, kind, scale, out):
    """From the sum of one dissimilarity term and the count (sums: 2 x M): ``kind`` 0 gives
    exp(-mean / scale), 1 gives 1 - mean / scale (a fraction of bits or ranks)."""
    M = out.shape[0]
    inv = 1.0 / scale
    for m in range(M):
        n = float(sums[1, m])
        mean = float(sums[0, m]) / max(n, 1.0)
        v = exp_neg(mean * inv) if kind == 0 else 1.0 - mean * inv
        v = min(1.0, max(0.0, v))
        out[m] = v if n >= min_overlap * totals[m] - 1e-9 else np.nan


# -- the terms of one row ---------------------------------------------------------------------
# Rows are handled through views indexed from 0 (see matching.support): they vectorise.
@njit(cache=True, nogil=True, inline="always")
def moment_terms_row(fl, fr, y, d, x0, x1, trow):
    """R, R^2, L R of left x against right x - d (grey levels, H x W), float64."""
    a, b = fl[y, x0:x1], fr[y, x0 - d:x1 - d]
    t0, t1, t2 = trow[0, x0:x1], trow[1, x0:x1], trow[2, x0:x1]
    for x in range(x1 - x0):
        u, v = float(a[x]), float(b[x])
        t0[x] = v
        t1[x] = v * v
        t2[x] = u * v


ABS, SQUARE, BT = 0, 1, 2


@njit(cache=True, nogil=True, inline="always")
def difference_terms_row(op, fl, fr, y, d, x0, x1, factor, trow):
    """The mean over channels of |L - R| (ABS) or (L - R)^2 (SQUARE) times ``factor``, or the
    Birchfield-Tomasi dissimilarity (BT: features 3C x H x W, the C channels' I, then their
    I_min, then their I_max along the row); features C x H x W."""
    t = trow[0, x0:x1]
    t[:] = 0.0
    if op == BT:
        C = fl.shape[0] // 3
        a, b = x0 - d, x1 - d
        for c in range(C):
            il, lo_l, hi_l = fl[c, y, x0:x1], fl[C + c, y, x0:x1], fl[2 * C + c, y, x0:x1]
            ir, lo_r, hi_r = fr[c, y, a:b], fr[C + c, y, a:b], fr[2 * C + c, y, a:b]
            for x in range(x1 - x0):
                dlr = max(np.float32(0.0), il[x] - hi_r[x], lo_r[x] - il[x])
                drl = max(np.float32(0.0), ir[x] - hi_l[x], lo_l[x] - ir[x])
                t[x] += min(dlr, drl)
        w = np.float32(1.0 / C)
    else:
        C = fl.shape[0]
        for c in range(C):
            a, b = fl[c, y, x0:x1], fr[c, y, x0 - d:x1 - d]
            if op == ABS:
                for x in range(x1 - x0):
                    t[x] += abs(a[x] - b[x])
            else:
                for x in range(x1 - x0):
                    t[x] += (a[x] - b[x]) * (a[x] - b[x])
        w = np.float32(factor / C)
    for x in range(x1 - x0):
        t[x] *= w


@njit(cache=True, nogil=True, inline="always")
def popcount64(v):
    v = v - ((v >> np.uint64(1)) & np.uint64(0x5555555555555555))
    v = (v & np.uint64(0x3333333333333333)) + ((v >> np.uint64(2)) & np.uint64(0x3333333333333333))
    v = (v + (v >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (v * np.uint64(0x0101010101010101)) >> np.uint64(56)


@njit(cache=True, nogil=True, inline="always")
def hamming_terms_row(cl, cr, y, d, x0, x1, trow):
    """Hamming distance of census codes (H x W uint64)."""
    a, b, t = cl[y, x0:x1], cr[y, x0 - d:x1 - d], trow[0, x0:x1]
    for x in range(x1 - x0):
        t[x] = np.float32(popcount64(a[x] ^ b[x]))


# -- the sweep over rows, shared by every kernel --------------------------------------------
@njit(cache=True, nogil=True, inline="always")
def _finish(sums, totals, min_overlap, kind, zero_mean, scale, out):
    if kind == 2:
        moment_scores_row(sums, totals, min_overlap, zero_mean, out)
    else:
        mean_scores_row(sums, totals, min_overlap, kind, scale, out)


@njit(cache=True, nogil=True, inline="always")
def _bands(x0, x1, r, W):
    """The columns whose windows the right image's edge cuts at this disparity."""
    a = (0, min(W, x0 + r)) if x0 > 0 else (0, 0)
    b = (max(0, x1 - r), W) if x1 < W else (W, W)
    return a, b


@njit(cache=True, nogil=True, inline="always")
def _accumulate(trow, K, fixed, mode, labels, arms, r, y, x0, x1, ring, acc):
    """Add row y's terms: to the segments' sums, or to the window sums' ring of rows (the
    fixed terms and the count only in the band columns)."""
    if mode == SEGMENTS:
        scatter_row(trow, K, labels[y], x0, x1, acc)
        return
    W = trow.shape[1]
    slot = ring[y % ring.shape[0]]
    left, right = arms[0, y], arms[1, y]
    for k in range(K):
        hsum_cols(trow[k], left, right, r, x0, x1, 0, W, slot[k])
    F = fixed.shape[0]
    for c0, c1 in _bands(x0, x1, r, W):
        if c1 > c0:
            for f in range(F):
                hsum_cols(fixed[f, y], left, right, r, x0, x1, c0, c1, slot[K + f])
            hcount_cols(left, right, r, x0, x1, c0, c1, slot[K + F])


@njit(cache=True, nogil=True, inline="always")
def _emit(K, fixed_sums, arms, r, H, yo, x0, x1, ring, sums, min_overlap, kind, zero_mean,
          scale, out_row):
    """Window sums of output row yo from the ring (the fixed ones from ``fixed_sums`` but in
    the band columns), then its scores."""
    W = sums.shape[1]
    up, down = arms[2, yo], arms[3, yo]
    for k in range(K):
        vsum_cols(ring, yo, up, down, r, H, k, 0, W, sums[k])
    F1 = fixed_sums.shape[0]
    for f in range(F1):
        sums[K + f] = fixed_sums[f, yo]
    for c0, c1 in _bands(x0, x1, r, W):
        if c1 > c0:
            for f in range(F1):
                vsum_cols(ring, yo, up, down, r, H, K + f, c0, c1, sums[K + f])
    _finish(sums, fixed_sums[F1 - 1, yo], min_overlap, kind, zero_mean, scale, out_row)


@njit(cache=True, nogil=True, inline="always")
def _segment_fixed(fixed, fixed_seg, labels, x0, x1, acc, K):
    """The segments' fixed sums over the columns [x0, x1): the totals less the cut pixels."""
    H, W = labels.shape
    F = fixed.shape[0]
    for s in range(acc.shape[0]):
        for f in range(F + 1):
            acc[s, K + f] = fixed_seg[f, s]
    for y in range(H):
        for a, b in ((0, x0), (x1, W)):
            for x in range(a, b):
                s = labels[y, x]
                for f in range(F):
                    acc[s, K + f] -= fixed[f, y, x]
                acc[s, K + F] -= 1.0


@njit(cache=True, nogil=True, parallel=True, fastmath=FAST)
def moment_scores(fl, fr, ds, mode, labels, n, arms, r, fixed, fixed_pix, fixed_seg,
                  min_overlap, zero_mean, out):
    """NCC or ZNCC of grey features (H x W float32); ``fixed`` holds L and L^2. Sums are
    float64: a variance is a difference of two sums, and float32 would leave it a few
    percent off in smooth windows."""
    H, W = fl.shape
    K, T = 3, 6
    for i in prange(ds.size):
        d = ds[i]
        x0, x1 = max(0, d), min(W, W + d)
        trow = np.zeros((K, W), np.float64)
        ring = np.zeros((2 * r + 1 if mode != SEGMENTS else 1, T, W), np.float64)
        sums = np.empty((T, W), np.float64)
        acc = np.zeros((n if mode == SEGMENTS else 1, T), np.float64)
        if mode == SEGMENTS:
            _segment_fixed(fixed, fixed_seg, labels, x0, x1, acc, K)
        for y in range(H + (0 if mode == SEGMENTS else r)):
            if y < H:
                moment_terms_row(fl, fr, y, d, x0, x1, trow)
                _accumulate(trow, K, fixed, mode, labels, arms, r, y, x0, x1, ring, acc)
            if mode != SEGMENTS and y >= r:
                _emit(K, fixed_pix, arms, r, H, y - r, x0, x1, ring, sums, min_overlap, 2,
                      zero_mean, 1.0, out[i, y - r])
        if mode == SEGMENTS:
            _finish(acc.T, fixed_seg[T - K - 1], min_overlap, 2, zero_mean, 1.0, out[i, 0])


@njit(cache=True, nogil=True, parallel=True, fastmath=FAST)
def difference_scores(fl, fr, ds, mode, labels, n, arms, r, fixed, fixed_pix, fixed_seg,
                      min_overlap, op, factor, kind, scale, out):
    """SAD (ABS), SSD (SQUARE) or Birchfield-Tomasi (BT) of features C x H x W, scored by
    ``kind`` (0: exp(-mean / scale), 1: 1 - mean / scale); ``factor`` multiplies the
    per-pixel term (2 for the gradient SAD, whose planes are x and y derivatives)."""
    _, H, W = fl.shape
    for i in prange(ds.size):
        d = ds[i]
        x0, x1 = max(0, d), min(W, W + d)
        trow = np.zeros((1, W), np.float32)
        ring = np.zeros((2 * r + 1 if mode != SEGMENTS else 1, 2, W), np.float32)
        sums = np.empty((2, W), np.float32)
        acc = np.zeros((n if mode == SEGMENTS else 1, 2), np.float64)
        if mode == SEGMENTS:
            _segment_fixed(fixed, fixed_seg, labels, x0, x1, acc, 1)
        for y in range(H + (0 if mode == SEGMENTS else r)):
            if y < H:
                difference_terms_row(op, fl, fr, y, d, x0, x1, factor, trow)
                _accumulate(trow, 1, fixed, mode, labels, arms, r, y, x0, x1, ring, acc)
            if mode != SEGMENTS and y >= r:
                _emit(1, fixed_pix, arms, r, H, y - r, x0, x1, ring, sums, min_overlap, kind,
                      False, scale, out[i, y - r])
        if mode == SEGMENTS:
            _finish(acc.T, fixed_seg[0], min_overlap, kind, False, scale, out[i, 0])


@njit(cache=True, nogil=True, parallel=True, fastmath=FAST)
def hamming_scores(cl, cr, ds, mode, labels, n, arms, r, fixed, fixed_pix, fixed_seg,
                   min_overlap, bits, out):
    """Census codes (H x W uint64) -> 1 - mean Hamming distance / bits."""
    H, W = cl.shape
    for i in prange(ds.size):
        d = ds[i]
        x0, x1 = max(0, d), min(W, W + d)
        trow = np.zeros((1, W), np.float32)
        ring = np.zeros((2 * r + 1 if mode != SEGMENTS else 1, 2, W), np.float32)
        sums = np.empty((2, W), np.float32)
        acc = np.zeros((n if mode == SEGMENTS else 1, 2), np.float64)
        if mode == SEGMENTS:
            _segment_fixed(fixed, fixed_seg, labels, x0, x1, acc, 1)
        for y in range(H + (0 if mode == SEGMENTS else r)):
            if y < H:
                hamming_terms_row(cl, cr, y, d, x0, x1, trow)
                _accumulate(trow, 1, fixed, mode, labels, arms, r, y, x0, x1, ring, acc)
            if mode != SEGMENTS and y >= r:
                _emit(1, fixed_pix, arms, r, H, y - r, x0, x1, ring, sums, min_overlap, 1,
                      False, bits, out[i, y - r])
        if mode == SEGMENTS:
            _finish(acc.T, fixed_seg[0], min_overlap, 1, False, bits, out[i, 0])


@njit(cache=True, nogil=True, parallel=True)
def _touch(flat):
    """Write every page of a new volume from all threads at once: first-touch page faults
    inside the kernels cost more than this (about 30 ms for 95 MB)."""
    for i in prange(flat.size):
        flat[i] = 0.0


def score(kernel, fl, fr, disparities, support, shape, *extra, fixed=None):
    """Run a fused kernel over ``support`` -> Scores (D x regions). ``fixed``: F x H x W
    terms of the left view alone, summed once."""
    agg = Aggregator(support, shape)
    ds = np.arange(disparities[0], disparities[1] + 1, dtype=np.int64)
    out = agg.volume(len(ds))
    _touch(out.reshape(-1))
    H, W = shape
    fixed = np.zeros((0, H, W), np.float32) if fixed is None else np.ascontiguousarray(fixed, np.float32)
    pixels = agg.mode_code == PIXELS
    if pixels:
        fixed_pix = window_sums(fixed, agg.arms, agg.radius, 0, W)
        fixed_seg = np.zeros((fixed.shape[0] + 1, 1))
    else:
        fixed_pix = np.zeros((fixed.shape[0] + 1, 1, 1))
        fixed_seg = segment_sums(fixed, agg.labels, agg.n, 0, W)
    kernel(fl, fr, ds, agg.mode_code, agg.labels, agg.n, agg.arms, agg.radius, fixed, fixed_pix,
           fixed_seg, float(support.min_overlap), *extra, out if pixels else out[:, None, :])
    return Scores(out, ds, agg.mode)
