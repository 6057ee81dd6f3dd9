"""numba kernels: exact defuzzification of piecewise-linear aggregates, and lookup tables.

The exact path: with piecewise-linear output terms, min or product implication and max or
sum aggregation, the aggregated output set is piecewise linear. Its breakpoints are the
terms' vertices, the points where a term crosses its own clipping level, and (for max) the
points where two implied sets cross; the kernel finds them all, so centroid, bisector and
the maximum-based defuzzifiers are computed in closed form on the exact polygon.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

CENTROID, BISECTOR, MOM, SOM, LOM = 0, 1, 2, 3, 4
DEFUZZ_CODES = {"centroid": CENTROID, "bisector": BISECTOR, "mom": MOM, "som": SOM, "lom": LOM}
IMP_MIN, IMP_PROD = 0, 1
AGG_MAX, AGG_SUM = 0, 1


@njit(cache=True, inline="always")
def _poly(xs, ys, n, x):
    if x <= xs[0]:
        return ys[0]
    for j in range(1, n):
        if x <= xs[j]:
            h = xs[j] - xs[j - 1]
            if h <= 0.0:
                return ys[j]
            return ys[j - 1] + (ys[j] - ys[j - 1]) * (x - xs[j - 1]) / h
    return ys[n - 1]


@njit(cache=True, inline="always")
def _implied(xs, ys, n, level, imp, x):
    m = _poly(xs, ys, n, x)
    if imp == IMP_MIN:
        return min(m, level)
    return m * level


@njit(cache=True)
def _aggregate_at(pxs, pys, pn, levels, imp, agg, x):
    """Aggregated value at x and the index of the largest implied set."""
    K = levels.shape[0]
    best = 0.0
    arg = -1
    total = 0.0
    for k in range(K):
        if levels[k] <= 0.0:
            continue
        v = _implied(pxs[k], pys[k], pn[k], levels[k], imp, x)
        total += v
        if v > best or arg < 0:
            best = v
            arg = k
    if agg == AGG_SUM:
        return total, arg
    return best, arg


@njit(cache=True)
def defuzz_exact(pxs, pys, pn, levels, imp, agg, method, lo, hi, no_fire):
    """Defuzzified value of one sample; ``levels`` (K,) are the implied sets' strengths."""
    K = levels.shape[0]
    cap = 4 + K * 12
    cand = np.empty(cap)
    m = 0
    cand[m] = lo
    cand[m + 1] = hi
    m = 2
    for k in range(K):
        if levels[k] <= 0.0:
            continue
        n = pn[k]
        for j in range(n):
            cand[m] = pxs[k, j]
            m += 1
        if imp == IMP_MIN:
            lev = levels[k]
            for j in range(1, n):
                y0, y1 = pys[k, j - 1], pys[k, j]
                if (y0 - lev) * (y1 - lev) < 0.0:
                    cand[m] = pxs[k, j - 1] + (lev - y0) / (y1 - y0) * (pxs[k, j] - pxs[k, j - 1])
                    m += 1
    pts = np.sort(cand[:m])
    # pieces of the aggregate: (x0, f0, x1, f1)
    maxp = 4 * m + 4 * K * m + 8
    px0 = np.empty(maxp)
    pf0 = np.empty(maxp)
    px1 = np.empty(maxp)
    pf1 = np.empty(maxp)
    npieces = 0
    stack_a = np.empty(4 * K + 8)
    stack_b = np.empty(4 * K + 8)
    for i in range(m - 1):
        a0, b0 = pts[i], pts[i + 1]
        a0 = max(a0, lo)
        b0 = min(b0, hi)
        if b0 - a0 <= 1e-15:
            continue
        top = 0
        stack_a[0], stack_b[0] = a0, b0
        top = 1
        while top > 0:
            top -= 1
            a, b = stack_a[top], stack_b[top]
            fa, ka = _aggregate_at(pxs, pys, pn, levels, imp, agg, a)
            fb, kb = _aggregate_at(pxs, pys, pn, levels, imp, agg, b)
            split = False
            # split where the largest implied set changes, unless the interval is already
            # negligible (rounding would make it split forever)
            if (agg == AGG_MAX and ka != kb and ka >= 0 and kb >= 0
                    and b - a > 1e-12 * (hi - lo) and top < stack_a.shape[0] - 2):
                gka = _implied(pxs[ka], pys[ka], pn[ka], levels[ka], imp, a)
                gkb = _implied(pxs[ka], pys[ka], pn[ka], levels[ka], imp, b)
                gja = _implied(pxs[kb], pys[kb], pn[kb], levels[kb], imp, a)
                gjb = _implied(pxs[kb], pys[kb], pn[kb], levels[kb], imp, b)
                den = (gkb - gka) - (gjb - gja)
                if den != 0.0:
                    s = (gja - gka) / den
                    xm = a + s * (b - a)
                    if s > 1e-12 and s < 1.0 - 1e-12 and a < xm < b:
                        # right half first so pieces come out in order
                        stack_a[top], stack_b[top] = xm, b
                        stack_a[top + 1], stack_b[top + 1] = a, xm
                        top += 2
                        split = True
            if not split:
                if npieces >= maxp:
                    break
                px0[npieces], pf0[npieces], px1[npieces], pf1[npieces] = a, fa, b, fb
                npieces += 1
    area = 0.0
    moment = 0.0
    fmax = 0.0
    for p in range(npieces):
        h = px1[p] - px0[p]
        area += 0.5 * (pf0[p] + pf1[p]) * h
        moment += h / 6.0 * (px0[p] * (2 * pf0[p] + pf1[p]) + px1[p] * (pf0[p] + 2 * pf1[p]))
        fmax = max(fmax, pf0[p], pf1[p])
    if area <= 1e-300 or fmax <= 0.0:
        return no_fire
    if method == CENTROID:
        return moment / area
    if method == BISECTOR:
        half = 0.5 * area
        acc = 0.0
        for p in range(npieces):
            h = px1[p] - px0[p]
            pa = 0.5 * (pf0[p] + pf1[p]) * h
            if acc + pa >= half and pa > 0:
                rem = half - acc
                slope = (pf1[p] - pf0[p]) / h
                # f0 t + slope t^2 / 2 = rem, as 2 rem / (f0 + sqrt(f0^2 + 2 slope rem)): the
                # textbook (-f0 + sqrt(...)) / slope cancels to 0 on a nearly flat piece
                disc = pf0[p] * pf0[p] + 2 * slope * rem
                den = pf0[p] + np.sqrt(max(disc, 0.0))
                t = 2 * rem / den if den > 0 else h
                return px0[p] + min(max(t, 0.0), h)
            acc += pa
        return px1[npieces - 1]
    tol = 1e-12 * max(1.0, fmax)
    first = np.inf
    last = -np.inf
    plateau = 0.0
    weighted = 0.0
    npoints = 0
    psum = 0.0
    for p in range(npieces):
        at0 = pf0[p] >= fmax - tol
        at1 = pf1[p] >= fmax - tol
        if at0:
            first = min(first, px0[p])
            last = max(last, px0[p])
            npoints += 1
            psum += px0[p]
        if at1:
            first = min(first, px1[p])
            last = max(last, px1[p])
            npoints += 1
            psum += px1[p]
        if at0 and at1:
            h = px1[p] - px0[p]
            plateau += h
            weighted += h * 0.5 * (px0[p] + px1[p])
    if method == SOM:
        return first
    if method == LOM:
        return last
    if plateau > 0.0:
        return weighted / plateau
    return psum / npoints


