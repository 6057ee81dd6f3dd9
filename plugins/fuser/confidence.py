"""Confidence inputs of the fuzzy fuser: how far a cost can be trusted at a region.

Each is in [0, 1] and named like a cost in the fuser's ``inputs``; :func:`names` lists them
with their definitions. The window ones are per pixel (pixel support) or the mean over the
segment (segment support); the curve ones per region; the view ones one number for the pair.
All are one value per region: the same at every disparity.
"""
from __future__ import annotations

import cv2
import numpy as np

from fusionstereo import ParameterError, grey

from ..selector.sgm import right_winners

WINDOW = ("texture", "saturation")
CURVE = ("margin", "peak-ratio", "lr")
VIEWS = ("noise", "blur", "blocking", "streak")
BLUR_READINGS = ("blur", "streak")    # both from the views' detail_ratios, read once
PAIR_CURVE = ("distinct",)      # one value per pair and cost, from the cost's own volume
COSTS_CURVE = ("agree",)        # per region and cost, from every cost's volume
TEXTURE_SCALE = 0.02
NOISE_SCALE = 4.0 / 255
BLOCKING_SCALE = 0.5
JPEG_BLOCK = 8
LAPLACE_DIFFERENCE = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
# the derivative filters of detail_ratios: central differences along the rows, the columns
# and both diagonals (a motion streak lowers the detail along its direction most)
DIRECTIONS = tuple(np.array(k, np.float32) / 2 for k in (
    [[-1, 0, 1]], [[-1], [0], [1]],
    [[-1, 0, 0], [0, 0, 0], [0, 0, 1]], [[0, 0, -1], [0, 0, 0], [1, 0, 0]]))
DETAIL_SCALES = (1.0, 2.0)      # fine and mid: the Gaussians of detail_ratios, pixels
DETAIL_MARGIN = 8               # pixels left out at each border, where the Gaussians reflect


def names() -> list[str]:
    """The confidence inputs by name:

    ``texture``       1 - exp(-s / 0.02), s the grey-level standard deviation (levels in [0, 1])
                      in the (2 r + 1)^2 window of the left view: 0 flat, 0.39 at two 8-bit
                      levels of deviation, 0.92 at 13.
    ``saturation``    share of the window's left-view pixels at or below 2/255 or at or above
                      253/255: 0 none clipped, 1 all.
    ``margin:COST``   best minus second-best score of COST over the disparities, the second
                      best taken outside the best's two neighbours: 0 ambiguous, up to 1.
    ``peak-ratio:COST``  1 - second best / best, as above: 0 ambiguous, 1 a single peak.
    ``lr:COST``       1 where COST's own winner of the left pixel and the right view's winner
                      (right pixel x - d, from the same volume) agree within one disparity, else
                      0 (pixel support only).
    ``noise``         how much noisier one view is than the other: 1 - exp(-|sR - sL| / (4/255)),
                      s a view's noise level by Immerkaer's estimate (1996: the mean absolute
                      response to a 3 x 3 Laplacian difference, times sqrt(pi/2) / 6): 0 alike,
                      0.86 at 8 8-bit steps of added noise.
    ``blur``          how much blurrier one view is than the other, in the direction where it
                      differs most: 1 - (rB - 1) / (rS - 1), rB and rS the blurrier and the
                      sharper view's ratio of fine to mid detail (``detail_ratios``), which
                      neither a gain nor an offset of a view moves: 0 alike, about 0.55 to
                      0.7 for a Gaussian of 2 pixels or a motion streak of 9 of one view, at
                      most 0.14 under the paper's exposure and illumination changes, noise
                      or JPEG on the tuning scenes.
    ``streak``        how anisotropic the pair's blur difference is: the largest minus the
                      smallest of the four per-direction readings whose largest is ``blur``
                      (rows, columns, both diagonals), in [0, 1]: 0 alike in every direction,
                      0.02 to 0.08 for a Gaussian of 2 pixels (with or without JPEG) and 0.12
                      to 0.26 for a motion streak of 9 pixels on the tuning scenes; gains and
                      offsets move it no more than they move blur.
    ``blocking``      how much more one view shows JPEG's 8 x 8 blocks than the other:
                      1 - exp(-|bR - bL| / 0.5), b a view's blockiness (``blockiness``): 0
                      alike, 0.8 for JPEG at quality 15 to 30 of one view; noise and blur
                      read at most 0.26 on the tuning scenes.
    ``distinct:COST`` how distinct COST's winners are on this pair: the share of pixels where
                      the winners of COST's scores summed over a 9 x 9 box, left view against
                      right view, agree within one disparity (``distinct.distinctness``), over the
                      largest share among the pipeline's costs: 1 for the most distinct cost,
                      less for the others; one value per pair and cost.
    ``agree:COST``    how well COST's winners hold around the pixel against the other costs':
                      the share of the 9 x 9 box's pixels where COST's winner and the right
                      view's agree within one disparity (as lr:COST), over the largest such
                      share among the pipeline's costs there (``agreement.relative``): 1 for
                      the cost that holds best there, less for the others (1 each in segment
                      support).
    """
    return [*WINDOW, *VIEWS, *(f"{k}:COST" for k in (*CURVE, *PAIR_CURVE, *COSTS_CURVE))]


