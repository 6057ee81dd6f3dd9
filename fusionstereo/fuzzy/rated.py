"""Rating a volume with a rule base whose rules each read at most one score.

A zero-order Sugeno system (wtaver or wtsum, constant outputs) whose every rule reads at most
one score input, through a piecewise-linear term (trimf, trapmf, linsmf, linzmf, or NOT one),
and any number of per-region inputs (confidences: one value per region, the same at every
disparity), joined by the product, is exact in this form: with the confidences of a region
fixed, each rule's strength is the score term's degree times a constant of the region, so the
numerator and denominator of the weighted average are sums over the score inputs of a
piecewise-linear function of that score, whose values at the terms' corners (the knots) are
found once per region and written as alpha + beta x + sum_k gamma_k |x - knot_k|. Each voxel
then costs, per score, a clip and a multiply-add per knot, in one pass over all the scores
without branches or gathers: near a weighted sum's speed.
"""
from __future__ import annotations

import numpy as np
from ..matching.buffers import empty_volume
from ..matching.jit import njit, prange

from . import norms
from .membership import PIECEWISE_LINEAR as PIECEWISE
from .membership import evaluate_mf
from .system import FuzzySystem
from .volume import abs_form
from .volume_kernels import GRID_MATH


def knots(system: FuzzySystem, i: int) -> np.ndarray:
    """The corners of input i's piecewise-linear terms inside its range, and its ends."""
    v = system.inputs[i]
    lo, hi = v.range
    corners = [p for t in v.terms if t.kind in PIECEWISE for p in t.params if lo < p < hi]
    return np.unique(np.asarray([lo, hi, *corners], np.float64))


def unsupported(system: FuzzySystem, per_region: tuple[bool, ...]) -> str | None:
    """Why the system is not of this form (None when it is)."""
    if system.kind != "sugeno" or system.defuzz not in ("wtaver", "wtsum"):
        return "not a Sugeno system with wtaver or wtsum"
    if any(t.kind != "constant" for t in system.outputs[0].terms):
        return "its first output has terms that are not constants"
    for k, rule in enumerate(system.rules, 1):
        scores = [i for i, t in enumerate(rule.antecedent) if t and not per_region[i]]
        others = [i for i, t in enumerate(rule.antecedent) if t and per_region[i]]
        if len(scores) > 1:
            return f"rule {k} reads {len(scores)} scores"
        if rule.consequent[0] < 0 or rule.hedge(len(system.inputs)) != 1.0:
            return f"rule {k}: a NOT or hedge on its consequent"
        if scores:
            i = scores[0]
            if system.inputs[i].terms[abs(rule.antecedent[i]) - 1].kind not in PIECEWISE:
                return f"rule {k}: a score term that is not piecewise linear"
            if rule.hedge(i) != 1.0:
                return f"rule {k}: a hedge on a score"
            if others and (rule.connection != "and" or system.and_method != "prod"):
                return f"rule {k}: a score joined to confidences other than by the product"
    return None


def _rule_constants(system, conf, per_region, n):
    """Per rule: its strength from the per-region inputs (n values, weight applied), its
    score input (or -1) with the term, and its consequent's constant."""
    tnorm, snorm = norms.TNORMS[system.and_method], norms.SNORMS[system.or_method]
    out = []
    for rule in system.rules:
        parts, score = [], (-1, None)
        for i, t in enumerate(rule.antecedent):
            if t == 0:
                continue
            term = system.inputs[i].terms[abs(t) - 1]
            if not per_region[i]:
                score = (i, (term, t < 0))
                continue
            d = evaluate_mf(term.kind, term.params, conf[i])
            h = rule.hedge(i)
            if h != 1.0:
                d = d ** h
            parts.append(1.0 - d if t < 0 else d)
        g = np.ones(n)
        if parts:
            op = tnorm if rule.connection == "and" else snorm
            g = parts[0]
            for p in parts[1:]:
                g = op(g, p)
        c = rule.consequent[0]
        value = system.outputs[0].terms[c - 1].params[0] if c else None
        out.append((np.asarray(g, np.float64) * rule.weight, score, value))
    return out