@njit(cache=True, parallel=True)
def defuzz_exact_batch(pxs, pys, pn, levels, imp, agg, method, lo, hi, no_fire):
    """levels (N, K) -> (N,) outputs; a sample with a NaN level gives NaN."""
    N = levels.shape[0]
    out = np.empty(N)
    for i in prange(N):
        bad = False
        for k in range(levels.shape[1]):
            if np.isnan(levels[i, k]):
                bad = True
        if bad:
            out[i] = np.nan
        else:
            out[i] = defuzz_exact(pxs, pys, pn, levels[i], imp, agg, method, lo, hi, no_fire)
    return out


@njit(cache=True, parallel=True)
def lut2(table, lo0, step0, lo1, step1, x0, x1, out):
    """Bilinear interpolation in table (n0 x n1); inputs clipped to the grid; NaN -> NaN."""
    n0, n1 = table.shape
    N = x0.shape[0]
    for i in prange(N):
        a, b = x0[i], x1[i]
        if np.isnan(a) or np.isnan(b):
            out[i] = np.nan
            continue
        u = (a - lo0) / step0
        v = (b - lo1) / step1
        u = min(max(u, 0.0), n0 - 1.0)
        v = min(max(v, 0.0), n1 - 1.0)
        i0 = min(int(u), n0 - 2)
        j0 = min(int(v), n1 - 2)
        fu = u - i0
        fv = v - j0
        out[i] = ((1 - fu) * ((1 - fv) * table[i0, j0] + fv * table[i0, j0 + 1])
                  + fu * ((1 - fv) * table[i0 + 1, j0] + fv * table[i0 + 1, j0 + 1]))