def is_confidence(name: str) -> bool:
    return name in WINDOW or name in VIEWS or name.split(":", 1)[0] in (*CURVE, *PAIR_CURVE,
                                                                         *COSTS_CURVE)


def luma(image: np.ndarray) -> np.ndarray:
    """The grey view the pair's measures read: ``grey``'s BT.601 luma by one pass of OpenCV's
    (its float32 arithmetic rounds otherwise: at most a step of float32 from ``grey``'s)."""
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(np.asarray(image, np.float32), cv2.COLOR_RGB2GRAY)
    return grey(image)


def noise_level(image: np.ndarray) -> float:
    """Immerkaer's estimate of the standard deviation of a view's pixel noise (grey levels)."""
    g = grey(image)
    r = cv2.filter2D(g, -1, LAPLACE_DIFFERENCE)[1:-1, 1:-1]
    if not r.size:
        return float("nan")
    # cv2.norm sums the absolute responses in float64 in one pass, without a plane of them
    return float(np.sqrt(np.pi / 2) / 6 * cv2.norm(r, cv2.NORM_L1) / r.size)


def _steps(kernel: np.ndarray) -> tuple[float, tuple[int, int], tuple[int, int]]:
    """A derivative filter of ``DIRECTIONS`` as (its weight w, the offsets of its +w and -w
    taps from its centre)."""
    centre = np.array(kernel.shape) // 2
    plus, minus = np.argwhere(kernel > 0)[0] - centre, np.argwhere(kernel < 0)[0] - centre
    return float(kernel.max()), tuple(int(v) for v in plus), tuple(int(v) for v in minus)


STEPS = tuple(_steps(k) for k in DIRECTIONS)


def _shifted(b: np.ndarray, p: int, offset: tuple[int, int]) -> np.ndarray:
    """The rows and columns [p, size - p) of ``b`` moved by ``offset``."""
    (H, W), (oy, ox) = b.shape, offset
    return b[p + oy:H - p + oy, p + ox:W - p + ox]


def _l1(a: np.ndarray, b: np.ndarray) -> float:
    """The sum of |a - b| in float64 (0 over no pixels)."""
    return cv2.norm(a, b, cv2.NORM_L1) if a.size else 0.0


