"""Semi-global matching (Hirschmueller, PAMI 2008) as a selector on a fused score volume.

The volume of similarities (D x H x W) becomes 8-bit costs, disparity fastest in memory
(H x W x D), as SGM implementations store them: cost = round((1 - similarity) * 255), NaN
costing 255. Path costs are int16 (below 255 + p2) and their sum over the paths uint16, so a
6-megapixel pair with 256 disparities needs about 4.5 GB. The loops over disparities are
contiguous and vectorise; blocks of rows run in parallel for the horizontal paths, and the
downward and upward sweeps side by side for the vertical and diagonal ones.

The right view's disparities come from the same sums (Hirschmueller's section 3.4): right
pixel x matches left pixel x + d, so its disparity is the d that minimises S(x + d, d).
"""
from __future__ import annotations

import numpy as np

from fusionstereo import Param, ParameterError, Selector, empty_volume
from fusionstereo.matching.jit import njit, prange

from .paths import WRAP, path_start, path_step, path_step3
from .wta import best_of

COST_SCALE = 255           # the cost of similarity 0 (and of an undefined score)
PAD = np.int16(30000)      # pads the path costs beyond the disparity range (they stay < 400)
LANES = 32                 # int16 entries in the two 256-bit registers of a vectorised step


def padded(n: int) -> int:
    """The disparities held per pixel for ``n``: the next multiple of LANES unless ``n`` is
    0 to 2 past one. LLVM vectorises the loops over disparities two registers (32 entries)
    per iteration and leaves the remainder to scalar code, which costs as much as the vector
    part; a remainder of 0 to 2 entries is cheaper than padding.

    The entries beyond ``n`` are disparities that cost COST_SCALE, the most a cost can be,
    at every pixel, and they change no path cost of a real one: along a path, an entry
    whose cost is never below its neighbour's keeps a path cost never below its
    neighbour's (by induction over the steps: it starts at C and each step adds the same or
    a larger minimum), so it never wins the neighbour's min(p[d +- 1] + p1) nor lowers
    min(p). Only the real entries are read from the sums."""
    r = n % LANES
    return n if r < 3 else n + LANES - r


@njit(cache=True, nogil=True, parallel=True)
def quantise_costs(sim, scale, out):
    """sim (D x H x W float32, NaN undefined) -> out (H x W x Dp uint8, Dp >= D) costs,
    COST_SCALE beyond D; returns the H x W mask of pixels with at least one defined score.

    A row is quantised plane by plane into a D x W tile (contiguous, so it vectorises), then
    transposed in blocks of columns that stay in the first-level cache: writing the H x W x D
    layout straight from the D x H x W one would stride by D on every store."""
    D, H, W = sim.shape
    Dp = out.shape[2]
    defined = np.zeros((H, W), np.bool_)
    BLOCK = 32
    for y in prange(H):
        tile = np.empty((D, W), np.uint8)
        dy = defined[y]
        for d in range(D):
            s, t = sim[d, y], tile[d]
            for x in range(W):
                v = s[x]
                ok = v == v
                dy[x] |= ok
                c = (1.0 - min(max(v, 0.0), 1.0)) * scale + 0.5
                t[x] = np.uint8(c) if ok else np.uint8(scale)
        row = out[y]
        for x0 in range(0, W, BLOCK):
            x1 = min(W, x0 + BLOCK)
            for x in range(x0, x1):
                o = row[x]
                for d in range(D):
                    o[d] = tile[d, x]
                for d in range(D, Dp):
                    o[d] = np.uint8(scale)
    return defined


@njit(cache=True, nogil=True, inline="always")
def _row_sweep(C, S, y0, y1, Ba, Bb, low, x0, step, p1, p2):
    """The paths along rows y0..y1 from column x0 in direction ``step``, the rows side by
    side; the i-th column's path costs go to Ba (i even) or Bb (i odd). low: each row's
    minimum of its last path costs."""
    W, D = C.shape[1:]
    for y in range(y0, y1):
        low[y - y0] = path_start(C, y, x0, D, Ba, y - y0, 0, S, y, WRAP)
    x = x0
    for i in range(1, W):
        x += step
        if i % 2 == 1:
            for y in range(y0, y1):
                low[y - y0] = path_step(C, y, x, D, Ba, y - y0, 0, Bb, y - y0, 0, p1, p2,
                                         low[y - y0], S, y, WRAP)
        else:
            for y in range(y0, y1):
                low[y - y0] = path_step(C, y, x, D, Bb, y - y0, 0, Ba, y - y0, 0, p1, p2,
                                         low[y - y0], S, y, WRAP)