@njit(cache=True, parallel=True)
def lut3(table, lo, step, x, out):
    """Trilinear interpolation; x is (N, 3)."""
    N = x.shape[0]
    for i in prange(N):
        idx = np.empty(3, np.int64)
        fr = np.empty(3)
        nan = False
        for d in range(3):
            v = x[i, d]
            if np.isnan(v):
                nan = True
                break
            n = table.shape[d]
            u = min(max((v - lo[d]) / step[d], 0.0), n - 1.0)
            idx[d] = min(int(u), n - 2)
            fr[d] = u - idx[d]
        if nan:
            out[i] = np.nan
            continue
        acc = 0.0
        for c in range(8):
            w = 1.0
            a = idx[0] + (c & 1)
            b = idx[1] + ((c >> 1) & 1)
            e = idx[2] + ((c >> 2) & 1)
            w *= fr[0] if (c & 1) else 1 - fr[0]
            w *= fr[1] if ((c >> 1) & 1) else 1 - fr[1]
            w *= fr[2] if ((c >> 2) & 1) else 1 - fr[2]
            acc += w * table[a, b, e]
        out[i] = acc


@njit(cache=True, nogil=True, inline="always")
def _cell(v, lo, step, n):
    """(node index, fraction) of v on a grid of n nodes, clipped to it."""
    u = min(max((v - lo) / step, np.float32(0.0)), np.float32(n - 1))
    i = min(int(u), n - 2)
    return i, u - i


@njit(cache=True, parallel=True)
def lut2_volume(table, lo0, step0, lo1, step1, a, b, out):
    """Bilinear lookup for every (disparity, region): a, b are D x N or 1 x N (the same value
    at every disparity, as a confidence is), out D x N float32; NaN in either gives NaN.
    float32 arithmetic: the table's own error is far above float32's."""
    n0, n1 = table.shape
    t = table.astype(np.float32)
    lo0, step0 = np.float32(lo0), np.float32(step0)
    lo1, step1 = np.float32(lo1), np.float32(step1)
    D, N = out.shape
    for d in prange(D):
        # an input of one plane is the same at every disparity (prange's index is unsigned:
        # mixed with a signed int, numba would make the index a float)
        p = np.int64(d)
        ra = a[p if a.shape[0] > 1 else np.int64(0)]
        rb = b[p if b.shape[0] > 1 else np.int64(0)]
        ro = out[p]
        for k in range(N):
            x, y = ra[k], rb[k]
            if np.isnan(x) or np.isnan(y):
                ro[k] = np.nan
                continue
            i, fu = _cell(x, lo0, step0, n0)
            j, fv = _cell(y, lo1, step1, n1)
            ro[k] = ((1 - fu) * ((1 - fv) * t[i, j] + fv * t[i, j + 1])
                     + fu * ((1 - fv) * t[i + 1, j] + fv * t[i + 1, j + 1]))


