"""Fused numba kernels of the built-in costs: terms, window or segment sums and the score in one
pass per disparity, so that no term plane is written to memory.

Each kernel takes the features of both views, the disparities and what
:class:`fusionstereo.matching.support.Aggregator` describes, and writes similarities in
[0, 1] (NaN where less than ``min_overlap`` of a region lands inside the right image) into
``out``: D x H x W in pixel mode, D x 1 x S in segment mode, disparities in parallel. The
costs' ``terms``/``finish`` methods are the reference the tests hold these kernels to.

Sums of the left view's terms alone and the pixel counts are computed once (``fixed``), and
per disparity only where the right image's edge cuts a region.

Helpers called once per row or per region are plain njit functions (LLVM inlines them
anyway; numba's own inlining only lengthens the compile); scalar helpers inside loops that
vectorise (``exp_neg``, ``_bands``) are ``inline="always"``.
"""
from __future__ import annotations

import numpy as np

from fusionstereo import Scores
from fusionstereo.matching.jit import njit, prange
from fusionstereo.matching.support import (
    PIXELS,
    SEGMENTS,
    Aggregator,
    hcount_cols,
    hsum_cols,
    row_masks,
    scatter_row,
    segment_sums,
    vsum_cols,
    window_sums,
)

from .window3 import (
    FAST,
    fraction_score,
    hamming_rows,
    hamming_terms_row,
    moment_rows,
    moment_score,
)


# -- the scores of one row or of the segments ----------------------------------------------
@njit(cache=True, nogil=True, fastmath=FAST)
def moment_scores_row(var, fix, totals, c0, c1, min_overlap, zero_mean, out):
    """NCC (``zero_mean`` False) or ZNCC as (1 + z) / 2 from the sums of R, R^2, L R (var:
    3 x M) and of L, L^2 and the count (fix: 3 x M), into out (M), columns [c0, c1).

    Whole rows come in and are cut here into 1-D views: numba types a 2-D column slice as of
    any layout, and LLVM does not vectorise strided loops."""
    M = c1 - c0
    r1, r2, lr = var[0, c0:c1], var[1, c0:c1], var[2, c0:c1]
    l1, l2, cnt, tot, res = fix[0, c0:c1], fix[1, c0:c1], fix[2, c0:c1], totals[c0:c1], out[c0:c1]
    for m in range(M):
        res[m] = moment_score(r1[m], r2[m], lr[m], l1[m], l2[m], cnt[m], tot[m], min_overlap,
                              zero_mean)


@njit(cache=True, nogil=True, inline="always")
def exp_neg(t):
    """exp(-t) for t >= 0 in float32, to 7e-6 relative (0 beyond t = 64): a degree-6 series of
    exp(-t / 64) raised to the 64th power. libm's exp does not vectorise; this does."""
    u = min(t, np.float32(64.0)) * np.float32(1.0 / 64.0)
    y = np.float32(1.0) - u * (np.float32(1.0) - u * (np.float32(1 / 2) - u * (np.float32(1 / 6) - u * (
        np.float32(1 / 24) - u * (np.float32(1 / 120) - u * np.float32(1 / 720))))))
    y = y * y        # six squarings, written out: a loop here would stop the vectorising
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    return y if t < np.float32(64.0) else np.float32(0.0)


