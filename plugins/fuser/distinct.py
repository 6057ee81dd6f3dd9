"""How distinct a cost's winners are on a pair: the fuzzy fuser's ``distinct:COST``.

A cost's own winners (its scores over the default's 3 x 3 support) hardly show which cost
SGM will make the most of (under sensor noise ZNCC's agree left against right at 0.22 to
0.36 of the pixels on every tuning scene, census's and gradient-SAD's at 0.38 to 0.87,
while SGM makes zncc as good as the others on some); the same check after a box of
9 x 9 over each disparity's scores, a stand-in for SGM's smoothing, ranks census against
gradient-SAD as their single-cost pipelines do on the noisy tuning scenes. One number per
pair and cost, measured on every ``STRIDE``-th row (rows are independent in it).
"""
from __future__ import annotations

import numpy as np

from fusionstereo.fuzzy import rated
from fusionstereo.fuzzy.membership import evaluate_mf
from fusionstereo.matching.jit import njit, prange

RADIUS = 4        # the box: (2 RADIUS + 1)^2 pixels
STRIDE = 8        # every 8th row


def sampled_rows(height: int) -> np.ndarray:
    """The rows the share is measured on."""
    return np.arange(min(STRIDE // 2, height - 1), height, STRIDE)


@njit(cache=True, nogil=True, parallel=True)
def _row_agreement(volume, ds, rows, radius, agree, seen):
    """Per sampled row: pixels whose boxed winner agrees with the right view's (agree) and
    pixels with a boxed score (seen). The box is the mean of the finite scores of the
    window inside the image, NaN where the pixel's own score is NaN; winners are the
    largest boxed score, the smallest disparity on ties."""
    D, H, W = volume.shape
    for k in prange(rows.size):
        y = rows[k]
        y0, y1 = max(0, y - radius), min(H, y + radius + 1)
        col = np.zeros((D, W), np.float32)
        cnt = np.zeros((D, W), np.float32)
        for i in range(D):
            for yy in range(y0, y1):
                src = volume[i, yy]
                for x in range(W):
                    v = src[x]
                    finite = v == v
                    col[i, x] += v if finite else np.float32(0.0)
                    cnt[i, x] += np.float32(1.0) if finite else np.float32(0.0)
        box = np.full((W, D), np.nan)     # pixel-major: each pixel's disparities adjacent
        for i in range(D):
            s, c = 0.0, 0.0
            for x in range(min(radius, W)):
                s += col[i, x]
                c += cnt[i, x]
            for x in range(W):
                if x + radius < W:
                    s += col[i, x + radius]
                    c += cnt[i, x + radius]
                if x - radius - 1 >= 0:
                    s -= col[i, x - radius - 1]
                    c -= cnt[i, x - radius - 1]
                own = volume[i, y, x]
                if own == own and c > 0.5:
                    box[x, i] = s / c
        left = np.full(W, -1, np.int64)
        right = np.full(W, -1, np.int64)
        for x in range(W):
            best = -np.inf
            for i in range(D):
                b = box[x, i]
                if b == b and b > best:
                    best, left[x] = b, i
            best = -np.inf
            for i in range(D):          # right pixel x at disparity ds[i]: left pixel x + ds[i]
                xl = x + ds[i]
                if 0 <= xl < W:
                    b = box[xl, i]
                    if b == b and b > best:
                        best, right[x] = b, i
        a, n = 0, 0
        for x in range(W):
            if left[x] < 0:
                continue
            n += 1
            d = ds[left[x]]
            xr = min(max(x - d, 0), W - 1)
            if right[xr] >= 0 and abs(ds[right[xr]] - d) <= 1:
                a += 1
        agree[k], seen[k] = a, n


def distinctness(volume: np.ndarray, disparities=None, radius: int = RADIUS) -> float:
    """The share of a cost's pixels (on ``sampled_rows``) whose winner, after a box of
    ``radius`` over each disparity's scores, agrees within one disparity with the right
    view's winner read from the same boxed scores; pixels whose boxed scores are all NaN
    left out (0 when none is left; 1 for a segment volume, which has no right view's
    winners, so that no cost is singled out). A function of the scores alone: a change of the views
    that leaves a cost's scores as they are leaves it as it is."""
    v = np.ascontiguousarray(volume, np.float32)
    if v.ndim != 3:     # segment support: no right view's winners; every cost alike
        return 1.0
    D, H, _ = v.shape
    ds = np.arange(D) if disparities is None else np.asarray(disparities, np.int64)
    if ds.size != D:
        ds = np.arange(ds[0], ds[0] + D)
    rows = sampled_rows(H)
    agree, seen = np.zeros(rows.size, np.int64), np.zeros(rows.size, np.int64)
    _row_agreement(v, ds.astype(np.int64), rows.astype(np.int64), radius, agree, seen)
    n = int(seen.sum())
    return float(agree.sum() / n) if n else 0.0


def relative(shares: dict) -> dict:
    """distinct:COST of each cost: its ``distinctness`` over the largest of the costs', in
    [0, 1] (every cost 0 where none agrees anywhere)."""
    top = max(shares.values(), default=0.0)
    return {c: float(np.clip(s / top, 0.0, 1.0)) if top > 0 else 0.0 for c, s in shares.items()}


def needed(system, index: int, planes: dict) -> bool:
    """Whether input ``index`` (a distinct:COST) can change the output: some rule that reads
    it is not held at 0 by another input already known (``planes``: input index -> its
    plane) whose degree is 0 everywhere, as the noisy corner's rules on a pair that reads
    clean. Rules joined by AND only; the others always count. When none can fire, any value
    of the input gives the same output, so it need not be measured."""
    values, fires = {}, {}
    for rule in system.rules:
        if rule.antecedent[index] == 0:
            continue
        if rule.connection != "and" and sum(1 for t in rule.antecedent if t) > 1:
            return True
        dead = False
        for j, t in enumerate(rule.antecedent):
            if t == 0 or j == index or j not in planes or planes[j].shape[0] != 1:
                continue
            if (j, t) not in fires:                 # each input's term read once, not once a rule
                if j not in values:                 # the pair's own: one value, not a plane
                    one = rated.one_value(planes[j])
                    values[j] = np.asarray(planes[j] if one is None else [one], np.float64)
                term = system.inputs[j].terms[abs(t) - 1]
                mu = evaluate_mf(term.kind, term.params, values[j])
                fires[j, t] = bool(np.any((1.0 - mu if t < 0 else mu) > 0))
            if not fires[j, t]:
                dead = True
                break
        if not dead:
            return True
    return False
