"""Aggregation of per-pixel terms over support regions, shared by every cost.

A cost computes, for one disparity d, K per-pixel terms of the left image (|L - R_d|, or L,
R_d and L*R_d). These kernels sum them over each segment (segment mode) or over a window
around each pixel, optionally cut to the pixel's segment by cross-shaped arms (pixel mode:
the union of the horizontal arms of the pixels on its vertical arm, Zhang et al. 2009).
Left pixel x pairs with right pixel x - d; columns where x - d falls outside the right image
are left out and counted, so a score is NaN where too little of its region lands inside.

Two ways in: :class:`Aggregator` ``.sum(terms, d)`` sums K x H x W term planes of one
disparity (the generic path of :class:`fusionstereo.TermCost`); the row helpers
(``hsum_cols``, ``hcount_cols``, ``vsum_cols``, ``scatter_row``) are numba functions that a
cost's own fused kernel calls row by row, so that no term plane is written to memory.
"""
from __future__ import annotations

import numpy as np
from .jit import njit, prange

from .buffers import empty_volume

LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)  # ITU-R BT.601
SEGMENTS, PIXELS = 0, 1   # mode codes the fused kernels take


def grey(img: np.ndarray) -> np.ndarray:
    """H x W x 3 -> H x W luma (BT.601 weights); H x W passes through. float32."""
    if img.ndim == 2:
        return np.ascontiguousarray(img, dtype=np.float32)
    # element by element, not a matrix product: BLAS rounds the vector body and the tail of
    # a row differently, so two equal pixels could get luma one ulp apart, and any order-based
    # cost (census, rank) would see a tie turn into a difference
    c = img.astype(np.float32, copy=False)
    return np.ascontiguousarray(c[..., 0] * LUMA[0] + c[..., 1] * LUMA[1] + c[..., 2] * LUMA[2])


def valid_columns(width: int, d: int) -> tuple[int, int]:
    """Left columns [x0, x1) whose match x - d lies inside the right image."""
    return max(0, d), min(width, width + d)


@njit(cache=True, nogil=True)
def by_label(labels, n):
    """Flat pixel indices grouped by label, raster order within a label (a counting sort:
    a stable argsort of the labels), and where each label's run starts (n + 1 entries)."""
    flat = labels.ravel()
    starts = np.zeros(n + 1, np.int64)
    for p in range(flat.size):
        starts[flat[p] + 1] += 1
    for s in range(n):
        starts[s + 1] += starts[s]
    pos = starts[:-1].copy()
    order = np.empty(flat.size, np.int64)
    for p in range(flat.size):
        lab = flat[p]
        order[pos[lab]] = p
        pos[lab] += 1
    return order, starts


@njit(cache=True, nogil=True)
def segment_sums(terms, labels, n, x0, x1):
    """Sum terms (K x H x W) over each of n segments, columns [x0, x1) only -> (K+1) x n.

    The last row counts the pixels summed.
    """
    K, H, W = terms.shape
    out = np.zeros((K + 1, n), np.float64)
    for y in range(H):
        for x in range(x0, x1):
            s = labels[y, x]
            out[K, s] += 1.0
            for k in range(K):
                out[k, s] += terms[k, y, x]
    return out


@njit(cache=True, nogil=True)
def cross_arms(labels, radius):
    """Arm lengths (left, right, up, down) per pixel: up to ``radius`` within the same label.

    Returns int8, 4 x H x W (``radius`` at most 127).
    """
    H, W = labels.shape
    arms = np.zeros((4, H, W), np.int8)
    for y in range(H):
        for x in range(W):
            lab = labels[y, x]
            a = 0
            while a < radius and x - a - 1 >= 0 and labels[y, x - a - 1] == lab:
                a += 1
            arms[0, y, x] = a
            a = 0
            while a < radius and x + a + 1 < W and labels[y, x + a + 1] == lab:
                a += 1
            arms[1, y, x] = a
            a = 0
            while a < radius and y - a - 1 >= 0 and labels[y - a - 1, x] == lab:
                a += 1
            arms[2, y, x] = a
            a = 0
            while a < radius and y + a + 1 < H and labels[y + a + 1, x] == lab:
                a += 1
            arms[3, y, x] = a
    return arms


def box_arms(height: int, width: int, radius: int) -> np.ndarray:
    """Arms of an unbounded (2r + 1)^2 window cut at the image's edges: int8, 4 x H x W."""
    xs, ys = np.arange(width), np.arange(height)
    arms = np.empty((4, height, width), np.int8)
    arms[0] = np.minimum(radius, xs)[None, :]
    arms[1] = np.minimum(radius, width - 1 - xs)[None, :]
    arms[2] = np.minimum(radius, ys)[:, None]
    arms[3] = np.minimum(radius, height - 1 - ys)[:, None]
    return arms


