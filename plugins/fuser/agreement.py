"""Where each cost's winners hold left against right, pixel by pixel: ``agree:COST``.

A cost's winner margin or peak ratio is in the cost's own units (ZNCC's margins are several
times census's on the same pixels), and ranked within the cost's own margins on the pair it
names ZNCC the sharpest at about a third of the pixels, where ZNCC's winner is wrong at two
thirds to nine tenths of them (on degraded tuning cells, even where ZNCC's pipeline is the
best). Whether a cost's winner
and the right view's winner agree is in no cost's units: the share of the pixels of a 9 x 9
box where they do (the box ``distinct:COST`` smooths by), over the largest such share among
the costs there, is 1 for the cost that holds best around the pixel and less for the others;
``distinct:COST`` is the same share over the whole pair.
"""
from __future__ import annotations

import cv2
import numpy as np

from fusionstereo.matching.jit import njit, prange

RADIUS = 4        # the box the agreement is shared over: (2 RADIUS + 1)^2 pixels


@njit(cache=True, nogil=True, parallel=True)
def _agreement(volume, ds, out):
    """Per pixel: 1 where its winner (the largest finite score, the smallest disparity on
    ties) and the right view's winner at x - d (right pixel x at disparity ds[i] is left
    pixel x + ds[i]; x - d clipped to the image) agree within one disparity, else 0; NaN
    where every score of the pixel is NaN."""
    D, H, W = volume.shape
    for y in prange(H):
        lbest = np.full(W, -np.inf, np.float32)
        left = np.full(W, -1, np.int32)
        rbest = np.full(W, -np.inf, np.float32)
        right = np.full(W, -1, np.int32)
        for i in range(D):          # along x: each disparity's scores adjacent
            src = volume[i, y]
            d = ds[i]
            for x in range(W):      # NaN is never larger: no test of its own
                v = src[x]
                if v > lbest[x]:
                    lbest[x] = v
                    left[x] = i
            for xr in range(max(0, -d), min(W, W - d)):
                v = src[xr + d]
                if v > rbest[xr]:
                    rbest[xr] = v
                    right[xr] = i
        for x in range(W):
            if left[x] < 0:
                out[y, x] = np.nan
                continue
            d = ds[left[x]]
            xr = min(max(x - d, 0), W - 1)
            ok = right[xr] >= 0 and abs(ds[right[xr]] - d) <= 1
            out[y, x] = 1.0 if ok else 0.0


def agreement(volume: np.ndarray, disparities=None) -> np.ndarray:
    """A cost's left-right agreement per pixel (D x H x W -> H x W float32: 1, 0, or NaN
    where every score is NaN); ``disparities``: the first axis's (default 0..D-1)."""
    v = np.ascontiguousarray(volume, np.float32)
    D = v.shape[0]
    ds = np.arange(D) if disparities is None else np.asarray(disparities, np.int64)
    if ds.size != D:
        ds = np.arange(ds[0], ds[0] + D)
    out = np.empty(v.shape[1:], np.float32)
    _agreement(v, ds.astype(np.int64), out)
    return out


def boxed_share(agree: np.ndarray, radius: int = RADIUS) -> np.ndarray:
    """The share of the finite values of each pixel's box (inside the image) that are 1, NaN
    where the pixel's own value is NaN."""
    finite = np.isfinite(agree)
    k = (2 * radius + 1, 2 * radius + 1)
    total = cv2.boxFilter(np.where(finite, agree, 0.0).astype(np.float32), -1, k,
                          normalize=False, borderType=cv2.BORDER_CONSTANT)
    count = cv2.boxFilter(finite.astype(np.float32), -1, k, normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    return np.where(finite, total / np.maximum(count, 1.0), np.float32(np.nan)).astype(np.float32)


def relative(volumes: dict, radius: int = RADIUS) -> dict:
    """agree:COST of each cost (``volumes``: cost -> (its D x regions scores, their
    disparities)): its ``boxed_share`` over the largest of the costs' at each pixel, float32
    in [0, 1] (every cost 1 where none agrees in the box); NaN where the cost's scores are all
    NaN. Segment volumes have no right view's winners: every cost 1 there, as distinct:COST."""
    shares = {}
    for c, (v, ds) in volumes.items():
        if v.ndim != 3:
            shares[c] = np.where(np.isnan(v).all(axis=0), np.nan, 1.0).astype(np.float32)
        else:
            shares[c] = boxed_share(agreement(v, ds), radius)
    top = np.fmax.reduce([np.where(np.isnan(s), -np.inf, s) for s in shares.values()])
    out = {}
    for c, s in shares.items():
        r = np.where(top > 0, s / np.where(top > 0, top, 1.0), 1.0)
        out[c] = np.where(np.isnan(s), np.nan, np.clip(r, 0.0, 1.0)).astype(np.float32)
    return out
