"""Non-parametric costs: census (Hamming distance of bit strings) and rank (Zabih-Woodfill)."""
import cv2
import numpy as np

from fusionstereo import Param, ParameterError, TermCost, empty_volume, grey, odd
from fusionstereo.matching.jit import njit, prange

from . import kernels
from .window3 import popcount64


@njit(cache=True, nogil=True, parallel=True)
def census_codes(img, ry, rx):
    """Bit i of pixel p is 1 where neighbour i of the (2ry+1)x(2rx+1) window is darker than p.

    Neighbours are numbered row by row, skipping the centre. Borders replicate the edge
    pixels. At most 64 neighbours.
    """
    H, W = img.shape
    codes = np.zeros((H, W), np.uint64)
    pad = np.empty((H, W + 2 * rx), np.float32)     # rows with replicated ends
    for y in prange(H):
        pad[y, rx:rx + W] = img[y]
        pad[y, :rx] = img[y, 0]
        pad[y, rx + W:] = img[y, W - 1]
    for y in prange(H):
        code, centre = codes[y], img[y]
        bit = np.uint64(0)
        for dy in range(-ry, ry + 1):
            row = pad[min(max(y + dy, 0), H - 1)]
            for dx in range(-rx, rx + 1):
                if dy == 0 and dx == 0:
                    continue
                nb = row[rx + dx:rx + dx + W]       # the neighbour of every x (a view from 0)
                for x in range(W):
                    code[x] |= np.uint64(nb[x] < centre[x]) << bit
                bit += np.uint64(1)
    return codes


@njit(cache=True, nogil=True)
def hamming_terms(cl, cr, d, out):
    H, W = cl.shape
    x0 = max(0, d)
    x1 = min(W, W + d)
    for y in range(H):
        for x in range(x0, x1):
            out[0, y, x] = popcount64(cl[y, x] ^ cr[y, x - d])


@njit(cache=True, nogil=True)
def rank_abs_terms(rl, rr, d, out):
    H, W = rl.shape
    x0 = max(0, d)
    x1 = min(W, W + d)
    for y in range(H):
        for x in range(x0, x1):
            out[0, y, x] = abs(rl[y, x] - rr[y, x - d])




WINDOW = {
    "window_height": Param(int, 7, "census/rank window height in pixels", min=3, max=15, check=odd),
    "window_width": Param(int, 9, "census/rank window width in pixels", min=3, max=15, check=odd),
}


class Census(TermCost):
    """Census transform (Zabih & Woodfill 1994) compared by Hamming distance.

    Similarity 1 - mean Hamming distance / number of bits. On grey levels. Invariant to any
    strictly increasing map of grey levels (it only sees their order).
    """

    volumes = staticmethod(kernels.volumes)

    name = "census"
    summary = "census transform + Hamming distance, 1 - h/bits; order-based (monotonic-invariant)"
    invariances = frozenset({"bias", "gain", "gamma", "monotonic"})
    parameters = dict(WINDOW)

    @classmethod
    def validate_params(cls, params, where, registry):
        h, w = params["window_height"], params["window_width"]
        if h * w - 1 > 64:
            raise ParameterError(f"{where}: window {h}x{w} has {h * w - 1} neighbours; at most 64 "
                                 "fit in a census code")

    def __init__(self, **params):
        super().__init__(**params)
        self.ry, self.rx = self.window_height // 2, self.window_width // 2
        self.row_reach = self.ry
        self.bits = self.window_height * self.window_width - 1

    def features(self, image):
        return census_codes(grey(image), self.ry, self.rx)

    def terms(self, fl, fr, d, out):
        hamming_terms(fl, fr, d, out)

    def score(self, left, right, disparities, support):
        # the fused kernel; terms and finish are the reference it is tested against
        return kernels.score(kernels.hamming_scores, self.features(left), self.features(right),
                             disparities, support, left.shape[:2], float(self.bits),
                             rows=kernels.hamming_scores3)

    def finish(self, sums, n):
        return 1.0 - sums[0] / n / self.bits

    def costs8(self, left, right, disparities, support):
        """(8-bit costs H x W x D, mask of defined pixels) on one-pixel support, the costs
        ``sgm`` makes of this cost's scores, written without the float volume (census8.py);
        None on any other support."""
        if support.mode != "pixels" or support.radius != 0 or not 0 < support.min_overlap <= 1:
            return None
        from . import census8  # deferred: it imports numba for its popcount, and only this runs it
        dmin, dmax = disparities
        H, W = left.shape[:2]
        out = empty_volume((H, W, dmax - dmin + 1), np.uint8)
        defined = census8.hamming_costs(self.features(left), self.features(right), dmin,
                                        self.bits, out)
        return out, defined


class Rank(TermCost):
    """Rank transform (Zabih & Woodfill 1994): count of darker window pixels, compared by SAD.

    Similarity 1 - mean |rank_L - rank_R| / (window pixels - 1). Monotonic-invariant.
    """

    volumes = staticmethod(kernels.volumes)

    name = "rank"
    summary = "rank transform + absolute difference; order-based (monotonic-invariant)"
    invariances = frozenset({"bias", "gain", "gamma", "monotonic"})
    parameters = dict(WINDOW)

    def __init__(self, **params):
        super().__init__(**params)
        self.ry, self.rx = self.window_height // 2, self.window_width // 2
        self.row_reach = self.ry
        self.size = self.window_height * self.window_width - 1

    def features(self, image):
        g = grey(image)
        H, W = g.shape
        pad = cv2.copyMakeBorder(g, self.ry, self.ry, self.rx, self.rx, cv2.BORDER_REPLICATE)
        rank = np.zeros((H, W), np.float32)
        for dy in range(2 * self.ry + 1):
            for dx in range(2 * self.rx + 1):
                rank += pad[dy:dy + H, dx:dx + W] < g
        return rank

    def terms(self, fl, fr, d, out):
        rank_abs_terms(fl, fr, d, out)

    def finish(self, sums, n):
        return 1.0 - sums[0] / n / self.size

    def score(self, left, right, disparities, support):
        # the ranks' absolute difference through the difference kernel, scored 1 - mean / size
        return kernels.score(kernels.difference_scores, self.features(left)[None],
                             self.features(right)[None], disparities, support, left.shape[:2],
                             kernels.ABS, 1.0, 1, float(self.size))