# pixels per chunk of the kernel: its sums and coefficients stay in a core's cache
CHUNK = 2048


@njit(cache=True, nogil=True, parallel=True, fastmath=GRID_MATH)
def _rated_volume(planes, lo, hi, knots, by_knot, num, den, a0, b0, bad, row, const_den,
                  average, consts, floor, out):
    """out (D x N float32) = (a0 + sum_i N_i(x_i)) / (b0 + sum_i D_i(x_i)) (``average``; else
    the numerator alone), x_i = planes[i] (D x N float32) clipped to [lo_i, hi_i]; N_i and
    D_i of region r piecewise linear, as alpha + beta x + sum_j gamma_j |x - knots[i, j]|
    with the coefficients num[row[r], i] and den[row[r], i] (alpha, beta, gammas; padding
    gammas 0), a0, b0 of row[r]. ``const_den``: every D_i constant (its terms a partition
    of unity), so the denominator is one number per region. ``consts``: (0, NaN, the no-fire
    value) in the dtype the sums are taken in (that of ``lo``, ``hi``, ``knots``); the
    no-fire value where the denominator is at most ``floor``; NaN where a plane is NaN
    (carried as x * 0) or ``bad`` marks the row. Per chunk of pixels a vector loop per
    input and knot, without branches or gathers: with one row of coefficients (the pair's
    own confidences) they are laid out once per disparity plane, else gathered per chunk."""
    D, N = out.shape
    S, M = knots.shape
    U = num.shape[0]
    zero, nan, no_fire = consts[0], consts[1], consts[2]
    t = lo.dtype
    if U > 1:
        # chunks outermost: a chunk's coefficients, gathered once, serve every disparity
        for c in prange((N + CHUNK - 1) // CHUNK):
            s0 = c * CHUNK
            n = min(CHUNK, N - s0)
            cn = np.empty((S, 2 + M, CHUNK), t)
            cd = np.empty((S, 2 + M, CHUNK), t)
            base_n = np.empty(CHUNK, t)
            base_d = np.empty(CHUNK, t)
            sn = np.empty(CHUNK, t)
            sd = np.empty(CHUNK, t)
            xs = np.empty(CHUNK, t)
            for k in range(n):
                u = row[s0 + k]
                total = b0[u]
                for i in range(S):
                    for j in range(2 + M):
                        cn[i, j, k] = num[u, i, j]
                        cd[i, j, k] = den[u, i, j]
                    total += den[u, i, 0]
                base_n[k] = a0[u] + (nan if bad[u] else zero)
                base_d[k] = (1.0 / total if total > floor else 0.0) if const_den else b0[u]
            for d in range(D):
                for k in range(n):
                    sn[k] = base_n[k]
                    sd[k] = base_d[k]
                for i in range(S):
                    p = planes[i][d, s0:s0 + n]
                    l, h = lo[i], hi[i]
                    for k in range(n):
                        x = p[k]
                        q = min(max(x, l), h)
                        xs[k] = q
                        sn[k] += cn[i, 0, k] + cn[i, 1, k] * q + x * zero
                    if not const_den:
                        for k in range(n):
                            sd[k] += cd[i, 0, k] + cd[i, 1, k] * xs[k]
                    for j in range(M):
                        kn = knots[i, j]
                        gn = cn[i, 2 + j]
                        for k in range(n):
                            sn[k] += gn[k] * abs(xs[k] - kn)
                        if not const_den:
                            gd = cd[i, 2 + j]
                            for k in range(n):
                                sd[k] += gd[k] * abs(xs[k] - kn)
                _ratio(sn, sd, n, average, const_den, no_fire, zero, floor, out[d, s0:s0 + n])
        return
    # one row (the pair's own confidences): every coefficient is a number, laid out nowhere
    total = b0[0]
    for i in range(S):
        total += den[0, i, 0]
    cn = np.empty((S, 2 + M), t)          # in the sums' dtype, as the chunks' copies are
    cd = np.empty((S, 2 + M), t)
    first = np.empty(2, t)
    cn[:] = num[0]
    cd[:] = den[0]
    first[0] = a0[0]
    first[0] += nan if bad[0] else zero
    first[1] = (1.0 / total if total > floor else 0.0) if const_den else b0[0]
    # one pass, the sums in registers: len(planes) and len(by_knot) are constants of the
    # compiled code, so its loops over the costs and the knots unroll
    for d in prange(D):
        o = out[d]
        for k in range(N):
            vn, vd = first[0], first[1]
            for i in range(len(planes)):
                x = planes[i][d, k]
                q = min(max(x, lo[i]), hi[i])
                vn += cn[i, 0] + cn[i, 1] * q + x * zero
                if not const_den:
                    vd += cd[i, 0] + cd[i, 1] * q
                for j in range(len(by_knot)):
                    a = abs(q - by_knot[j][i])
                    vn += cn[i, 2 + j] * a
                    if not const_den:
                        vd += cd[i, 2 + j] * a
            if not average:
                o[k] = vn
            elif const_den:
                o[k] = vn * vd if vd > 0.0 else no_fire + vn * zero
            else:
                o[k] = vn / vd if vd > floor else no_fire + vn * zero


@njit(cache=True, nogil=True, inline="always", fastmath=GRID_MATH)
def _ratio(sn, sd, n, average, const_den, no_fire, zero, floor, o):
    """o = the numerator sums sn[:n] (``average`` off), times sd (``const_den``: sd holds the
    inverse denominator, 0 where no rule fires) or over it; ``no_fire`` where it is 0."""
    if not average:
        o[:] = sn[:n]
    elif const_den:
        for k in range(n):
            o[k] = sn[k] * sd[k] if sd[k] > 0.0 else no_fire + sn[k] * zero
    else:
        for k in range(n):
            o[k] = sn[k] / sd[k] if sd[k] > floor else no_fire + sn[k] * zero


def _one_value(plane: np.ndarray):
    """The value of a plane that holds one (a pair's confidence), else None."""
    if plane.size and not any(plane.strides):
        return float(plane.flat[0])
    lo, hi = plane.min(), plane.max()         # NaN in either: not one value
    return float(lo) if lo == hi else None


def confidence_rows(planes: list[np.ndarray], n: int):
    """(distinct rows of the confidences, float64 with NaN as inf; each region's row index)
    for per-region planes of n values each: one row when every plane holds one value (the
    pair's own), without a pass over them beyond their minimum and maximum."""
    if not planes:
        return np.zeros((1, 0)), np.zeros(n, np.int64)
    ones = [_one_value(p) for p in planes]
    if all(v is not None for v in ones):
        return np.asarray([ones], np.float64), np.zeros(n, np.int64)
    rows = np.stack([np.asarray(p, np.float64).reshape(n) for p in planes], axis=1)
    rows = np.where(np.isnan(rows), np.inf, rows)
    unique, row = np.unique(rows, axis=0, return_inverse=True)
    return unique, row.reshape(n).astype(np.int64)


def rate(system: FuzzySystem, planes: list[np.ndarray]) -> np.ndarray:
    """The first output over a volume: ``planes`` one per input, a score (D x region) or a
    per-region input (1 x region); float32 D x region, NaN where any input is NaN. The
    system must be of this module's form (``unsupported`` gives None)."""
    per_region = tuple(p.shape[0] == 1 for p in planes)
    reason = unsupported(system, per_region)
    if reason:
        raise ValueError(f"{system.name}: {reason}")
    score_idx = [i for i, r in enumerate(per_region) if not r]
    region = planes[score_idx[0]].shape[1:]
    D = planes[score_idx[0]].shape[0]
    n = int(np.prod(region))
    # the rules are fired once per distinct row of confidences (one row for the pair's own,
    # such as noise and blur; up to one per region for a window's, such as texture)
    conf_idx = [i for i, r in enumerate(per_region) if r]
    unique, row = confidence_rows([planes[i] for i in conf_idx], n)
    u = unique.shape[0]
    nan = np.isinf(unique).any(axis=1) if conf_idx else np.zeros(1, bool)
    conf = {i: np.clip(np.where(np.isinf(unique[:, k]), system.inputs[i].range[0], unique[:, k]),
                       *system.inputs[i].range) for k, i in enumerate(conf_idx)}
    rules = _rule_constants(system, conf, per_region, u)
    n = u
    a0, b0 = np.zeros(n), np.zeros(n)
    per_score = {i: (knots(system, i), [], []) for i in score_idx}
    for g, (i, term), value in rules:
        if value is None:
            continue
        if i < 0:
            a0 += g * value
            b0 += g
            continue
        k, rows_a, rows_b = per_score[i]
        t, negated = term
        mu = evaluate_mf(t.kind, t.params, k)
        mu = 1.0 - mu if negated else mu
        rows_a.append((g, mu * value))
        rows_b.append((g, mu))
    # each score input's sums as alpha + beta x + sum of gamma |x - knot| per row (its knots
    # padded to the widest input's count with gammas of 0)
    M = max(max(per_score[i][0].size for i in score_idx) - 2, 1)
    S = len(score_idx)
    knot_table = np.zeros((S, M))
    num_c, den_c = np.zeros((n, S, 2 + M)), np.zeros((n, S, 2 + M))
    for col, i in enumerate(score_idx):
        k, rows_a, rows_b = per_score[i]
        a = sum((np.outer(g, m) for g, m in rows_a), np.zeros((n, k.size)))
        b = sum((np.outer(g, m) for g, m in rows_b), np.zeros((n, k.size)))
        knot_table[col, :k.size - 2] = k[1:-1]
        num_c[:, col, :k.size] = abs_form(k, a)
        den_c[:, col, :k.size] = abs_form(k, b)
    # float32 sums when the denominator is constant (their rounding, some 1e-7 of the
    # coefficients, stays that small in the output: twice float64's speed); else float64,
    # as near a root of the denominator the ratio magnifies their rounding
    const_den = not np.any(den_c[:, :, 1:])
    dtype = np.float32 if const_den else np.float64
    lo = np.array([system.inputs[i].range[0] for i in score_idx], dtype)
    hi = np.array([system.inputs[i].range[1] for i in score_idx], dtype)
    planes_c = tuple(np.ascontiguousarray(planes[i], np.float32).reshape(D, row.size)
                     for i in score_idx)
    no_fire = system.outputs[0].range[0] * 0.5 + system.outputs[0].range[1] * 0.5
    if system.no_fire == "nan":
        no_fire = np.nan
    elif system.no_fire != "midpoint":
        no_fire = float(system.no_fire)
    # the abs form's float64 sums leave about 1e-15 of the largest denominator where the
    # exact one is 0 (no rule fires)
    floor = 1e-12 * max(float(np.abs(den_c).sum(axis=(1, 2)).max() + np.abs(b0).max()), 1e-30)
    out = empty_volume((D, row.size), np.float32)
    knot_table = knot_table.astype(dtype)
    by_knot = tuple(np.ascontiguousarray(knot_table[:, j]) for j in range(M))
    _rated_volume(planes_c, lo, hi, knot_table, by_knot, num_c, den_c, a0, b0, nan, row,
                  const_den, system.defuzz == "wtaver", np.array([0.0, np.nan, no_fire], dtype),
                  floor, out)
    return out.reshape((D,) + tuple(region))
