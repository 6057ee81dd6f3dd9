"""The steps of semi-global matching's path recurrence (Hirschmueller, PAMI 2008), shared by the
kernels of ``sgm`` (sgm.py) and ``sgm-sweep`` (sweep_kernels.py).

Path costs are int16 in buffers padded either side of the disparities (entry d + 1; entries 0
and D + 1 hold a pad above every path cost), costs C are uint8 (H x W x D' with D' >= D), and
each step puts its path costs into uint16 sums ``store[i, x, d]`` as its ``how`` says. The
steps are inlined where they are called, ``how`` a constant there, so each caller gets the
loop it had of its own.
"""
from __future__ import annotations

import numpy as np

from fusionstereo.matching.jit import njit

WRAP, SATURATE, SET = 0, 1, 2     # add modulo 2^16, add saturating at SAT, or store
SAT = 65535
LOW = 32767                       # above every path cost: where a minimum starts


@njit(cache=True, nogil=True, inline="always")
def put(store, i, x, d, v, how):
    """store[i, x, d] += v modulo 2^16 (WRAP), += v saturating at SAT (SATURATE), = v (SET)."""
    if how == WRAP:
        store[i, x, d] = np.uint16(store[i, x, d] + v)
    elif how == SATURATE:
        store[i, x, d] = np.uint16(min(np.int32(store[i, x, d]) + np.int32(v), SAT))
    else:
        store[i, x, d] = np.uint16(v)


@njit(cache=True, nogil=True, inline="always")
def path_start(C, y, x, D, cur, k, xc, store, i, how):
    """A path's first pixel (y, x): its path costs (into cur[k, xc]) are its costs C[y, x, :D],
    put into store[i, x]; returns their minimum."""
    low = np.int16(LOW)
    for d in range(D):
        v = np.int16(C[y, x, d])
        cur[k, xc, d + 1] = v
        low = min(low, v)
        put(store, i, x, d, v, how)
    return low


@njit(cache=True, nogil=True, inline="always")
def path_step(C, y, x, D, prev, kp, xp, cur, kc, xc, p1, p2, m, store, i, how):
    """cur[kc, xc, d + 1] = C[y, x, d] + min(p[d], p[d -+ 1] + p1, m + p2) - m for d < D, with
    p = prev[kp, xp] and m = min(p), put into store[i, x]; returns min(cur[kc, xc]).

    The minimum of the new path costs is taken as they are made, for the next step: a pass
    of its own over them lay on the chain of dependent steps along the path (5 to 10 % of
    the horizontal paths' time). It indexes the whole arrays: views of their rows, made at
    every step, made the paths 30 to 40 % slower (51 to 128 disparities)."""
    jump = np.int16(m + p2)
    low = np.int16(LOW)
    for d in range(D):
        best = min(min(prev[kp, xp, d + 1], jump),
                   np.int16(min(prev[kp, xp, d], prev[kp, xp, d + 2]) + p1))
        v = np.int16(np.int16(C[y, x, d]) + best - m)
        cur[kc, xc, d + 1] = v
        low = min(low, v)
        put(store, i, x, d, v, how)
    return low


@njit(cache=True, nogil=True, inline="always")
def path_step3(C, y, x, D, prev, cur, k, p1, p2, m0, m1, m2, store, i, how):
    """The three paths into (y, x) from the row before (from x - 1, x and x + 1: entries k,
    k + 1, k + 2 of prev and cur, minima m0, m1, m2) in one loop over the disparities, as
    ``path_step`` makes each: C[y, x] read and store[i, x] written once for all three (0.85
    to 0.91 of the vertical paths' time from 585 x 395 x 64 to 1482 x 1000 x 128); their sum
    (below 2^16: three path costs below 2^15 - 255 - p2) is put into store[i, x]. Returns
    the three minima of the new path costs."""
    j0, j1, j2 = np.int16(m0 + p2), np.int16(m1 + p2), np.int16(m2 + p2)
    l0 = l1 = l2 = np.int16(LOW)
    for d in range(D):
        c = np.int16(C[y, x, d])
        b0 = min(min(prev[k, x - 1, d + 1], j0),
                 np.int16(min(prev[k, x - 1, d], prev[k, x - 1, d + 2]) + p1))
        b1 = min(min(prev[k + 1, x, d + 1], j1),
                 np.int16(min(prev[k + 1, x, d], prev[k + 1, x, d + 2]) + p1))
        b2 = min(min(prev[k + 2, x + 1, d + 1], j2),
                 np.int16(min(prev[k + 2, x + 1, d], prev[k + 2, x + 1, d + 2]) + p1))
        v0 = np.int16(c + b0 - m0)
        v1 = np.int16(c + b1 - m1)
        v2 = np.int16(c + b2 - m2)
        cur[k, x, d + 1] = v0
        cur[k + 1, x, d + 1] = v1
        cur[k + 2, x, d + 1] = v2
        l0 = min(l0, v0)
        l1 = min(l1, v1)
        l2 = min(l2, v2)
        put(store, i, x, d, np.int32(v0) + np.int32(v1) + np.int32(v2), how)
    return l0, l1, l2
