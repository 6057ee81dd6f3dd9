"""Built-in refiners: left-right check, median, hole filling, colour-weighted median, robust
plane fit per segment."""
from __future__ import annotations

import cv2
import numpy as np
from numba import njit, prange
from scipy import ndimage

from fusionstereo import Param, ParameterError, Refiner, hookimpl
from fusionstereo.matching.support import by_label


@njit(cache=True, nogil=True, parallel=True)
def _lr_checked(dl, dr, threshold, out):
    # no branch per pixel: a NaN disparity lands nowhere (every comparison with NaN is
    # false) and a NaN right value fails the distance test, so one select decides; with
    # the tests nested, 1.3 x the time on random maps. No row views either: a view is an
    # alias, and numba then gives the loop no noalias arguments (1.5 to 1.8 x the time)
    H, W = dl.shape
    t = np.float32(threshold)
    for y in prange(H):
        for x in range(W):
            v = dl[y, x]
            xr = np.rint(np.float64(x) - np.float64(v))
            inside = (xr >= 0.0) & (xr < W)
            back = dr[y, np.int64(xr) if inside else 0]
            out[y, x] = v if inside & (abs(back - v) <= t) else np.float32(np.nan)


def lr_checked(dl: np.ndarray, dr: np.ndarray, threshold: float) -> np.ndarray:
    """``dl`` where the right map confirms it within ``threshold``, NaN elsewhere.

    Left x with disparity d lands on right x - d (rounded half to even); a pixel landing
    outside the right image, or on an unknown right disparity, is not confirmed.
    dl, dr: H x W float32, NaN unknown; returns H x W float32.
    """
    out = np.empty(dl.shape, np.float32)
    _lr_checked(np.ascontiguousarray(dl, np.float32), np.ascontiguousarray(dr, np.float32),
                float(threshold), out)
    return out


def lr_consistent(dl: np.ndarray, dr: np.ndarray, threshold: float) -> np.ndarray:
    """Mask (H x W bool) of the left pixels whose disparity ``lr_checked`` keeps."""
    return ~np.isnan(lr_checked(dl, dr, threshold))


class LRCheck(Refiner):
    """Left-right consistency: unknown where the right view's own match disagrees."""

    name = "lr-check"
    summary = "left-right consistency check; inconsistent pixels become unknown"
    needs_right = True
    parameters = {"threshold": Param(float, 1.0, "largest |d_L - d_R| kept, pixels", min=0.0)}

    def refine(self, disparity, context):
        # one pass: a mask, then a copy and a masked store, took 1.4 x as long
        return lr_checked(disparity, context.right_disparity(), self.threshold)


@njit(cache=True)
def _fill_rows(d, background):
    H, W = d.shape
    out = d.copy()
    left = np.empty(W, np.float32)
    right = np.empty(W, np.float32)
    for y in range(H):
        last = np.nan
        for x in range(W):
            if not np.isnan(d[y, x]):
                last = d[y, x]
            left[x] = last
        last = np.nan
        for x in range(W - 1, -1, -1):
            if not np.isnan(d[y, x]):
                last = d[y, x]
            right[x] = last
        for x in range(W):
            if np.isnan(d[y, x]):
                a, b = left[x], right[x]
                if np.isnan(a):
                    out[y, x] = b
                elif np.isnan(b):
                    out[y, x] = a
                elif background:
                    out[y, x] = min(a, b)
                else:
                    out[y, x] = max(a, b)
    return out


def fill_holes(d: np.ndarray, background: bool = True) -> np.ndarray:
    """Each unknown pixel takes the smaller (background) of the nearest known values to its
    left and right in the row; rows with nothing known take the column's fill."""
    out = _fill_rows(np.ascontiguousarray(d, np.float32), background)
    if np.isnan(out).any():
        out = _fill_rows(np.ascontiguousarray(out.T), background).T.copy()
    return out


class HoleFill(Refiner):
    """Fill unknown pixels along the row from the nearest known ones (background first)."""

    name = "hole-fill"
    summary = "fill unknown pixels from the nearest known ones in the row"
    parameters = {
        "prefer": Param(str, "background", "which neighbour wins: 'background' (smaller "
                        "disparity, right for occlusions) or 'foreground'",
                        choices=("background", "foreground")),
    }

    def refine(self, disparity, context):
        return fill_holes(disparity, self.prefer == "background")