@njit(cache=True, parallel=True)
def lut3_volume(table, lo, step, a, b, c, out):
    """Trilinear lookup for every (disparity, region), inputs D x N or 1 x N, as lut2_volume."""
    n0, n1, n2 = table.shape
    t = table.astype(np.float32)
    l0, l1, l2 = np.float32(lo[0]), np.float32(lo[1]), np.float32(lo[2])
    s0, s1, s2 = np.float32(step[0]), np.float32(step[1]), np.float32(step[2])
    D, N = out.shape
    for d in prange(D):
        p = np.int64(d)
        ra = a[p if a.shape[0] > 1 else np.int64(0)]
        rb = b[p if b.shape[0] > 1 else np.int64(0)]
        rc = c[p if c.shape[0] > 1 else np.int64(0)]
        ro = out[p]
        for k in range(N):
            x, y, z = ra[k], rb[k], rc[k]
            if np.isnan(x) or np.isnan(y) or np.isnan(z):
                ro[k] = np.nan
                continue
            i, fu = _cell(x, l0, s0, n0)
            j, fv = _cell(y, l1, s1, n1)
            m, fw = _cell(z, l2, s2, n2)
            lo_ = ((1 - fu) * ((1 - fv) * t[i, j, m] + fv * t[i, j + 1, m])
                   + fu * ((1 - fv) * t[i + 1, j, m] + fv * t[i + 1, j + 1, m]))
            hi_ = ((1 - fu) * ((1 - fv) * t[i, j, m + 1] + fv * t[i, j + 1, m + 1])
                   + fu * ((1 - fv) * t[i + 1, j, m + 1] + fv * t[i + 1, j + 1, m + 1]))
            ro[k] = (1 - fw) * lo_ + fw * hi_


# fast-math without nnan/ninf: the NaN tests must stay, the rest may be reordered and vectorised
GRID_MATH = {"reassoc", "nsz", "arcp", "contract", "afn"}


@njit(cache=True, nogil=True, inline="always", fastmath=GRID_MATH)
def _node(v, lo, rstep, top):
    """Nearest node index of v (NaN taken as lo) on a grid of top + 1 nodes, clipped to it."""
    v = lo if np.isnan(v) else v
    u = min(max((v - lo) * rstep, np.float32(0.0)), np.float32(top))
    return np.int32(u + np.float32(0.5))


@njit(cache=True, parallel=True, fastmath=GRID_MATH)
def grid_volume(codes, lo, rstep, cell, frac, a, b, base, scale, out):
    """Grid-table lookup for every (disparity, region): the nearest node along the two score
    axes (a, b: D x N float32; lo, rstep = 1 / step: float32 per score axis), linear along
    the table's first axis between a region's cell and the next (cell, frac: N each; NaN
    fraction gives NaN); a table of one layer has no such axis. The table holds uint8 codes,
    the output being base + scale x code. out D x N float32, NaN where a or b is.
    Branch-free in the inner loop, at a few reads per point."""
    t0, t1 = codes.shape[1] - 1, codes.shape[2] - 1
    layered = codes.shape[0] > 1
    D, N = out.shape
    nan = np.float32(np.nan)
    for d in prange(D):
        p = np.int64(d)
        ra, rb, ro = a[p], b[p], out[p]
        for k in range(N):
            x, y = ra[k], rb[k]
            i, j = _node(x, lo[0], rstep[0], t0), _node(y, lo[1], rstep[1], t1)
            m = cell[k]
            v = np.float32(codes[m, i, j])
            if layered:
                v += frac[k] * (np.float32(codes[m + 1, i, j]) - v)
            ro[k] = nan if np.isnan(x) | np.isnan(y) else base + scale * v



@njit(cache=True, nogil=True, inline="always", fastmath=GRID_MATH)
def _term(c, x, lo, hi):
    return c * min(max(x, lo), hi)


