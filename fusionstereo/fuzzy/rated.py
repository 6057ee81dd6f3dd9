"""Rating a volume with a rule base whose rules each read at most one score.

A zero-order Sugeno system (wtaver or wtsum, constant outputs) whose every rule reads at most
one score input, through a piecewise-linear term (trimf, trapmf, linsmf, linzmf, or NOT one),
and any number of per-region inputs (confidences: one value per region, the same at every
disparity), joined by the product, is exact in this form: with the confidences of a region
fixed, each rule's strength is the score term's degree times a constant of the region, so the
numerator and denominator of the weighted average are sums over the score inputs of a
piecewise-linear function of that score, written as alpha + beta x + sum_k gamma_k |x - knot_k|
over the terms' corners (the knots). The rules are grouped by what they read of the
confidences: a region's coefficients are its readings' strengths times tables found once per
reading. Each voxel then costs, per score, a clip and a multiply-add per knot, in one pass
over all the scores without branches or gathers: a weighted sum's speed or better.
"""
from __future__ import annotations

import numpy as np
from ..matching.buffers import empty_volume
from ..matching.jit import njit, prange

from . import norms
from .membership import PIECEWISE_LINEAR as PIECEWISE
from .membership import as_trapezoid, evaluate_mf
from .system import FuzzySystem
from .volume import abs_form
from .volume_kernels import GRID_MATH


def knots(system: FuzzySystem, i: int) -> np.ndarray:
    """The corners of input i's piecewise-linear terms inside its range, and its ends."""
    v = system.inputs[i]
    lo, hi = v.range
    corners = [p for t in v.terms if t.kind in PIECEWISE for p in t.params if lo < p < hi]
    return np.unique(np.asarray([lo, hi, *corners], np.float64))


# the least run of a score term's edge, as a share of its input's range: a steeper edge is
# a jump the knots' linear pieces would smooth over (or whose float32 sums lose digits)
LEAST_EDGE = 1e-2


def _steep(term, span) -> bool:
    """Whether a piecewise-linear term rises or falls inside ``span`` over less than
    LEAST_EDGE of it."""
    lo, hi = span
    a, b, c, d = as_trapezoid(term.kind, term.params)
    return any(np.isfinite(e0) and np.isfinite(e1) and e1 - e0 < LEAST_EDGE * (hi - lo)
               and e0 < hi and e1 > lo for e0, e1 in ((a, b), (c, d)))


def unsupported(system: FuzzySystem, per_region: tuple[bool, ...]) -> str | None:
    """Why the system is not of this form (None when it is)."""
    if system.kind != "sugeno" or system.defuzz not in ("wtaver", "wtsum"):
        return "not a Sugeno system with wtaver or wtsum"
    if any(t.kind != "constant" for t in system.outputs[0].terms):
        return "its first output has terms that are not constants"
    steep = {}          # each score term's steepness, found once, not once a rule
    for k, rule in enumerate(system.rules, 1):
        scores = [i for i, t in enumerate(rule.antecedent) if t and not per_region[i]]
        others = [i for i, t in enumerate(rule.antecedent) if t and per_region[i]]
        if len(scores) > 1:
            return f"rule {k} reads {len(scores)} scores"
        if rule.consequent[0] < 0 or rule.hedge(len(system.inputs)) != 1.0:
            return f"rule {k}: a NOT or hedge on its consequent"
        if scores:
            i = scores[0]
            term = system.inputs[i].terms[abs(rule.antecedent[i]) - 1]
            if term.kind not in PIECEWISE:
                return f"rule {k}: a score term that is not piecewise linear"
            if (i, id(term)) not in steep:
                steep[i, id(term)] = _steep(term, system.inputs[i].range)
            if steep[i, id(term)]:
                return f"rule {k}: a score term that jumps, or nearly ({term.name})"
            if rule.hedge(i) != 1.0:
                return f"rule {k}: a hedge on a score"
            if others and (rule.connection != "and" or system.and_method != "prod"):
                return f"rule {k}: a score joined to confidences other than by the product"
    return None