@njit(cache=True, nogil=True, fastmath=FAST)
def mean_scores_row(var, fix, totals, c0, c1, min_overlap, kind, scale, out):
    """From the sum of one term (var: 1 x M) and the count (fix: 1 x M), columns [c0, c1):
    ``kind`` 0 gives exp(-mean / scale) (a dissimilarity), 1 gives 1 - mean / scale (a
    fraction of bits or ranks), 3 the mean itself (a similarity). float32 throughout: it
    vectorises twice as wide; 1-D views and one loop per kind, as in moment_scores_row."""
    M = c1 - c0
    inv = np.float32(1.0 / scale)
    one, zero = np.float32(1.0), np.float32(0.0)
    share, eps, nan = np.float32(min_overlap), np.float32(1e-6), np.float32(np.nan)
    t, cnt, tot, out = var[0, c0:c1], fix[0, c0:c1], totals[c0:c1], out[c0:c1]
    if kind == 0:
        for m in range(M):
            n = np.float32(cnt[m])
            v = min(one, exp_neg(np.float32(t[m]) / max(n, one) * inv))
            out[m] = v if n >= share * np.float32(tot[m]) - eps else nan
    elif kind == 1:
        for m in range(M):
            out[m] = fraction_score(np.float32(t[m]), np.float32(cnt[m]), np.float32(tot[m]),
                                    inv, share)
    else:
        for m in range(M):
            n = np.float32(cnt[m])
            v = min(one, max(zero, np.float32(t[m]) / max(n, one)))
            out[m] = v if n >= share * np.float32(tot[m]) - eps else nan


# -- the terms of one row ---------------------------------------------------------------------
# Rows are handled through views indexed from 0 (see matching.support): they vectorise.
@njit(cache=True, nogil=True)
def moment_terms_row(fl, fr, y, d, x0, x1, trow):
    """R, R^2, L R of left x against right x - d (grey levels, H x W), float64."""
    a, b = fl[y, x0:x1], fr[y, x0 - d:x1 - d]
    t0, t1, t2 = trow[0, x0:x1], trow[1, x0:x1], trow[2, x0:x1]
    for x in range(x1 - x0):
        # np.float64, not float(): numba's float() keeps a float32 a float32, and R^2 in
        # float32 loses the variance of nearly flat windows (1e-4 off in z)
        u, v = np.float64(a[x]), np.float64(b[x])
        t0[x] = v
        t1[x] = v * v
        t2[x] = u * v


ABS, SQUARE, BT = 0, 1, 2


@njit(cache=True, nogil=True)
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
        w = np.float32(factor / C)
        for c in range(C):
            a, b = fl[c, y, x0:x1], fr[c, y, x0 - d:x1 - d]
            if op == ABS:
                for x in range(x1 - x0):
                    t[x] += abs(a[x] - b[x]) * w
            else:
                for x in range(x1 - x0):
                    t[x] += (a[x] - b[x]) * (a[x] - b[x]) * w
        return
    for x in range(x1 - x0):
        t[x] *= w


# -- the sweep over rows, shared by every kernel --------------------------------------------
@njit(cache=True, nogil=True)
def _finish(var, fix, totals, c0, c1, min_overlap, kind, zero_mean, scale, out):
    if kind == 2:
        moment_scores_row(var, fix, totals, c0, c1, min_overlap, zero_mean, out)
    else:
        mean_scores_row(var, fix, totals, c0, c1, min_overlap, kind, scale, out)


@njit(cache=True, nogil=True, inline="always")
def _bands(x0, x1, r, W):
    """The columns whose windows the right image's edge cuts at this disparity."""
    a1 = min(W, x0 + r) if x0 > 0 else 0
    b0 = max(0, x1 - r) if x1 < W else W
    return 0, a1, b0, W


@njit(cache=True, nogil=True)
def accumulate(trow, K, fixed, mode, labels, arms, r, y, x0, x1, ring, acc, masks):
    """Add row y's terms: to the segments' sums, or to the window sums' ring of rows (the
    fixed terms and the count only in the band columns)."""
    if mode == SEGMENTS:
        scatter_row(trow, K, labels[y], x0, x1, acc)
        return
    W = trow.shape[1]
    slot = ring[y % ring.shape[0]]
    row_masks(arms[0, y], arms[1, y], r, masks)
    for k in range(K):
        hsum_cols(trow[k], masks, r, x0, x1, 0, W, slot[k])
    F = fixed.shape[0]
    a0, a1, b0, b1 = _bands(x0, x1, r, W)
    for c0, c1 in ((a0, a1), (b0, b1)):
        if c1 > c0:
            for f in range(F):
                hsum_cols(fixed[f, y], masks, r, x0, x1, c0, c1, slot[K + f])
            hcount_cols(masks, r, x0, x1, c0, c1, slot[K + F])


