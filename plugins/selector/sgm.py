"""Semi-global matching (Hirschmueller, PAMI 2008) as a selector on a fused score volume."""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from fusionstereo import Param, ParameterError, Selector

from .wta import best_of


@njit(cache=True, inline="always")
def _step(cost, prev, cur, D, p1, p2):
    m = prev[0]
    for d in range(1, D):
        if prev[d] < m:
            m = prev[d]
    for d in range(D):
        best = prev[d]
        if d > 0 and prev[d - 1] + p1 < best:
            best = prev[d - 1] + p1
        if d < D - 1 and prev[d + 1] + p1 < best:
            best = prev[d + 1] + p1
        if m + p2 < best:
            best = m + p2
        cur[d] = cost[d] + best - m


@njit(cache=True, parallel=True)
def _rows(C, total, p1, p2, reverse):
    """Paths along the last axis (left to right, or back); on transposed views, columns."""
    D, H, W = C.shape
    for y in prange(H):
        prev = np.empty(D, np.float32)
        cur = np.empty(D, np.float32)
        cost = np.empty(D, np.float32)
        for i in range(W):
            x = W - 1 - i if reverse else i
            for d in range(D):
                cost[d] = C[d, y, x]
            if i == 0:
                for d in range(D):
                    cur[d] = cost[d]
            else:
                _step(cost, prev, cur, D, p1, p2)
            for d in range(D):
                total[d, y, x] += cur[d]
                prev[d] = cur[d]


@njit(cache=True)
def _diagonal(C, total, p1, p2, dy, dx):
    """Path along (dy, dx) with dy = +-1, dx = +-1; every pixel visited once."""
    D, H, W = C.shape
    prev_row = np.empty((W, D), np.float32)
    cur_row = np.empty((W, D), np.float32)
    cost = np.empty(D, np.float32)
    for i in range(H):
        y = i if dy > 0 else H - 1 - i
        for x in range(W):
            xp = x - dx
            for d in range(D):
                cost[d] = C[d, y, x]
            if i == 0 or xp < 0 or xp >= W:
                for d in range(D):
                    cur_row[x, d] = cost[d]
            else:
                _step(cost, prev_row[xp], cur_row[x], D, p1, p2)
            for d in range(D):
                total[d, y, x] += cur_row[x, d]
        for x in range(W):
            for d in range(D):
                prev_row[x, d] = cur_row[x, d]


def aggregate(similarity: np.ndarray, p1: float, p2: float, paths: int) -> np.ndarray:
    """Sum over paths of the SGM path costs of cost = 1 - similarity (NaN -> 1)."""
    C = np.ascontiguousarray(np.where(np.isnan(similarity), 1.0, 1.0 - similarity), np.float32)
    total = np.zeros_like(C)
    Ct, tt = C.transpose(0, 2, 1), total.transpose(0, 2, 1)
    for reverse in (False, True):
        _rows(C, total, p1, p2, reverse)
        _rows(Ct, tt, p1, p2, reverse)
    if paths == 8:
        for dy, dx in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            _diagonal(C, total, p1, p2, dy, dx)
    return total


class SGM(Selector):
    """Semi-global matching on one fused input (pixel mode): path costs along 4 or 8
    directions with penalty ``p1`` for disparity steps of 1 and ``p2`` for larger ones (in
    units of 1 - similarity), summed, then winner takes all. Disparities where the input is
    NaN for every d stay unknown."""

    name = "sgm"
    summary = "semi-global matching over a fused score volume, then winner takes all (pixel mode)"
    parameters = {
        "input": Param(str, None, "which fused input (default: the first)", nullable=True),
        "p1": Param(float, 0.03, "penalty of a 1-pixel disparity change", min=0.0),
        "p2": Param(float, 0.2, "penalty of a larger change (>= p1)", min=0.0),
        "paths": Param(int, 8, "4 or 8 directions", choices=(4, 8)),
        "subpixel": Param(bool, False, "parabola through the best three aggregated costs"),
    }

    def select(self, inputs, disparities):
        key = self.input or next(iter(inputs))
        if key not in inputs:
            raise ParameterError(f"selector 'sgm': no input {key!r}; inputs: {', '.join(inputs)}")
        v = inputs[key]
        if v.ndim != 3:
            raise ParameterError("selector 'sgm' needs pixel support (support.mode = 'pixels')")
        if self.p2 < self.p1:
            raise ParameterError(f"selector 'sgm': p2 {self.p2} must be >= p1 {self.p1}")
        total = aggregate(v, self.p1, self.p2, self.paths)
        score = -total
        score[:, np.isnan(v).all(axis=0)] = np.nan
        return best_of(score, disparities, self.subpixel), {}