def _rule_constants(system, conf, per_region, n):
    """The rules grouped by what they read of the per-region inputs: the strength of each
    distinct such reading (its terms, NOTs, hedges and connection; n values each), and per
    rule the index of its reading, its score input (or -1) with the term, its weight and
    its consequent's constant (None without one)."""
    tnorm, snorm = norms.TNORMS[system.and_method], norms.SNORMS[system.or_method]
    degrees, readings, strengths, out = {}, {}, [], []
    for rule in system.rules:
        parts, score, key = [], (-1, None), []
        for i, t in enumerate(rule.antecedent):
            if t == 0:
                continue
            term = system.inputs[i].terms[abs(t) - 1]
            if not per_region[i]:
                score = (i, (term, t < 0))
                continue
            h = rule.hedge(i)
            if (i, t, h) not in degrees:
                d = evaluate_mf(term.kind, term.params, conf[i])
                if h != 1.0:
                    d = d ** h
                degrees[i, t, h] = 1.0 - d if t < 0 else d
            parts.append(degrees[i, t, h])
            key.append((i, t, h))
        key = (tuple(key), rule.connection if len(key) > 1 else "")
        if key not in readings:
            g = np.ones(n)
            if parts:
                op = tnorm if rule.connection == "and" else snorm
                g = parts[0]
                for p in parts[1:]:
                    g = op(g, p)
            readings[key] = len(strengths)
            strengths.append(np.broadcast_to(np.asarray(g, np.float64), (n,)))
        c = rule.consequent[0]
        value = system.outputs[0].terms[c - 1].params[0] if c else None
        out.append((readings[key], score, rule.weight, value))
    return np.stack(strengths, axis=1), out


# fast-math without reordering the sums (nor nnan/ninf): a voxel's value is then the same
# whichever way its loop is compiled
IN_ORDER = GRID_MATH - {"reassoc"}

# regions per chunk of the kernel where the coefficients differ between regions: the
# chunk's coefficients (a few float32 per cost and region) stay in a core's L2 cache
CHUNK = 1024


# regions of the first score's plane a thread copies at a time when the output is written
# over it: a block that stays in a core's L1 cache
BLOCK = 2048