@njit(cache=True, nogil=True)
def emit(K, fixed_sums, arms, r, H, yo, x0, x1, ring, sums, band, min_overlap, kind,
          zero_mean, scale, out_row, masks):
    """Window sums of output row yo from the ring, then its scores: the fixed sums straight
    from ``fixed_sums``, but in the band columns, where they are summed from the ring."""
    W = sums.shape[1]
    row_masks(arms[2, yo], arms[3, yo], r, masks)
    for k in range(K):
        vsum_cols(ring, yo, masks, r, H, k, 0, W, sums[k])
    fix = fixed_sums[yo]
    totals = fix[fix.shape[0] - 1]
    a0, a1, b0, b1 = _bands(x0, x1, r, W)
    _finish(sums, fix, totals, a1, b0, min_overlap, kind, zero_mean, scale, out_row)
    for c0, c1 in ((a0, a1), (b0, b1)):
        if c1 > c0:
            for f in range(band.shape[0]):
                vsum_cols(ring, yo, masks, r, H, K + f, c0, c1, band[f])
            _finish(sums, band, totals, c0, c1, min_overlap, kind, zero_mean, scale, out_row)


@njit(cache=True, nogil=True)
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
        sums = np.empty((K, W), np.float64)
        band = np.empty((T - K, W), np.float64)
        hmask = np.empty((2 * r + 1, W), np.float64)
        vmask = np.empty((2 * r + 1, W), np.float64)
        acc = np.zeros((n if mode == SEGMENTS else 1, T), np.float64)
        if mode == SEGMENTS:
            _segment_fixed(fixed, fixed_seg, labels, x0, x1, acc, K)
        for y in range(H + (0 if mode == SEGMENTS else r)):
            if y < H:
                moment_terms_row(fl, fr, y, d, x0, x1, trow)
                accumulate(trow, K, fixed, mode, labels, arms, r, y, x0, x1, ring, acc, hmask)
            if mode != SEGMENTS and y >= r:
                emit(K, fixed_pix, arms, r, H, y - r, x0, x1, ring, sums, band, min_overlap, 2,
                      zero_mean, 1.0, out[i, y - r], vmask)
        if mode == SEGMENTS:
            a = np.ascontiguousarray(acc.T)
            _finish(a[:K], a[K:], fixed_seg[T - K - 1], 0, n, min_overlap, 2,
                    zero_mean, 1.0, out[i, 0])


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
        sums = np.empty((1, W), np.float32)
        band = np.empty((1, W), np.float32)
        hmask = np.empty((2 * r + 1, W), np.float32)
        vmask = np.empty((2 * r + 1, W), np.float32)
        acc = np.zeros((n if mode == SEGMENTS else 1, 2), np.float64)
        if mode == SEGMENTS:
            _segment_fixed(fixed, fixed_seg, labels, x0, x1, acc, 1)
        for y in range(H + (0 if mode == SEGMENTS else r)):
            if y < H:
                difference_terms_row(op, fl, fr, y, d, x0, x1, factor, trow)
                accumulate(trow, 1, fixed, mode, labels, arms, r, y, x0, x1, ring, acc, hmask)
            if mode != SEGMENTS and y >= r:
                emit(1, fixed_pix, arms, r, H, y - r, x0, x1, ring, sums, band, min_overlap,
                      kind, False, scale, out[i, y - r], vmask)
        if mode == SEGMENTS:
            a = np.ascontiguousarray(acc.T)
            _finish(a[:1], a[1:], fixed_seg[0], 0, n, min_overlap, kind, False,
                    scale, out[i, 0])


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
        sums = np.empty((1, W), np.float32)
        band = np.empty((1, W), np.float32)
        hmask = np.empty((2 * r + 1, W), np.float32)
        vmask = np.empty((2 * r + 1, W), np.float32)
        acc = np.zeros((n if mode == SEGMENTS else 1, 2), np.float64)
        if mode == SEGMENTS:
            _segment_fixed(fixed, fixed_seg, labels, x0, x1, acc, 1)
        for y in range(H + (0 if mode == SEGMENTS else r)):
            if y < H:
                hamming_terms_row(cl, cr, y, d, x0, x1, trow)
                accumulate(trow, 1, fixed, mode, labels, arms, r, y, x0, x1, ring, acc, hmask)
            if mode != SEGMENTS and y >= r:
                emit(1, fixed_pix, arms, r, H, y - r, x0, x1, ring, sums, band, min_overlap, 1,
                      False, bits, out[i, y - r], vmask)
        if mode == SEGMENTS:
            a = np.ascontiguousarray(acc.T)
            _finish(a[:1], a[1:], fixed_seg[0], 0, n, min_overlap, 1, False, bits,
                    out[i, 0])