# -- row helpers for fused kernels ----------------------------------------------------------
# Loops run from 0 over views: numba then omits its negative-index wraparound check, and LLVM
# vectorises them, which indexing with x + j does not. A row's arms become 0/1
# masks of the sums' own type once (row_masks), shared by every plane summed: comparing int8
# arms in each pass over float64 sums would cost more than the sums. Each helper fills
# output columns [c0, c1) of a row.
# Plain njit, not inline="always": LLVM inlines them where they are called, and numba's own
# inlining only lengthened the compile of every cost kernel that calls them.
@njit(cache=True, nogil=True)
def row_masks(a, b, r, out):
    """out[j + r, x] = 1 where offset j lies on the arm (-a[x] <= j <= b[x]), else 0; a, b
    the row's left and right (or up and down) arms, int8; out (2r + 1) x W."""
    W = out.shape[1]
    for j in range(-r, r + 1):
        o = out[j + r]
        nj, jj = np.int8(-j), np.int8(j)
        for x in range(W):
            o[x] = 1.0 if (a[x] >= nj) & (b[x] >= jj) else 0.0


@njit(cache=True, nogil=True)
def hsum_cols(t, masks, r, x0, x1, c0, c1, out):
    """out[x] = sum of t over pixel x's horizontal arm (``masks`` of row_masks), columns
    [x0, x1) only, for x in [c0, c1)."""
    if r == 1:
        # three taps in one pass: one store per output instead of one per tap
        lo, hi = max(c0, x0 + 1), min(c1, x1 - 1)
        if hi > lo:
            o, a, b, c = out[lo:hi], t[lo - 1:hi - 1], t[lo:hi], t[lo + 1:hi + 1]
            ma, mc = masks[0, lo:hi], masks[2, lo:hi]
            for x in range(hi - lo):
                o[x] = b[x] + a[x] * ma[x] + c[x] * mc[x]
            _hsum_taps(t, masks, r, x0, x1, c0, min(c1, lo), out)
            _hsum_taps(t, masks, r, x0, x1, max(c0, hi), c1, out)
            return
    _hsum_taps(t, masks, r, x0, x1, c0, c1, out)


@njit(cache=True, nogil=True)
def _hsum_taps(t, masks, r, x0, x1, c0, c1, out):
    """hsum_cols one tap at a time, for any r and at the edges of [x0, x1)."""
    if c1 <= c0:
        return
    out[c0:c1] = 0.0
    for j in range(-r, r + 1):
        lo = max(c0, x0 - j)
        hi = min(c1, x1 - j)
        if hi <= lo:
            continue
        o, v, m = out[lo:hi], t[lo + j:hi + j], masks[j + r, lo:hi]
        for x in range(hi - lo):
            o[x] += v[x] * m[x]


@njit(cache=True, nogil=True)
def hcount_cols(masks, r, x0, x1, c0, c1, out):
    """out[x] = number of pixels of x's horizontal arm in columns [x0, x1), x in [c0, c1)."""
    out[c0:c1] = 0.0
    for j in range(-r, r + 1):
        lo = max(c0, x0 - j)
        hi = min(c1, x1 - j)
        if hi <= lo:
            continue
        o, m = out[lo:hi], masks[j + r, lo:hi]
        for x in range(hi - lo):
            o[x] += m[x]


@njit(cache=True, nogil=True)
def vsum_cols(ring, y, masks, r, height, k, c0, c1, out):
    """out[x] = sum over row y's vertical arms (``masks`` of row_masks) of the horizontal
    sums ``ring[row % R, k]``, for x in [c0, c1)."""
    R = ring.shape[0]
    o = out[c0:c1]
    if r == 1 and 0 < y < height - 1:
        a, b, c = ring[(y - 1) % R, k, c0:c1], ring[y % R, k, c0:c1], ring[(y + 1) % R, k, c0:c1]
        ma, mc = masks[0, c0:c1], masks[2, c0:c1]
        for x in range(c1 - c0):
            o[x] = b[x] + a[x] * ma[x] + c[x] * mc[x]
        return
    o[:] = 0.0
    for j in range(-r, r + 1):
        yy = y + j
        if yy < 0 or yy >= height:
            continue
        h, m = ring[yy % R, k, c0:c1], masks[j + r, c0:c1]
        for x in range(c1 - c0):
            o[x] += h[x] * m[x]


@njit(cache=True, nogil=True)
def scatter_row(trow, K, labels, x0, x1, acc):
    """acc[s, k] += trow[k, x] for the pixels x in [x0, x1) of segment s (k < K)."""
    for x in range(x0, x1):
        s = labels[x]
        for k in range(K):
            acc[s, k] += trow[k, x]


# -- the generic path -----------------------------------------------------------------------
@njit(cache=True, nogil=True, parallel=True)
def window_sums(terms, arms, r, x0, x1):
    """Sum terms (K x H x W) over each pixel's support, columns [x0, x1) only ->
    (K+1) x H x W float64, the last plane counting the pixels summed."""
    K, H, W = terms.shape
    rows = np.empty((H, K + 1, W), np.float64)
    out = np.empty((K + 1, H, W), np.float64)
    for y in prange(H):
        masks = np.empty((2 * r + 1, W), np.float64)
        row_masks(arms[0, y], arms[1, y], r, masks)
        for k in range(K):
            hsum_cols(terms[k, y], masks, r, x0, x1, 0, W, rows[y, k])
        hcount_cols(masks, r, x0, x1, 0, W, rows[y, K])
    for y in prange(H):
        masks = np.empty((2 * r + 1, W), np.float64)
        row_masks(arms[2, y], arms[3, y], r, masks)
        for k in range(K + 1):
            vsum_cols(rows, y, masks, r, H, k, 0, W, out[k, y])
    return out