def detail_ratios(image: np.ndarray) -> np.ndarray:
    """Per direction (``DIRECTIONS``), the mean squared derivative of the view after a
    Gaussian of 1 pixel over that after a Gaussian of 2: fine detail over mid detail of the
    same view. A gain multiplies both by its square and an offset has no derivative, so
    exposure moves neither; a further blur of the view lowers the ratio towards 1 (it weighs
    the spectrum more towards low frequencies, where the wider Gaussian loses less)."""
    g = grey(image)
    m = DETAIL_MARGIN if min(g.shape) > 4 * DETAIL_MARGIN else 0
    n = max((g.shape[0] - 2 * m) * (g.shape[1] - 2 * m), 1)
    energy = []
    for s in DETAIL_SCALES:
        b = cv2.GaussianBlur(g, (0, 0), s, borderType=cv2.BORDER_REFLECT)
        p = m
        if not p:       # the derivatives' own border, as cv2.filter2D's default reflects it
            b, p = cv2.copyMakeBorder(b, 1, 1, 1, 1, cv2.BORDER_REFLECT_101), 1
        # each filter is w (b[+] - b[-]): its squares summed by cv2.norm in float64 from two
        # shifted views of b in one pass, without a plane of them
        energy.append([w * w * cv2.norm(_shifted(b, p, plus), _shifted(b, p, minus),
                                        cv2.NORM_L2SQR) / n for w, plus, minus in STEPS])
    fine, mid = np.asarray(energy)
    return np.where(mid > 0, fine / np.maximum(mid, 1e-30), 1.0)


def blockiness(image: np.ndarray) -> float:
    """The mean absolute grey-level step across the lines of JPEG's 8 x 8 block grid over
    the mean step elsewhere, minus 1: about 0 for a view without blocks, 0.65 to 1.15 after
    JPEG at quality 15 to 30 (the grid starts at the image's corner, as JPEG's does)."""
    g = grey(image)
    b = JPEG_BLOCK
    H, W = g.shape
    # the steps summed in float64 from shifted views of g, without planes of them: all the
    # steps along the rows and the columns, and those across the grid's lines (between
    # columns, and rows, b - 1 and b, 2 b - 1 and 2 b, ...)
    steps = _l1(g[:, 1:], g[:, :-1]) + _l1(g[1:], g[:-1])
    on = (float(np.abs(g[:, b::b] - g[:, b - 1:W - 1:b]).sum(dtype=np.float64))
          + _l1(g[b::b], g[b - 1:H - 1:b]))
    n_on = H * len(range(b - 1, W - 1, b)) + W * len(range(b - 1, H - 1, b))
    off = (steps - on) / max(H * (W - 1) + (H - 1) * W - n_on, 1)
    return float(on / max(n_on, 1) / max(off, 1e-12) - 1.0)


def view_confidence(kind: str, left: np.ndarray, right: np.ndarray, ratios=None) -> float:
    """noise, blur, blocking or streak of the pair: how far the two views differ in it, in
    [0, 1]. ``ratios``: the views' ``detail_ratios`` (left, right) if already read."""
    if kind == "noise":
        return noise_apart(noise_level(left), noise_level(right))
    if kind == "blocking":
        return float(1.0 - np.exp(-abs(blockiness(right) - blockiness(left)) / BLOCKING_SCALE))
    a, b = (detail_ratios(left), detail_ratios(right)) if ratios is None else ratios
    return blur_apart(a, b) if kind == "blur" else streak(a, b)


def noise_apart(left_level: float, right_level: float) -> float:
    """The pair's noise confidence from its views' ``noise_level``s."""
    return float(1.0 - np.exp(-abs(right_level - left_level) / NOISE_SCALE))


