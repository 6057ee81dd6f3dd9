"""Intensity-difference costs: SAD, SSD, Birchfield-Tomasi, SAD of gradients.

Each averages a per-pixel dissimilarity c over the region and maps the mean m to a
similarity exp(-m / scale): 1 for identical regions, 1/e at m = scale. The map is strictly
decreasing, so the best disparity is that of the smallest mean dissimilarity.
"""
import cv2
import numpy as np

from fusionstereo import Param, TermCost
from fusionstereo.matching.jit import njit

from . import kernels
from .features import COLOR, channels


@njit(cache=True, nogil=True)
def abs_terms(fl, fr, d, out):
    C, H, W = fl.shape
    x0 = max(0, d)
    x1 = min(W, W + d)
    for y in range(H):
        for x in range(x0, x1):
            a = 0.0
            for c in range(C):
                a += abs(fl[c, y, x] - fr[c, y, x - d])
            out[0, y, x] = a / C


@njit(cache=True, nogil=True)
def sq_terms(fl, fr, d, out):
    C, H, W = fl.shape
    x0 = max(0, d)
    x1 = min(W, W + d)
    for y in range(H):
        for x in range(x0, x1):
            a = 0.0
            for c in range(C):
                e = fl[c, y, x] - fr[c, y, x - d]
                a += e * e
            out[0, y, x] = a / C


@njit(cache=True, nogil=True)
def bt_terms(fl, fr, d, out):
    """Birchfield-Tomasi: fl, fr are 3C x H x W, the C channels' I, then I_min, then I_max."""
    C = fl.shape[0] // 3
    H, W = fl.shape[1], fl.shape[2]
    x0 = max(0, d)
    x1 = min(W, W + d)
    for y in range(H):
        for x in range(x0, x1):
            a = 0.0
            xr = x - d
            for c in range(C):
                il = fl[c, y, x]
                ir = fr[c, y, xr]
                dlr = max(0.0, il - fr[2 * C + c, y, xr], fr[C + c, y, xr] - il)
                drl = max(0.0, ir - fl[2 * C + c, y, x], fl[C + c, y, x] - ir)
                a += min(dlr, drl)
            out[0, y, x] = a / C


class _Difference(TermCost):
    volumes = staticmethod(kernels.volumes)
    n_terms = 1
    row_reach = 0
    op = kernels.ABS        # the per-pixel term of the fused kernel
    factor = 1.0

    def features(self, image):
        # grey levels or colour channels (the color parameter); BT and gradient-SAD add theirs
        return channels(image, self.color)

    def finish(self, sums, n):
        return np.exp(-(sums[0] / n) / self.scale)

    def score(self, left, right, disparities, support):
        # the fused kernel; terms and finish are the reference it is tested against
        return kernels.score(kernels.difference_scores, self.features(left), self.features(right),
                             disparities, support, left.shape[:2], self.op, self.factor, 0,
                             float(self.scale))


class SAD(_Difference):
    """Sum (mean) of absolute differences; similarity exp(-mean|L - R| / scale)."""

    name = "sad"
    summary = "mean absolute difference as exp(-m/scale); no radiometric invariance"
    parameters = {
        "scale": Param(float, 0.1, "mean absolute difference (grey levels in [0,1]) at which "
                       "the similarity is 1/e", min=1e-6),
        "color": COLOR,
    }

    def terms(self, fl, fr, d, out):
        abs_terms(fl, fr, d, out)


class SSD(_Difference):
    """Mean of squared differences; similarity exp(-mean (L - R)^2 / scale)."""

    name = "ssd"
    summary = "mean squared difference as exp(-m/scale); no radiometric invariance"
    op = kernels.SQUARE
    parameters = {
        "scale": Param(float, 0.01, "mean squared difference at which the similarity is 1/e",
                       min=1e-9),
        "color": COLOR,
    }

    def terms(self, fl, fr, d, out):
        sq_terms(fl, fr, d, out)


class BT(_Difference):
    """Birchfield-Tomasi sampling-insensitive absolute difference (1998).

    Per pixel min(d(xl, xr), d(xr, xl)), d(a, b) = max(0, I_a - max_b, min_b - I_a), where
    min_b/max_b span the linearly interpolated half-pixel neighbours of b along the row.
    """

    name = "bt"
    summary = "Birchfield-Tomasi sampling-insensitive difference as exp(-m/scale)"
    op = kernels.BT
    parameters = {
        "scale": Param(float, 0.1, "mean dissimilarity at which the similarity is 1/e",
                       min=1e-6),
        "color": COLOR,
    }

    def features(self, image):
        c = channels(image, self.color)
        left = np.concatenate([c[:, :, :1], c[:, :, :-1]], axis=2)
        right = np.concatenate([c[:, :, 1:], c[:, :, -1:]], axis=2)
        hl, hr = 0.5 * (c + left), 0.5 * (c + right)
        lo = np.minimum(c, np.minimum(hl, hr))
        hi = np.maximum(c, np.maximum(hl, hr))
        return np.ascontiguousarray(np.concatenate([c, lo, hi]), dtype=np.float32)

    def terms(self, fl, fr, d, out):
        bt_terms(fl, fr, d, out)


class GradientSAD(_Difference):
    """Mean absolute difference of image gradients; similarity exp(-m / scale).

    Gradients are 3x3 Sobel derivatives / 8 (grey levels per pixel) in x and y; the per-pixel
    dissimilarity is |gx_L - gx_R| + |gy_L - gy_R|. Invariant to a bias on either view.
    """

    name = "gradient-sad"
    summary = "SAD of Sobel gradients as exp(-m/scale); bias-invariant"
    invariances = frozenset({"bias"})
    factor = 2.0
    row_reach = 1       # the 3 x 3 Sobel kernel
    parameters = {
        "scale": Param(float, 0.05, "mean gradient difference at which the similarity is 1/e",
                       min=1e-6),
        "color": COLOR,
    }

    def features(self, image):
        c = channels(image, self.color)
        gx = np.stack([cv2.Sobel(p, cv2.CV_32F, 1, 0, ksize=3) / 8.0 for p in c])
        gy = np.stack([cv2.Sobel(p, cv2.CV_32F, 0, 1, ksize=3) / 8.0 for p in c])
        return np.ascontiguousarray(np.concatenate([gx, gy]), dtype=np.float32)

    def terms(self, fl, fr, d, out):
        # abs_terms averages over planes; twice that is |dgx| + |dgy| averaged over colours.
        abs_terms(fl, fr, d, out)
        out *= 2.0