@njit(cache=True, nogil=True, parallel=True)
def horizontal_paths(C, S, p1, p2):
    """S = the left-to-right plus the right-to-left path costs (S is overwritten).

    A path along a row is a chain of dependent steps; a thread walks BLOCK rows side by side
    so that their independent chains overlap in the processor. The two buffers of path costs
    take turns by the column's parity, never swapped and no view made: numba gives the loop
    noalias arguments only where its body makes no alias of an array (a swap, a view or a
    tuple of arrays is one). Four rows, so that their sums stay in a core's second-level
    cache until the sweep back reads them."""
    H, W, D = C.shape
    BLOCK = 4
    for b in prange((H + BLOCK - 1) // BLOCK):
        y0 = b * BLOCK
        y1 = min(H, y0 + BLOCK)
        Ba = np.full((BLOCK, 1, D + 2), PAD, np.int16)
        Bb = np.full((BLOCK, 1, D + 2), PAD, np.int16)
        low = np.empty(BLOCK, np.int16)
        for y in range(y0, y1):
            for x in range(W):
                for d in range(D):
                    S[y, x, d] = 0
        _row_sweep(C, S, y0, y1, Ba, Bb, low, 0, 1, p1, p2)
        _row_sweep(C, S, y0, y1, Ba, Bb, low, W - 1, -1, p1, p2)


@njit(cache=True, nogil=True, inline="always")
def _row_of_paths(C, S, y, first, prev, cur, lows, lowc, k0, dirs, p1, p2):
    """One row of a sweep's vertical and diagonal paths: for each pixel, the paths coming from
    the previous row (pixels x + dirs[k] of ``prev[k0 + k]``, whose minima are
    ``lows[k0 + k]``; this row's go to ``cur`` and ``lowc``). With the three directions
    (dirs -1, 0, 1), the pixels away from the row's ends take all three in one step, in a
    loop of their own that has no test for the ends."""
    W = C.shape[1]
    if dirs.size == 3 and not first and W > 2:
        _edge_paths(C, S, y, 0, prev, cur, lows, lowc, k0, dirs, p1, p2, False)
        for x in range(1, W - 1):
            lowc[k0, x], lowc[k0 + 1, x], lowc[k0 + 2, x] = path_step3(
                C, y, x, C.shape[2], prev, cur, k0, p1, p2,
                lows[k0, x - 1], lows[k0 + 1, x], lows[k0 + 2, x + 1], S, y, WRAP)
        _edge_paths(C, S, y, W - 1, prev, cur, lows, lowc, k0, dirs, p1, p2, False)
        return
    for x in range(W):
        _edge_paths(C, S, y, x, prev, cur, lows, lowc, k0, dirs, p1, p2, first)


@njit(cache=True, nogil=True, inline="always")
def _edge_paths(C, S, y, x, prev, cur, lows, lowc, k0, dirs, p1, p2, first):
    """The paths into (y, x) one by one: at a row's ends, in a sweep's first row, and with
    one direction only."""
    W, D = C.shape[1:]
    for k in range(dirs.size):
        xp = x + dirs[k]
        if first or xp < 0 or xp >= W:
            lowc[k0 + k, x] = path_start(C, y, x, D, cur, k0 + k, x, S, y, WRAP)
        else:
            lowc[k0 + k, x] = path_step(C, y, x, D, prev, k0 + k, xp, cur, k0 + k, x, p1, p2,
                                        lows[k0 + k, xp], S, y, WRAP)


@njit(cache=True, nogil=True, parallel=True)
def vertical_paths(C, S, p1, p2, dirs):
    """Add the paths that come from the rows above and from the rows below, one per entry of
    ``dirs`` each way: -1 from the upper (lower) left, 0 straight, 1 from the upper (lower)
    right.

    The downward and the upward sweep run side by side, one a thread, each over whole rows:
    first the downward sweep's upper rows [0, a) with the upward sweep's lower rows [a, H),
    then the rest of each, so that the two never add into the same row at once: two parallel
    launches per call, not one per row. A sweep's two buffers of path costs take turns by
    the row's parity, never swapped (a swap is an alias, as in horizontal_paths)."""
    H, W, D = C.shape
    K = dirs.size
    # entries [0, K): the downward sweep's; [K, 2K): the upward sweep's
    Ba = np.full((2 * K, W, D + 2), PAD, np.int16)
    Bb = np.full((2 * K, W, D + 2), PAD, np.int16)
    La = np.empty((2 * K, W), np.int16)
    Lb = np.empty((2 * K, W), np.int16)
    a = H // 2
    for phase in range(2):
        for s in prange(2):
            k0 = s * K
            n = a if s == 0 else H - a
            i0, i1 = (0, n) if phase == 0 else (n, H)
            for i in range(i0, i1):
                y = i if s == 0 else H - 1 - i
                if i % 2 == 0:
                    _row_of_paths(C, S, y, i == 0, Bb, Ba, Lb, La, k0, dirs, p1, p2)
                else:
                    _row_of_paths(C, S, y, i == 0, Ba, Bb, La, Lb, k0, dirs, p1, p2)


@njit(cache=True, nogil=True, inline="always")
def _first_least(s, n):
    """(the least of the uint16 sums s[:n], the first index at it), n < 2^16, by one minimum
    of the sums packed above their index, uint32(sum) * 65536 + index, which vectorises
    where a minimum and a scan for it would not. Each step is
    cast back to uint32: numba widens integer arithmetic to 64 bits, and LLVM then compared
    four keys a register, not eight."""
    key = np.uint32(0xFFFFFFFF)
    for i in range(n):
        key = np.uint32(min(key, np.uint32(np.uint32(s[i]) * np.uint32(65536) + np.uint32(i))))
    return np.uint16(key >> np.uint32(16)), np.int64(key & np.uint32(0xFFFF))


@njit(cache=True, nogil=True, parallel=True)
def winners(S, ds, defined, ratio, diagonal, unique=False):
    """Left disparities argmin_d S(x, d) (ties: the smaller disparity), NaN where nothing is
    defined or where the best sum does not beat every sum more than one disparity away by
    ``ratio`` (best * (1 + ratio) < second best, as OpenCV's uniquenessRatio; 0: no test);
    the winner's sum and its neighbours' (3 x H x W, for sub-pixel refinement); with
    ``diagonal``, right disparities argmin_d S(x + d, d) (Hirschmueller's section 3.4); the
    uniqueness 1 - best / second best of every defined pixel (H x W, 0 elsewhere: the
    confidence of the winner, computed with ``unique`` or a ratio test).
    S: H x W x Dp uint16 (the packed minimum below needs sums under 2^16), its first ds.size
    entries read."""
    H, W = S.shape[:2]
    D = ds.size
    left = np.full((H, W), np.nan, np.float32)
    right = np.full((H, W), np.nan, np.float32)
    around = np.full((3, H, W), np.nan, np.float32)
    uniqueness = np.zeros((H, W), np.float32)
    for y in prange(H):
        kept = np.empty(D + 2, np.uint16)
        for x in range(W):
            if not defined[y, x]:
                continue
            s = S[y, x]
            best, arg = _first_least(s, D)
            if ratio > 0 or unique:
                # the sums copied with the winner and its neighbours overwritten, then one
                # plain minimum: a select per entry in the loop (the winner's neighbours
                # masked by index) ran at scalar speed, 3 x this; two loops over the ranges
                # either side of them ran mostly in scalar tails
                for d in range(D):
                    kept[d + 1] = s[d]
                kept[arg] = kept[arg + 1] = kept[arg + 2] = np.uint16(65535)
                second = np.uint16(65535)
                for d in range(D):
                    second = min(second, kept[d + 1])
                if unique:
                    uniqueness[y, x] = 1.0 - np.float64(best) / max(np.float64(second), 1.0)
                if ratio > 0 and not np.float64(best) * (1.0 + ratio) < np.float64(second):
                    continue
            left[y, x] = ds[arg]
            around[1, y, x] = best
            if 0 < arg < D - 1:
                around[0, y, x] = s[arg - 1]
                around[2, y, x] = s[arg + 1]
        if diagonal:
            for xr in range(W):
                top, arg = np.int64(1 << 40), -1
                for i in range(D):
                    x = xr + ds[i]
                    if x < 0 or x >= W or not defined[y, x]:
                        continue
                    v = np.int64(S[y, x, i])
                    if v < top:
                        top, arg = v, i
                if arg >= 0:
                    right[y, xr] = ds[arg]
    return left, right, around, uniqueness


@njit(cache=True, nogil=True, parallel=True)
def shear_to_right(C, ds, scale):
    """Turn the left view's costs into the right view's, in place: right pixel x at disparity
    d is left pixel x + d (cost ``scale`` where that falls outside the image); entries
    beyond ds.size are left as they are."""
    H, W = C.shape[:2]
    D = ds.size
    for y in prange(H):
        row = C[y].copy()
        out = C[y]
        for x in range(W):
            o = out[x]
            for i in range(D):
                xl = x + ds[i]
                o[i] = row[xl, i] if 0 <= xl < W else scale


def path_sums(C: np.ndarray, P1, P2, paths: int, S: np.ndarray | None = None) -> np.ndarray:
    """The sum over the paths of SGM path costs (H x W x D uint16) of costs C (uint8), into
    ``S`` when given."""
    S = empty_volume(C.shape, np.uint16) if S is None else S
    horizontal_paths(C, S, P1, P2)
    dirs = np.array([-1, 0, 1] if paths == 8 else [0], np.int64)
    vertical_paths(C, S, P1, P2, dirs)
    return S


def penalties(p1: float, p2: float):
    """p1, p2 in units of 1 - similarity -> int32 in units of the 8-bit costs (p2 >= p1)."""
    P1 = np.int16(round(p1 * COST_SCALE))
    return P1, np.int16(max(round(p2 * COST_SCALE), P1))


@njit(cache=True, nogil=True, parallel=True)
def _right_winners(SR, ds, width, packed):
    H, W = SR.shape[:2]
    D = ds.size
    out = np.full((H, W), np.nan, np.float32)
    for y in prange(H):
        for x in range(W):
            lo, hi = 0, D
            while lo < D and x + ds[lo] < 0:
                lo += 1
            while hi > lo and x + ds[hi - 1] >= width:
                hi -= 1
            if hi <= lo:
                continue
            s = SR[y, x, lo:hi]
            if packed:
                arg = _first_least(s, hi - lo)[1]
            else:
                best = s[0]
                for i in range(hi - lo):
                    best = min(best, s[i])
                arg = 0
                while s[arg] != best:
                    arg += 1
            out[y, x] = ds[lo + arg]
    return out


def right_winners(SR: np.ndarray, ds: np.ndarray, width: int) -> np.ndarray:
    """Right-view disparities argmin_d SR(x, d) (ties: the smaller disparity), over the d whose
    left pixel x + d exists: ds increases, so they are one run [lo, hi) of entries, and the
    minimum is found over it without a test per entry (which stops the loop vectorising).

    SR: H x W x D' (D' >= ds.size) sums; uint16 sums (SGM's) take one minimum of the sums
    packed above their index, as ``winners`` does (0.38 to 0.54 of a minimum and then a scan
    for it), other types (a float volume's negated scores) the minimum and the scan.
    Returns H x W float32, NaN where no left pixel exists."""
    return _right_winners(SR, ds, width, SR.dtype == np.uint16)


def subpixel(left, around, ds):
    """A parabola through the winner's cost and its neighbours', moving at most half a pixel."""
    lo, mid, hi = around
    with np.errstate(invalid="ignore", divide="ignore"):
        den = lo - 2 * mid + hi
        off = np.where(np.isfinite(den) & (den > 0), 0.5 * (lo - hi) / np.where(den > 0, den, 1), 0.0)
    return (left + np.clip(np.nan_to_num(off), -0.5, 0.5)).astype(np.float32)


class SGM(Selector):
    """Semi-global matching on one fused input (pixel mode): path costs along 4 or 8
    directions with penalty ``p1`` for disparity steps of 1 and ``p2`` for larger ones (in
    units of 1 - similarity), summed, then winner takes all. Pixels whose input is NaN at
    every disparity stay unknown. The extras hold the right view's disparities (``right``)
    read from the same sums, which the left-right check uses, and each pixel's uniqueness
    1 - best / second best sum (``uniqueness``), which the match's confidence uses."""

    name = "sgm"
    summary = "semi-global matching over a fused score volume, then winner takes all (pixel mode)"
    parameters = {
        "input": Param(str, None, "which fused input (default: the first)", nullable=True),
        "p1": Param(float, 0.03, "penalty of a 1-pixel disparity change", min=0.0),
        "p2": Param(float, 0.2, "penalty of a larger change (>= p1)", min=0.0),
        "paths": Param(int, 8, "4 or 8 directions", choices=(4, 8)),
        "subpixel": Param(bool, False, "parabola through the best three aggregated costs"),
        "uniqueness": Param(float, 0.0, "percent by which the best sum must beat the second "
                            "best (more than one disparity away); 0: no test", min=0.0),
        "right": Param(str, "aggregate", "the right view's disparities (for a left-right "
                       "check): 'aggregate' runs its own paths over the same costs, sheared; "
                       "'diagonal' reads the left's sums at x + d (cheaper, less strict)",
                       choices=("aggregate", "diagonal")),
    }

    @classmethod
    def validate_params(cls, params, where, registry):
        if params["p2"] < params["p1"]:
            raise ParameterError(f"{where}: p2 {params['p2']} must be >= p1 {params['p1']}")

    def _input(self, inputs):
        key = self.input or next(iter(inputs))
        if key not in inputs:
            raise ParameterError(f"selector 'sgm': no input {key!r}; inputs: {', '.join(inputs)}")
        v = inputs[key]
        if v.ndim != 3:
            raise ParameterError("selector 'sgm' needs pixel support (support.mode = 'pixels')")
        return v

    def select(self, inputs, disparities):
        v = self._input(inputs)
        return self.select_strips([(0, v.shape[1], inputs)], disparities, v.shape[1:])

    @staticmethod
    def volumes(shape, n_disparities, support) -> list:
        """The 8-bit costs and the 16-bit sums that ``select`` asks the scratch pool for."""
        H, W = shape
        return [((H, W, padded(n_disparities)), np.uint8), ((H, W, padded(n_disparities)), np.uint16)]

    def select_strips(self, strips, disparities, shape):
        """As ``select``, the input arriving as (y0, y1, inputs of rows y0..y1): only the
        8-bit costs of the whole pair are held, never its float volume."""
        ds = np.asarray(disparities, np.int64)
        H, W = shape
        C = empty_volume((H, W, padded(ds.size)), np.uint8)
        defined = np.empty((H, W), np.bool_)
        for y0, y1, inputs in strips:
            v = np.ascontiguousarray(self._input(inputs), np.float32)
            defined[y0:y1] = quantise_costs(v, COST_SCALE, C[y0:y1])
            del inputs, v           # before the next strip's volumes are made
        S = path_sums(C, *penalties(self.p1, self.p2), self.paths)
        left, right, around, unique = winners(S, ds, defined, self.uniqueness / 100.0,
                                              self.right == "diagonal", True)
        if self.subpixel:
            left = subpixel(left, around, ds)
        if self.right == "aggregate":
            # the right view's own paths over the same costs, sheared (into the left's buffers)
            shear_to_right(C, ds, COST_SCALE)
            right = right_winners(path_sums(C, *penalties(self.p1, self.p2), self.paths, S), ds,
                                  C.shape[1])
        return left, {"right": right, "uniqueness": unique}


__all__ = ["SGM", "best_of"]