@njit(cache=True, parallel=True, fastmath=GRID_MATH)
def affine_volume(const, coef, lo, hi, a, b, c, out):
    """out[d, k] = const[k] + sum_i coef[i, k] x clip(x_i[d, k], lo[i], hi[i]) over the first
    K = coef.shape[0] (1 to 3) of the planes a, b, c: a rule base affine in its score inputs
    once the per-region inputs are fixed (first-order Sugeno rules whose antecedents read
    confidences alone). const, coef: N and K x N float32 (NaN const gives NaN); planes D x N
    float32 (unused ones may be any of the others); out D x N float32, NaN where a plane is.
    One pass over each row, a vector loop without gathers, near a weighted sum's speed (pixel
    blocks outermost, tried so as to keep the coefficients in cache, broke the prefetcher's
    streams and took twice as long)."""
    D, N = out.shape
    K = coef.shape[0]
    nan = np.float32(np.nan)
    c0 = coef[0]
    c1 = coef[min(1, K - 1)]
    c2 = coef[min(2, K - 1)]
    l0, l1, l2 = lo[0], lo[min(1, K - 1)], lo[min(2, K - 1)]
    h0, h1, h2 = hi[0], hi[min(1, K - 1)], hi[min(2, K - 1)]
    for d in prange(D):
        ra, rb, rc, ro = a[d], b[d], c[d], out[d]
        if K == 1:
            for k in range(N):
                x = ra[k]
                v = const[k] + _term(c0[k], x, l0, h0)
                ro[k] = nan if np.isnan(x) else v
        elif K == 2:
            for k in range(N):
                x, y = ra[k], rb[k]
                v = const[k] + _term(c0[k], x, l0, h0) + _term(c1[k], y, l1, h1)
                ro[k] = nan if np.isnan(x) | np.isnan(y) else v
        else:
            for k in range(N):
                x, y, z = ra[k], rb[k], rc[k]
                v = (const[k] + _term(c0[k], x, l0, h0) + _term(c1[k], y, l1, h1)
                     + _term(c2[k], z, l2, h2))
                ro[k] = nan if np.isnan(x) | np.isnan(y) | np.isnan(z) else v


@njit(cache=True, parallel=True)
def along_nodes(table, lo, rstep, x, out):
    """Rows of ``table`` (R x M, float64, on M uniform nodes from lo, 1 / step = rstep)
    interpolated linearly at each x (N; clipped to the nodes; NaN gives NaN): out R x N
    float32."""
    R, M = table.shape
    top = np.float64(M - 1)
    for k in prange(x.size):
        v = x[k]
        if np.isnan(v):
            for r in range(R):
                out[r, k] = np.nan
            continue
        u = min(max((v - lo) * rstep, 0.0), top)
        i = min(np.int64(u), M - 2)
        f = u - i
        for r in range(R):
            out[r, k] = table[r, i] + f * (table[r, i + 1] - table[r, i])


# pixels per chunk of separable_volume: its accumulators (2 x 1024 float32) stay in L1
SEPARABLE_CHUNK = 1024