@njit(cache=True, nogil=True, parallel=True, fastmath=IN_ORDER)
def _rated_volume(planes, lo, hi, by_knot, G, num, den, bases, bad, const_den, average, consts,
                  floor, over, out):
    """out (D x N float32) = (a(r) + sum_i N_i(x_i)) / (b(r) + sum_i D_i(x_i)) (``average``;
    else the numerator alone), x_i = planes[i] (D x N float32) clipped to [lo_i, hi_i]; N_i
    and D_i of region r piecewise linear, as alpha + beta x + sum_j gamma_j |x - by_knot[j][i]|
    with the coefficients (alpha, beta, gammas; padding gammas 0) G[r] @ num[:, i] and
    G[r] @ den[:, i], a(r) and b(r) G[r] @ bases (G: the strengths of the rules' readings of
    the confidences at each region, one row of them (G.shape[0] == 1) serving every region
    when they are the pair's own). ``const_den``: every D_i constant (its terms a partition
    of unity), so the denominator is one number per region. ``consts``: (0, NaN, the no-fire
    value) in the dtype the sums are taken in (that of ``lo``, ``hi``, ``by_knot``); the
    no-fire value where the denominator is at most ``floor``; NaN where a plane is NaN
    (carried as x * 0) or ``bad`` marks the region. One pass per voxel, the sums in
    registers: len(planes) and len(by_knot) are constants of the compiled code, so its loops
    over costs and knots unroll and the loop over regions is a vector loop without branches
    or gathers; its regions are indexed unsigned (a signed index is wrapped where negative,
    a select the vectoriser does not follow). ``over`` (one row of G only): ``out`` is
    ``planes[0]``'s memory, each block of which a thread copies to a scratch of its own and
    reads there, as a loop whose output may alias an input fails its runtime alias check
    and runs at scalar speed."""
    D, N = out.shape
    if G.shape[0] == 1:
        cn, cd, base = _laid_out(G, num, den, bases, bad, 0, 1, const_den, consts, floor, lo.dtype)
        for d in prange(D):
            scratch = np.empty(BLOCK if over else 0, np.float32)
            for b in range((N + BLOCK - 1) // BLOCK):
                s0 = b * BLOCK
                n = min(BLOCK, N - s0)
                u0 = np.uint64(s0)
                o = out[d, s0:s0 + n]
                if over:
                    scratch[:n] = planes[0][d, s0:s0 + n]
                    for k in range(n):
                        o[k] = _voxel(scratch[k], planes, d, u0 + np.uint64(k), lo, hi, by_knot,
                                      cn, cd, base, 0, const_den, average, consts, floor)
                else:
                    for k in range(n):
                        u = u0 + np.uint64(k)
                        o[k] = _voxel(planes[0][d, u], planes, d, u, lo, hi, by_knot, cn, cd,
                                      base, 0, const_den, average, consts, floor)
        return
    for c in prange((N + CHUNK - 1) // CHUNK):
        # a chunk's coefficients, laid out once for every disparity
        s0 = c * CHUNK
        n = min(CHUNK, N - s0)
        u0 = np.uint64(s0)
        cn, cd, base = _laid_out(G, num, den, bases, bad, s0, n, const_den, consts, floor, lo.dtype)
        for d in range(D):
            o = out[d, s0:s0 + n]
            for k in range(n):
                u = u0 + np.uint64(k)
                o[k] = _voxel(planes[0][d, u], planes, d, u, lo, hi, by_knot, cn, cd, base, k,
                              const_den, average, consts, floor)


@njit(cache=True, nogil=True, inline="always", fastmath=IN_ORDER)
def _laid_out(G, num, den, bases, bad, s0, n, const_den, consts, floor, t):
    """The coefficients of regions s0 .. s0 + n in dtype t, the region last (so that a vector
    loop over regions reads them in order): numerator's and denominator's (S x W x n), and
    the base of each sum (2 x n: a with NaN where ``bad``, and b, or the inverse of the
    constant denominator, 0 where no rule fires)."""
    R, S, W = num.shape
    zero, nan = consts[0], consts[1]
    cn = np.empty((S, W, n), t)
    cd = np.empty((S, W, n), t)
    base = np.empty((2, n), t)
    for k in range(n):
        g = G[s0 + k]
        a, b = 0.0, 0.0
        for r in range(R):
            a += g[r] * bases[r, 0]
            b += g[r] * bases[r, 1]
        total = b
        for i in range(S):
            for j in range(W):
                vn, vd = 0.0, 0.0
                for r in range(R):
                    vn += g[r] * num[r, i, j]
                    vd += g[r] * den[r, i, j]
                cn[i, j, k] = vn
                cd[i, j, k] = vd
                if j == 0:
                    total += vd
        base[0, k] = a
        base[0, k] += nan if bad[s0 + k] else zero
        base[1, k] = (1.0 / total if total > floor else 0.0) if const_den else b
    return cn, cd, base


@njit(cache=True, nogil=True, inline="always", fastmath=IN_ORDER)
def _voxel(first, planes, d, k, lo, hi, by_knot, cn, cd, base, col, const_den, average, consts,
           floor):
    """_rated_volume's value at disparity d and region k, its coefficients in column ``col``
    of cn, cd and base (0 for every region where there is one row of them); ``first``: the
    first plane's value there, read by the caller."""
    zero, no_fire = consts[0], consts[2]
    vn, vd = base[0, col], base[1, col]
    for i in range(len(planes)):
        x = first if i == 0 else planes[i][d, k]
        q = min(max(x, lo[i]), hi[i])
        vn += cn[i, 0, col] + cn[i, 1, col] * q + x * zero
        if not const_den:
            vd += cd[i, 0, col] + cd[i, 1, col] * q
        for j in range(len(by_knot)):
            a = abs(q - by_knot[j][i])
            vn += cn[i, 2 + j, col] * a
            if not const_den:
                vd += cd[i, 2 + j, col] * a
    if not average:
        return vn
    if const_den:
        return vn * vd if vd > 0.0 else no_fire + vn * zero
    return vn / vd if vd > floor else no_fire + vn * zero


def one_value(plane: np.ndarray):
    """The value of a plane that holds one (a pair's confidence), else None."""
    if plane.size and not any(plane.strides):
        return float(plane.flat[0])
    lo, hi = plane.min(), plane.max()         # NaN in either: not one value
    return float(lo) if lo == hi else None


def confidence_rows(planes: list[np.ndarray], n: int) -> np.ndarray:
    """The confidences' values as rows (float64, one column per plane): one row when every
    plane holds one value (the pair's own), found without a pass over them beyond their
    minimum and maximum; else a row per region (of n)."""
    if not planes:
        return np.zeros((1, 0))
    ones = [one_value(p) for p in planes]
    if all(v is not None for v in ones):
        return np.asarray([ones], np.float64)
    return np.stack([np.asarray(p, np.float64).reshape(n) for p in planes], axis=1)


def rate(system: FuzzySystem, planes: list[np.ndarray], over: bool = False) -> np.ndarray:
    """The first output over a volume: ``planes`` one per input, a score (D x region) or a
    per-region input (1 x region); float32 D x region, NaN where any input is NaN. The
    system must be of this module's form (``unsupported`` gives None). ``over``: written
    over the first score's plane where it is a C-contiguous float32 one that may be written
    and no other score shares, and the confidences are the pair's own (one value each: with
    a value per region the kernel reads no copy of it and would run at scalar speed); else
    into a new volume."""
    per_region = tuple(p.shape[0] == 1 for p in planes)
    reason = unsupported(system, per_region)
    if reason:
        raise ValueError(f"{system.name}: {reason}")
    score_idx = [i for i, r in enumerate(per_region) if not r]
    region = planes[score_idx[0]].shape[1:]
    D = planes[score_idx[0]].shape[0]
    n = int(np.prod(region))
    # the rules' confidence terms are read once for the pair's own confidences (noise, blur),
    # else once per region (a window's, such as texture)
    conf_idx = [i for i, r in enumerate(per_region) if r]
    rows = confidence_rows([planes[i] for i in conf_idx], n)
    u = rows.shape[0]
    nan = np.isnan(rows).any(axis=1)
    conf = {i: np.clip(np.where(np.isnan(rows[:, k]), system.inputs[i].range[0], rows[:, k]),
                       *system.inputs[i].range) for k, i in enumerate(conf_idx)}
    # each rule's strength is that of its reading of the confidences (G, u x readings)
    # times its score term's degree: the sums are G times per-reading tables of constants
    G, rules = _rule_constants(system, conf, per_region, u)
    R = G.shape[1]
    base_a, base_b = np.zeros(R), np.zeros(R)
    at = {i: knots(system, i) for i in score_idx}
    per_score = {i: (k, np.zeros((R, k.size)), np.zeros((R, k.size))) for i, k in at.items()}
    degrees = {}        # each score term's degrees at its input's knots, read once
    for r, (i, term), weight, value in rules:
        if value is None:
            continue
        if i < 0:
            base_a[r] += weight * value
            base_b[r] += weight
            continue
        k, ta, tb = per_score[i]
        t, negated = term
        if (i, id(t), negated) not in degrees:
            mu = evaluate_mf(t.kind, t.params, k)
            degrees[i, id(t), negated] = 1.0 - mu if negated else mu
        mu = degrees[i, id(t), negated]
        ta[r] += weight * (mu * value)
        tb[r] += weight * mu
    # each score input's sums as alpha + beta x + sum of gamma |x - knot| per reading (its
    # knots padded to the widest input's count with gammas of 0); the form is linear in the
    # values, so a region's coefficients are G's row times these
    M = max(max(per_score[i][0].size for i in score_idx) - 2, 1)
    M = 1 << (M - 1).bit_length() if M > 2 else 2    # few widths, few compiled kernels
    S = len(score_idx)
    knot_table = np.zeros((S, M))
    num_r, den_r = np.zeros((R, S, 2 + M)), np.zeros((R, S, 2 + M))
    for col, i in enumerate(score_idx):
        k, ta, tb = per_score[i]
        knot_table[col, :k.size - 2] = k[1:-1]
        num_r[:, col, :k.size] = abs_form(k, ta)
        den_r[:, col, :k.size] = abs_form(k, tb)
    # float32 sums when the denominator is constant (their rounding, some 1e-7 of the
    # coefficients, stays that small in the output: twice float64's speed); else float64,
    # as near a root of the denominator the ratio magnifies their rounding
    const_den = not np.any(den_r[:, :, 1:])
    dtype = np.float32 if const_den else np.float64
    lo = np.array([system.inputs[i].range[0] for i in score_idx], dtype)
    hi = np.array([system.inputs[i].range[1] for i in score_idx], dtype)
    planes_c = tuple(np.ascontiguousarray(planes[i], np.float32).reshape(D, n)
                     for i in score_idx)
    if len({p.flags.writeable for p in planes_c}) > 1:
        # numba types a read-only array apart from a writable one, and the kernel indexes
        # the scores as one tuple of a type: the read-only ones (a cache's) are copied
        planes_c = tuple(p if p.flags.writeable else p.copy() for p in planes_c)
    no_fire = system.outputs[0].range[0] * 0.5 + system.outputs[0].range[1] * 0.5
    if system.no_fire == "nan":
        no_fire = np.nan
    elif system.no_fire != "midpoint":
        no_fire = float(system.no_fire)
    # the abs form's float64 sums leave about 1e-15 of the largest denominator where the
    # exact one is 0 (no rule fires), a bound of which G's largest strengths give
    top = G.max(axis=0)
    floor = 1e-12 * max(float(top @ (np.abs(den_r).sum(axis=(1, 2)) + np.abs(base_b))), 1e-30)
    first = planes[score_idx[0]]
    over = bool(over and u == 1 and first.dtype == np.float32 and first.flags.c_contiguous
                and first.flags.writeable
                and not any(np.may_share_memory(first, p) for p in planes_c[1:]))
    out = planes_c[0] if over else empty_volume((D, n), np.float32)
    by_knot = tuple(np.ascontiguousarray(knot_table[:, j], dtype) for j in range(M))
    _rated_volume(planes_c, lo, hi, by_knot, np.ascontiguousarray(G), num_r, den_r,
                  np.stack([base_a, base_b], axis=1), nan, const_den, system.defuzz == "wtaver",
                  np.array([0.0, np.nan, no_fire], dtype), floor, over, out)
    return out.reshape((D,) + tuple(region))