class Aggregator:
    """Sums terms over the regions of one support, for any disparity.

    ``totals`` is the number of pixels in each region when nothing is cut off by the right
    image border; ``min_overlap`` of it must be matched for a score to be defined.
    ``mode_code``, ``labels``, ``n``, ``arms``, ``radius`` and ``totals`` are what a fused
    kernel takes (labels and arms are 1 x 1 placeholders where the mode does not use them).
    """

    def __init__(self, support, shape: tuple[int, int]):
        self.support = support
        self.shape = shape
        H, W = shape
        self.mode = support.mode
        self.radius = int(support.radius)
        self.labels = np.zeros((1, 1), np.int32)
        self.arms = np.zeros((4, 1, 1), np.int8)
        self.n = 0
        if self.mode == "segments":
            if support.segmentation is None:
                raise ValueError("segment support needs a segmentation")
            self.mode_code = SEGMENTS
            self.labels = np.ascontiguousarray(support.segmentation.labels, dtype=np.int32)
            self.n = support.segmentation.n
            self.totals = np.bincount(self.labels.ravel(), minlength=self.n).astype(np.float64)
        elif self.mode == "pixels":
            self.mode_code = PIXELS
            if support.bounded and support.segmentation is not None:
                labels = np.ascontiguousarray(support.segmentation.labels, dtype=np.int32)
                self.arms = cross_arms(labels, self.radius)
            else:
                self.arms = box_arms(H, W, self.radius)
            # no terms, as float64: the signature the costs' float64 terms give window_sums
            self.totals = window_sums(np.zeros((0, H, W), np.float64), self.arms, self.radius, 0, W)[0]
        else:
            raise ValueError(f"support mode {self.mode!r}: 'segments' or 'pixels' expected")

    @property
    def region_shape(self) -> tuple[int, ...]:
        return (self.n,) if self.mode == "segments" else self.shape

    def volume(self, n_disparities: int) -> np.ndarray:
        """An empty float32 score volume, D x regions."""
        return empty_volume((n_disparities,) + self.region_shape, np.float32)

    def sum(self, terms: np.ndarray, d: int) -> np.ndarray:
        """(K x H x W) terms at disparity d -> (K+1) x regions sums (float64), last = matched
        count."""
        x0, x1 = valid_columns(self.shape[1], d)
        if self.mode == "segments":
            return segment_sums(terms, self.labels, self.n, x0, x1)
        dtype = np.float64 if terms.dtype == np.float64 else np.float32
        return window_sums(np.ascontiguousarray(terms, dtype), self.arms, self.radius, x0, x1)

    def undefined(self, count: np.ndarray) -> np.ndarray:
        """Regions with too little of themselves inside the right image."""
        return count < self.support.min_overlap * self.totals - 1e-9

    # -- for costs that need a statistic of the whole region before their per-pixel terms --
    def spread(self, region_values: np.ndarray) -> np.ndarray:
        """Segment mode: one value per region (..., n) -> the value at each pixel (..., H, W).

        With :meth:`sum`, this gives a second pass over a region once a first pass has
        measured it (its mean, its histogram's bins ...).
        """
        if self.mode != "segments":
            raise ValueError("spread() is for segment support: in pixel mode every pixel "
                             "belongs to many windows; use offsets()")
        return np.asarray(region_values)[..., self.labels]

    def offsets(self):
        """Pixel mode: the window as (dy, dx, member) for dy, dx in [-r, r].

        ``member`` (H x W bool) is True where pixel (y + dy, x + dx) belongs to the window of
        pixel (y, x): inside the image and inside the window's arms (the segment's, for a
        bounded support). A window sum of f(q, p), whose term depends on the window's own
        pixel p as well as on q, is then ``sum(member * f(shift(q, dy, dx), p))``. Columns
        whose match leaves the right image still have to be left out, as :meth:`sum` does.
        """
        if self.mode != "pixels":
            raise ValueError("offsets() is for pixel support; use spread() for segments")
        H, W = self.shape
        r = self.radius
        left, right, up, down = (self.arms[k].astype(np.int32) for k in range(4))
        ys, xs = np.arange(H)[:, None], np.arange(W)[None, :]
        for dy in range(-r, r + 1):
            rows = (-up <= dy) & (dy <= down) & (ys + dy >= 0) & (ys + dy < H)
            yq = np.clip(ys + dy, 0, H - 1)
            # the horizontal arms are those of the window's pixel in row y + dy (the sums
            # run along rows first, then down the column of the window's pixel)
            lq, rq = left[yq, np.broadcast_to(xs, (H, W))], right[yq, np.broadcast_to(xs, (H, W))]
            for dx in range(-r, r + 1):
                yield dy, dx, rows & (-lq <= dx) & (dx <= rq)