@njit(cache=True, parallel=True, fastmath=GRID_MATH)
def separable_volume(lo, hi, knots, num, den, wtsum, no_fire, floor, a, b, c, out):
    """A rule base whose rules each read one score input through a piecewise-linear term
    (zero-order Sugeno): out = sum_i N_i(x_i) / sum_i D_i(x_i) (``wtsum``: the numerator
    alone), N_i and D_i continuous piecewise-linear functions of input i, each as
    alpha + beta x + sum_k gamma_k |x - knot_k| over x clipped to [lo_i, hi_i]. num, den:
    K x (2 + M) (alpha, beta, gammas; unused knots' gammas 0), knots K x M; planes a, b, c
    D x N float32, the first K used; out D x N float32, ``no_fire`` where the denominator
    is at most ``floor`` (0 in exact arithmetic: no rule fires), NaN where a used plane is.
    Knots outermost within a chunk of pixels, so that each pass is a vector loop without
    gathers; a NaN input is carried as a NaN to add, 0 for any other value. Tables and sums
    float64."""
    D, N = out.shape
    K, M = knots.shape
    nan = np.nan
    for d in prange(D):
        # float64 sums: near a root of the denominator its ratio magnifies their rounding
        sn = np.empty(SEPARABLE_CHUNK)
        sd = np.empty(SEPARABLE_CHUNK)
        nanf = np.empty(SEPARABLE_CHUNK)
        xs = np.empty(SEPARABLE_CHUNK)
        ro = out[d]
        planes = (a[d], b[d], c[d])
        for s in range(0, N, SEPARABLE_CHUNK):
            n = min(SEPARABLE_CHUNK, N - s)
            for i in range(K):
                row = planes[i]
                l, h = lo[i], hi[i]
                n0, n1, d0, d1 = num[i, 0], num[i, 1], den[i, 0], den[i, 1]
                first = i == 0
                for k in range(n):
                    x = row[s + k]
                    q = l if np.isnan(x) else min(max(np.float64(x), l), h)
                    xs[k] = q
                    sn[k] = (0.0 if first else sn[k]) + n0 + n1 * q
                    sd[k] = (0.0 if first else sd[k]) + d0 + d1 * q
                    nanf[k] = nan if np.isnan(x) else (0.0 if first else nanf[k])
                for j in range(M):
                    kn, gn, gd = knots[i, j], num[i, 2 + j], den[i, 2 + j]
                    for k in range(n):
                        t = abs(xs[k] - kn)
                        sn[k] += gn * t
                        sd[k] += gd * t
            for k in range(n):
                v = sn[k] if wtsum else (sn[k] / sd[k] if sd[k] > floor else no_fire)
                ro[s + k] = v + nanf[k]


@njit(cache=True, parallel=True, fastmath=GRID_MATH)
def separable2_volume(lo, hi, knots, num, inv_den, a, b, out):
    """separable_volume's common case in one pass: two score inputs, at most four knots each
    (knots 2 x 4, num 2 x 6; padding gammas 0) and a constant denominator (the terms of each
    input a partition of unity, as evenly spaced triangles are), given as its inverse. A
    weighted sum's loop with eight absolute values more per voxel; NaN where a or b is."""
    D, N = out.shape
    l0, h0, l1, h1 = lo[0], hi[0], lo[1], hi[1]
    c0 = (num[0, 0] + num[1, 0]) * inv_den
    p0, p1 = num[0, 1] * inv_den, num[1, 1] * inv_den
    a0, a1, a2, a3 = knots[0, 0], knots[0, 1], knots[0, 2], knots[0, 3]
    b0, b1, b2, b3 = knots[1, 0], knots[1, 1], knots[1, 2], knots[1, 3]
    g0, g1, g2, g3 = num[0, 2] * inv_den, num[0, 3] * inv_den, num[0, 4] * inv_den, num[0, 5] * inv_den
    e0, e1, e2, e3 = num[1, 2] * inv_den, num[1, 3] * inv_den, num[1, 4] * inv_den, num[1, 5] * inv_den
    # disparities, or pieces of a plane when there are few of them (a strip is rated plane
    # by plane), are the parallel tasks
    pieces = 1 if D >= 8 else 16
    for t in prange(D * pieces):
        d = np.int64(t) // pieces
        k0 = (np.int64(t) % pieces) * N // pieces
        k1 = (np.int64(t) % pieces + 1) * N // pieces
        ra, rb, ro = a[d, k0:k1], b[d, k0:k1], out[d, k0:k1]
        for k in range(ro.size):
            x0, y0 = ra[k], rb[k]
            x = min(max(x0, l0), h0)
            y = min(max(y0, l1), h1)
            v = (c0 + p0 * x + p1 * y
                 + g0 * abs(x - a0) + g1 * abs(x - a1) + g2 * abs(x - a2) + g3 * abs(x - a3)
                 + e0 * abs(y - b0) + e1 * abs(y - b1) + e2 * abs(y - b2) + e3 * abs(y - b3))
            ro[k] = np.float32(np.nan) if np.isnan(x0) | np.isnan(y0) else v