def apart_by_direction(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per direction, 1 - the smaller excess of fine detail over the larger, from the views'
    ``detail_ratios`` ``a`` and ``b``, in [0, 1]."""
    lo, hi = np.minimum(a, b) - 1.0, np.maximum(a, b) - 1.0
    apart = np.where(hi > 1e-9, 1.0 - np.maximum(lo, 0.0) / np.maximum(hi, 1e-9), 0.0)
    return np.clip(apart, 0.0, 1.0)


def blur_apart(a: np.ndarray, b: np.ndarray) -> float:
    """The pair's blur confidence: its views apart in the direction they differ most."""
    return float(apart_by_direction(a, b).max())


def streak(a: np.ndarray, b: np.ndarray) -> float:
    """The pair's streak confidence: the spread of its per-direction blur readings (a
    Gaussian lowers the detail alike in every direction, a motion streak most along it)."""
    apart = apart_by_direction(a, b)
    return float(apart.max() - apart.min())


def _box_mean(x: np.ndarray, r: int) -> np.ndarray:
    return cv2.blur(x, (2 * r + 1, 2 * r + 1), borderType=cv2.BORDER_REFLECT)


def window_confidence(kind: str, left: np.ndarray, radius: int) -> np.ndarray:
    """texture or saturation of the left view, H x W float32."""
    g = grey(left)
    if kind == "texture":
        # OpenCV's float32 arithmetic: the fuzzy fuser's whole budget is some tens of ms
        m = _box_mean(g, radius)
        var = cv2.max(cv2.subtract(_box_mean(g * g, radius), cv2.multiply(m, m)), 0.0)
        return 1.0 - cv2.exp(cv2.sqrt(var) * np.float32(-1.0 / TEXTURE_SCALE))
    clipped = ((g <= 2.5 / 255) | (g >= 252.5 / 255)).astype(np.float32)
    return _box_mean(clipped, radius).astype(np.float32)


def per_region(values: np.ndarray, support) -> np.ndarray:
    """H x W -> the regions of ``support``: itself (pixels) or the mean per segment."""
    if support.mode != "segments":
        return values
    labels = support.segmentation.labels
    n = support.segmentation.n
    total = np.bincount(labels.ravel(), values.ravel().astype(np.float64), minlength=n)
    count = np.bincount(labels.ravel(), minlength=n)
    return (total / np.maximum(count, 1)).astype(np.float32)


def curve_confidence(kind: str, volume: np.ndarray, disparities=None) -> np.ndarray:
    """margin, peak-ratio or lr of one cost's score volume (D x regions), regions float32.
    ``disparities``: the D disparities of the first axis (lr needs them; default 0..D-1)."""
    v = np.where(np.isnan(volume), -np.inf, volume)
    D = v.shape[0]
    best_i = np.argmax(v, axis=0)
    best = np.take_along_axis(v, best_i[None], 0)[0]
    if kind == "lr":
        if volume.ndim != 3:
            raise ParameterError("fuser 'fuzzy': lr:COST needs pixel support (the right view's "
                                 "winners come from a pixel volume)")
        ds = np.arange(D) if disparities is None else np.asarray(disparities, np.int64)
        _, H, W = v.shape
        # the right view's costs, sheared as SGM shears its own (right pixel xr at d is left
        # pixel xr + d), and its winners found as SGM finds them
        SR = np.full((H, W, D), np.inf, np.float32)
        for i, d in enumerate(ds):
            a, b = max(0, -d), min(W, W - d)
            if b > a:
                SR[:, a:b, i] = -v[i, :, a + d:b + d]
        right = right_winners(SR, ds, W)
        left = ds[best_i]
        xr = np.clip(np.arange(W)[None, :] - left, 0, W - 1)
        back = np.take_along_axis(right, xr, axis=1)
        agree = (np.abs(back - left) <= 1) & np.isfinite(best)
        return agree.astype(np.float32)
    near = np.abs(np.arange(D).reshape((D,) + (1,) * (v.ndim - 1)) - best_i[None]) <= 1
    second = np.max(np.where(near, -np.inf, v), axis=0)
    best = np.where(np.isfinite(best), best, np.nan)
    second = np.where(np.isfinite(second), second, 0.0)
    if kind == "margin":
        out = np.clip(best - second, 0.0, 1.0)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.clip(1.0 - second / np.where(best > 0, best, np.nan), 0.0, 1.0)
        out = np.where(best > 0, out, 0.0)
    return np.where(np.isnan(best), np.nan, out).astype(np.float32)