class Median(Refiner):
    """Median filter over a size x size window; unknown pixels stay unknown."""

    name = "median"
    summary = "median filter; unknown pixels stay unknown and do not vote"
    parameters = {"size": Param(int, 5, "window side in pixels (odd)", min=1, max=31)}

    def refine(self, disparity, context):
        if self.size % 2 == 0:
            raise ParameterError(f"refiner 'median': size={self.size} must be odd")
        unknown = np.isnan(disparity)
        filled = fill_holes(disparity) if unknown.any() else disparity
        filled = np.nan_to_num(filled, nan=0.0).astype(np.float32)
        if self.size <= 5:
            out = cv2.medianBlur(filled, self.size)
        else:
            out = ndimage.median_filter(filled, size=self.size, mode="nearest")
        out[unknown] = np.nan
        return out


@njit(cache=True, nogil=True, inline="always")
def _median_at(y, x, bins, colour, radius, stride, wcolour, wspace, dmin, hist, out):
    """out[y, x] = the weighted median of the votes of pixel (y, x)'s window; hist (one
    float32 per bin) is zero on entry and on return."""
    H, W = bins.shape
    total = np.float32(0.0)
    c0, c1, c2 = np.int32(colour[y, x, 0]), np.int32(colour[y, x, 1]), np.int32(colour[y, x, 2])
    ylo = y - radius + ((max(0, y - radius) - (y - radius) + stride - 1) // stride) * stride
    xlo = x - radius + ((max(0, x - radius) - (x - radius) + stride - 1) // stride) * stride
    yhi, xhi = min(H, y + radius + 1), min(W, x + radius + 1)
    own = bins[y, x]
    if own >= 0 and radius % stride == 0:
        # the pixel votes for itself with weight 1 x its space weight, so the total is
        # positive; where every vote is for the same bin the median is that bin whatever
        # the weights, which a look at the bins alone tells (most windows, after a fit)
        uniform = True
        for yy in range(ylo, yhi, stride):
            uy = np.uint64(yy)
            for xx in range(xlo, xhi, stride):
                b = bins[uy, np.uint64(xx)]
                if b >= 0 and b != own:
                    uniform = False
                    break
            if not uniform:
                break
        if uniform:
            out[y, x] = own + dmin
            return
    # the bins voted for span [lo, hi]: only they are summed and cleared, so the cost
    # does not grow with the disparity range
    lo, hi = hist.size, -1
    for yy in range(ylo, yhi, stride):
        # unsigned indices into the whole arrays: three views per window row, and numba's
        # test of each signed index for a negative value, cost half as much again as the
        # votes themselves
        uy, us = np.uint64(yy), np.uint64(yy - y + radius)
        for xx in range(xlo, xhi, stride):
            ux = np.uint64(xx)
            b = bins[uy, ux]
            if b >= 0:
                dist = (abs(c0 - np.int32(colour[uy, ux, 0]))
                        + abs(c1 - np.int32(colour[uy, ux, 1]))
                        + abs(c2 - np.int32(colour[uy, ux, 2])))
                w = wcolour[dist] * wspace[us, np.uint64(xx - x + radius)]
                hist[b] += w
                total += w
                lo = min(lo, b)
                hi = max(hi, b)
    if hi < 0:
        return
    if total > 0.0:
        half = np.float32(0.5) * total
        acc = np.float32(0.0)
        for k in range(lo, hi + 1):
            acc += hist[k]
            if acc >= half:
                out[y, x] = k + dmin
                break
    hist[lo:hi + 1] = 0.0


@njit(cache=True, nogil=True, parallel=True)
def _weighted_median(bins, nbins, todo, colour, radius, stride, wcolour, wspace, dmin, out):
    """At each ``todo`` pixel, the weighted median of the disparity bins of its window (every
    ``stride``-th row and column): pixel q votes for bins[q] (-1: no vote) with weight
    wcolour[L1 distance of the 8-bit colours] * wspace[offset]. colour: H x W x 3 uint8.

    The todo pixels gather where the views occlude, often in one half of the image, so the
    rows go to the threads interleaved (row y to task y mod tasks), not in two halves."""
    H, W = bins.shape
    tasks = min(H, 64)
    for t in prange(tasks):
        hist = np.zeros(nbins, np.float32)
        for y in range(t, H, tasks):
            for x in range(W):
                if todo[y, x]:
                    _median_at(y, x, bins, colour, radius, stride, wcolour, wspace, dmin,
                               hist, out)


def weighted_median(d: np.ndarray, image: np.ndarray, todo: np.ndarray, radius: int,
                    sigma_colour: float, sigma_space: float, stride: int = 1) -> np.ndarray:
    """Colour-weighted median of ``d`` (H x W, NaN unknown) at the ``todo`` pixels.

    A window pixel q (every ``stride``-th row and column of the (2 radius + 1)^2 window)
    votes for its disparity, rounded to whole pixels, with weight
    exp(-|I(p) - I(q)|_1 / sigma_colour - |p - q| / sigma_space): colours compared at 8-bit
    precision, in [0, 1] units summed over channels; distance in pixels. Pixels without a
    known vote keep their value.
    """
    known = d[np.isfinite(d)]
    if known.size == 0 or not todo.any():
        return d.copy()
    dmin = int(np.floor(known.min()))
    nbins = int(np.ceil(known.max())) - dmin + 1
    bins = np.where(np.isfinite(d), np.clip(np.rint(np.nan_to_num(d)) - dmin, 0, nbins - 1), -1)
    colour = np.zeros(image.shape[:2] + (3,), np.uint8)     # grey: one channel, two zeros
    img = image if image.ndim == 3 else image[..., None]
    colour[..., :img.shape[2]] = np.rint(np.clip(img[..., :3], 0.0, 1.0) * 255)
    yy, xx = np.mgrid[-radius:radius + 1, -radius:radius + 1]
    wspace = np.exp(-np.hypot(yy, xx) / sigma_space).astype(np.float32)
    # the colour weight from a table over the integer L1 distance of 8-bit colours
    wcolour = np.exp(-np.arange(3 * 255 + 1) / 255.0 / sigma_colour).astype(np.float32)
    out = np.ascontiguousarray(d, np.float32).copy()
    _weighted_median(bins.astype(np.int16), nbins, np.ascontiguousarray(todo), colour, radius,
                     stride, wcolour, wspace, dmin, out)
    return out


class WeightedMedian(Refiner):
    """Colour-weighted median of the disparities around each pixel (joint weighted median, as
    in the post-processing of cost-volume filtering, Rhemann et al. CVPR 2011).

    With ``only_unknown`` (the default) it fills: unknown pixels first take the background
    row fill of ``hole-fill``, then the weighted median of their window, so a hole takes the
    disparity of the nearby pixels that look like it rather than of whatever lies along its
    row; known pixels keep their values. Otherwise every pixel is filtered.
    """

    name = "weighted-median"
    summary = "fill unknown pixels (or filter all) by a colour-weighted median of their window"
    parameters = {
        "radius": Param(int, 20, "window radius (side 2 r + 1), pixels", min=1, max=64),
        "sigma_colour": Param(float, 0.05, "colour distance (L1 over channels, in [0, 1] units) "
                              "at which a vote's weight falls by 1/e", min=1e-6),
        "sigma_space": Param(float, 20.0, "distance (pixels) at which a vote's weight falls "
                             "by 1/e", min=1e-6),
        "only_unknown": Param(bool, True, "fill unknown pixels only (after a background row "
                              "fill); false filters every pixel"),
        "stride": Param(int, 1, "votes from every stride-th row and column of the window (2: "
                        "a quarter of the work, for wide windows)", min=1, max=8),
    }

    def refine(self, disparity, context):
        unknown = np.isnan(disparity)
        if self.only_unknown:
            todo, d = unknown, fill_holes(disparity)
        else:
            todo, d = np.ones(disparity.shape, bool), disparity
        return weighted_median(d, context.pair.left, todo, self.radius, self.sigma_colour,
                               self.sigma_space, self.stride)


LCG_A = np.uint64(6364136223846793005)      # Knuth's MMIX generator, 64-bit state
LCG_C = np.uint64(1442695040888963407)


@njit(cache=True, nogil=True)
def lcg_jump(n):
    """(A, C) such that A s + C (mod 2^64) is the generator's state n steps after s, by
    squaring (Brown, "Random number generation with arbitrary strides", 1994)."""
    A, C = np.uint64(1), np.uint64(0)
    ma, mc = LCG_A, LCG_C
    while n > 0:
        if n & 1:
            A = A * ma
            C = C * ma + mc
        mc = (ma + np.uint64(1)) * mc
        ma = ma * ma
        n >>= 1
    return A, C


@njit(cache=True, nogil=True, parallel=True)
def _plane_fit(disp, n, order, starts, iters, thresh, min_frac, seed, confidence=1.0):
    """RANSAC plane d = a x + b y + c per segment, refit by least squares on the inliers.

    Segments run in parallel. One generator serves them all in segment order, three draws
    per hypothesis, so each segment starts from the state the sequential loop would reach
    there (a jump ahead over the fitted segments before it): the planes do not depend on
    the number of threads.

    A segment stops after N = log(1 - confidence) / log(1 - w^3) hypotheses (at most
    ``iters``), w the best inlier fraction so far: the chance that none of N samples was
    three inliers is then below 1 - confidence (Fischler and Bolles 1981;
    Hartley and Zisserman, section 4.7.1). ``confidence`` 1: all ``iters`` hypotheses, unless
    one has every known pixel as an inlier (a later one replaces the best only with more).
    Each segment's generator still starts where ``iters`` draws of those before would leave
    it, so a segment's plane does not depend on how early the others stopped.

    Returns (n, 5): a, b, c, inlier fraction, hypotheses drawn (0 where no plane was fitted).
    """
    W = disp.shape[1]
    planes = np.zeros((n, 5))
    known = np.zeros(n, np.int64)
    flat = disp.reshape(-1)
    for s in prange(n):
        c = 0
        for j in range(starts[s], starts[s + 1]):
            if not np.isnan(flat[order[j]]):
                c += 1
        known[s] = c
    log_miss = np.log(1.0 - confidence) if confidence < 1.0 else -np.inf
    first = np.empty(n, np.uint64)
    A, C = lcg_jump(3 * iters)
    state = np.uint64(seed * 2654435761 + 1)
    for s in range(n):
        first[s] = state
        m = starts[s + 1] - starts[s]
        if m >= 3 and known[s] >= 3 and known[s] >= min_frac * m:
            state = A * state + C
    for s in prange(n):
        a0, a1 = starts[s], starts[s + 1]
        m, k = a1 - a0, known[s]
        if m < 3 or k < 3 or k < min_frac * m:
            continue
        state = first[s]
        xs = np.empty(k)
        ys = np.empty(k)
        ds = np.empty(k)
        i = 0
        for j in range(a0, a1):
            p = order[j]
            v = flat[p]
            if not np.isnan(v):
                y = p // W
                xs[i], ys[i], ds[i] = p - y * W, y, v
                i += 1
        best_in, ba, bb, bc = -1, 0.0, 0.0, 0.0
        need = iters
        done = 0
        while done < need:
            done += 1
            state = state * LCG_A + LCG_C
            i0 = np.int64((state >> np.uint64(33)) % np.uint64(k))
            state = state * LCG_A + LCG_C
            i1 = np.int64((state >> np.uint64(33)) % np.uint64(k))
            state = state * LCG_A + LCG_C
            i2 = np.int64((state >> np.uint64(33)) % np.uint64(k))
            x1, y1, d1 = xs[i0], ys[i0], ds[i0]
            x2, y2, d2 = xs[i1], ys[i1], ds[i1]
            x3, y3, d3 = xs[i2], ys[i2], ds[i2]
            det = (x2 - x1) * (y3 - y1) - (x3 - x1) * (y2 - y1)
            if abs(det) < 1e-9:
                a, b, c = 0.0, 0.0, d1  # degenerate sample: try the fronto-parallel plane
            else:
                a = ((d2 - d1) * (y3 - y1) - (d3 - d1) * (y2 - y1)) / det
                b = ((x2 - x1) * (d3 - d1) - (x3 - x1) * (d2 - d1)) / det
                c = d1 - a * x1 - b * y1
            cnt = 0
            for j in range(k):
                if abs(a * xs[j] + b * ys[j] + c - ds[j]) <= thresh:
                    cnt += 1
            if cnt > best_in:
                best_in, ba, bb, bc = cnt, a, b, c
                w3 = (cnt / k) ** 3
                if w3 >= 1.0:
                    need = 0
                elif w3 > 0.0 and log_miss > -np.inf:
                    # log1p: 1 - w^3 rounds to 1 for a small w; the bound taken in floats,
                    # where the count can exceed an int64
                    need = np.int64(min(np.float64(iters), np.ceil(log_miss / np.log1p(-w3))))
        # least squares on the inliers of the best hypothesis, in coordinates from the
        # segment's first known pixel (the normal equations are then well conditioned)
        xr, yr = xs[0], ys[0]
        sxx = sxy = sx = syy = sy = s1 = sxd = syd = sd = 0.0
        for j in range(k):
            if abs(ba * xs[j] + bb * ys[j] + bc - ds[j]) <= thresh:
                x, y, v = xs[j] - xr, ys[j] - yr, ds[j]
                sxx += x * x
                sxy += x * y
                sx += x
                syy += y * y
                sy += y
                s1 += 1.0
                sxd += x * v
                syd += y * v
                sd += v
        # the symmetric 3 x 3 system by Cramer's rule: a LAPACK call per segment cost more
        # than the rest of a segment's fit on small segments
        m00 = syy * s1 - sy * sy
        m01 = sxy * s1 - sy * sx
        m02 = sxy * sy - syy * sx
        det = sxx * m00 - sxy * m01 + sx * m02
        if abs(det) > 1e-6:
            ba = (sxd * m00 - sxy * (syd * s1 - sy * sd) + sx * (syd * sy - syy * sd)) / det
            bb = (sxx * (syd * s1 - sy * sd) - sxd * m01 + sx * (sxy * sd - syd * sx)) / det
            c0 = (sxx * (syy * sd - syd * sy) - sxy * (sxy * sd - syd * sx) + sxd * m02) / det
            bc = c0 - ba * xr - bb * yr
        planes[s, 0], planes[s, 1], planes[s, 2] = ba, bb, bc
        planes[s, 3] = best_in / m
        planes[s, 4] = done
    return planes


@njit(cache=True, nogil=True, parallel=True)
def _apply_planes(disp, labels, planes, min_inliers, thresh, replace_all):
    """disp with each pixel of a segment whose plane has ``min_inliers`` taking the plane's
    value (float32), where ``replace_all``, the pixel is unknown or it lies beyond ``thresh``."""
    H, W = disp.shape
    out = disp.copy()
    t = np.float32(thresh)
    for y in prange(H):
        for x in range(W):
            s = labels[y, x]
            if not planes[s, 3] >= min_inliers:
                continue
            fit = np.float32(planes[s, 0] * x + planes[s, 1] * y + planes[s, 2])
            v = disp[y, x]
            if replace_all or np.isnan(v) or abs(v - fit) > t:
                out[y, x] = fit
    return out


class PlaneFit(Refiner):
    """Robust plane per segment (RANSAC, seeded, then least squares on the inliers).

    A segment with at least ``min_known`` of its pixels known and ``min_inliers`` of them
    within ``threshold`` of the plane gets the plane's values: everywhere with
    ``replace='all'``, only at unknown and outlying pixels with ``replace='outliers'``.
    Needs a segmenter in the pipeline.
    """

    name = "plane-fit"
    summary = "robust (RANSAC) plane per segment replaces outliers or the whole segment"
    parameters = {
        "threshold": Param(float, 1.0, "inlier distance to the plane, pixels", min=0.0),
        "iterations": Param(int, 100, "RANSAC hypotheses per segment, at most", min=1),
        "confidence": Param(float, 1.0, "stop a segment's hypotheses once, by its best inlier "
                            "fraction so far, a sample of three inliers has been drawn with "
                            "this probability (0.99 is usual); 1: all iterations, unless a plane "
                            "already has every known pixel as an inlier", min=0.0, max=1.0),
        "min_known": Param(float, 0.3, "least fraction of known pixels to fit", min=0.0,
                           max=1.0),
        "min_inliers": Param(float, 0.5, "least inlier fraction to apply the plane", min=0.0,
                             max=1.0),
        "replace": Param(str, "outliers", "'outliers' (and unknown) or 'all'",
                         choices=("outliers", "all")),
    }

    def refine(self, disparity, context):
        seg = context.segmentation
        if seg is None:
            raise ParameterError("refiner 'plane-fit' needs a segmenter in the pipeline")
        order, starts = by_label(seg.labels, seg.n)
        disp = np.ascontiguousarray(disparity, np.float32)
        planes = _plane_fit(disp, seg.n, order, starts, self.iterations, self.threshold,
                            self.min_known, context.seed, self.confidence)
        return _apply_planes(disp, seg.labels, planes, self.min_inliers, self.threshold,
                             self.replace == "all")


@hookimpl
def register_refiners(register):
    for cls in (LRCheck, Median, HoleFill, WeightedMedian, PlaneFit):
        register(cls)