# -- the default's support (pixel mode, radius 1): window3's one pass per row ----------------
# Kernels of their own, not a branch of the general ones: a kernel's cached code holds all
# it calls, and a match on this support then loads a quarter of the general kernel's code.
@njit(cache=True, nogil=True, parallel=True, fastmath=FAST)
def moment_scores3(fl, fr, ds, arms, fixed_pix, min_overlap, zero_mean, out):
    """moment_scores on one-pixel-radius windows (pixel mode)."""
    W = fl.shape[1]
    for i in prange(ds.size):
        moment_rows(fl, fr, ds[i], arms, fixed_pix, min_overlap, zero_mean,
                    np.zeros((3, 3, W), np.float64), out[i])


@njit(cache=True, nogil=True, parallel=True, fastmath=FAST)
def hamming_scores3(cl, cr, ds, arms, fixed_pix, min_overlap, bits, out):
    """hamming_scores on one-pixel-radius windows (pixel mode)."""
    for i in prange(ds.size):
        hamming_rows(cl, cr, ds[i], arms, fixed_pix, min_overlap, bits, out[i])


def volumes(shape, n_disparities, support) -> list:
    """The pooled volumes ``score`` asks for (``volumes`` of a cost scored by these kernels,
    which a match reserves ahead: matching.pipeline): the D x H x W float32 scores in pixel
    mode."""
    return [((n_disparities, *shape), np.float32)] if support.mode == "pixels" else []


def score(kernel, fl, fr, disparities, support, shape, *extra, fixed=None, rows=None):
    """Run a fused kernel over ``support`` -> Scores (D x regions). ``fixed``: F x H x W
    terms of the left view alone, summed once; ``rows``: the kernel's one-pass form on
    one-pixel-radius windows in pixel mode (``moment_scores3``, ``hamming_scores3``),
    used there."""
    agg = Aggregator(support, shape)
    ds = np.arange(disparities[0], disparities[1] + 1, dtype=np.int64)
    out = agg.volume(len(ds))
    H, W = shape
    if fixed is None:       # float64, as the moments' terms: one signature of window_sums
        fixed = np.zeros((0, H, W), np.float64)
    else:   # float64 kept: the moments' L^2 needs it
        fixed = np.ascontiguousarray(fixed, np.float64 if fixed.dtype == np.float64 else np.float32)
    pixels = agg.mode_code == PIXELS
    if pixels:
        # row-major (H x (F + 1) x W): a row's fixed sums are then one contiguous block
        fixed_pix = np.ascontiguousarray(window_sums(fixed, agg.arms, agg.radius, 0, W)
                                         .transpose(1, 0, 2))
        fixed_seg = np.zeros((fixed.shape[0] + 1, 1))
    else:
        fixed_pix = np.zeros((1, fixed.shape[0] + 1, 1))
        fixed_seg = segment_sums(fixed, agg.labels, agg.n, 0, W)
    if rows is not None and pixels and agg.radius == 1:
        rows(fl, fr, ds, agg.arms, fixed_pix, float(support.min_overlap), *extra, out)
    else:
        kernel(fl, fr, ds, agg.mode_code, agg.labels, agg.n, agg.arms, agg.radius, fixed,
               fixed_pix, fixed_seg, float(support.min_overlap), *extra,
               out if pixels else out[:, None, :])
    return Scores(out, ds, agg.mode)
