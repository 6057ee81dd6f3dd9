"""Normalised cross-correlation costs (moments of L and R over the region)."""
import numpy as np

from fusionstereo import TermCost
from fusionstereo.matching.jit import njit

from . import kernels, window3
from .features import channels


@njit(cache=True, nogil=True)
def moment_terms(fl, fr, d, out):
    """out = [L, R, L^2, R^2, L R] of left x against right x - d, all channels summed."""
    C, H, W = fl.shape
    x0 = max(0, d)
    x1 = min(W, W + d)
    for y in range(H):
        for x in range(x0, x1):
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            a3 = 0.0
            a4 = 0.0
            for c in range(C):
                l = np.float64(fl[c, y, x])    # products in float64, as the sums
                r = np.float64(fr[c, y, x - d])
                a0 += l
                a1 += r
                a2 += l * l
                a3 += r * r
                a4 += l * r
            out[0, y, x] = a0
            out[1, y, x] = a1
            out[2, y, x] = a2
            out[3, y, x] = a3
            out[4, y, x] = a4


class _Moments(TermCost):
    volumes = staticmethod(kernels.volumes)
    n_terms = 5
    row_reach = 0
    clip = True        # a correlation of equal windows can round to 1 + 1e-7
    terms_dtype = np.float64   # finish subtracts squared sums
    parameters = {}
    zero_mean = False

    def features(self, image):
        return channels(image, "grey")

    def terms(self, fl, fr, d, out):
        moment_terms(fl, fr, d, out)

    def score(self, left, right, disparities, support):
        # the fused kernel; terms and finish above are the reference it is tested against
        fl, fr = self.features(left)[0], self.features(right)[0]
        # L and L^2 in float64 (L^2 in float32 would lose a small window's variance), made
        # in their one array
        fixed = np.empty((2, *fl.shape), np.float64)
        fixed[0] = fl
        np.multiply(fixed[0], fixed[0], out=fixed[1])
        return kernels.score(kernels.moment_scores, fl, fr, disparities, support, left.shape[:2],
                             self.zero_mean, fixed=fixed, rows=kernels.moment_scores3)


class NCC(_Moments):
    """Normalised cross-correlation sum(LR)/sqrt(sum(L^2) sum(R^2)), in [0, 1] for images >= 0.

    Not zero-mean: invariant to a gain on either view, not to a bias. On grey levels (luma).
    A region that is black in either view scores 0.
    """

    name = "ncc"
    summary = "normalised cross-correlation (not zero-mean), gain-invariant; grey levels"
    invariances = frozenset({"gain"})

    def finish(self, sums, n):
        s = sums.astype(np.float64)
        den = np.sqrt(s[2] * s[3])
        return np.where(den > 1e-12 * n, s[4] / np.maximum(den, 1e-300), 0.0)


class ZNCC(_Moments):
    """Zero-mean normalised cross-correlation z in [-1, 1], mapped to (1 + z) / 2.

    Invariant to bias and gain on either view. A region of one pixel, or flat in either view
    (grey-level variance at most 1e-6 per pixel, the rounding of float32 sums; one 8-bit grey
    level of difference in a 3 x 3 window gives 1.4e-5), has no defined correlation and
    scores 0.5.
    """

    name = "zncc"
    summary = "zero-mean normalised cross-correlation as (1+z)/2; bias- and gain-invariant"
    invariances = frozenset({"bias", "gain"})
    zero_mean = True

    def finish(self, sums, n):
        s = sums.astype(np.float64)
        # n^2 times the variances and the covariance
        vl = n * s[2] - s[0] * s[0]
        vr = n * s[3] - s[1] * s[1]
        cov = n * s[4] - s[0] * s[1]
        # a single pixel has no correlation: without n < 2 its zero variance would come
        # out as rounding noise of either sign
        lim = window3.FLAT * n * n
        flat = (n < 2) | (vl <= lim) | (vr <= lim)
        z = cov / np.sqrt(np.maximum(vl * vr, 1e-300))
        return np.where(flat, 0.5, 0.5 * (1.0 + np.clip(z, -1.0, 1.0)))
