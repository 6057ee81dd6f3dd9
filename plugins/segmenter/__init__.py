"""Built-in segmenters: SLIC, Felzenszwalb-Huttenlocher, quickshift, a regular grid."""
from __future__ import annotations

import numpy as np

from fusionstereo import N_SEGMENTS, Param, Segmenter, hookimpl

from . import felzenszwalb
from .slic import prepare_lab, slic


def _rgb(image):
    return image if image.ndim == 3 else np.repeat(image[..., None], 3, axis=2)


class SLIC(Segmenter):
    """SLIC superpixels (Achanta et al. 2012) in CIELAB, connectivity enforced.

    ``backend='numba'`` (default) runs our kernels;
    ``'skimage'`` runs scikit-image's ``slic``. The request is corrected once when the first
    result misses it by more than 10%, so the count lands within 20% of ``n_segments``.
    """

    name = "slic"
    summary = "SLIC superpixels (numba kernels, or scikit-image's), count within 20% of n_segments"
    parameters = {
        "n_segments": N_SEGMENTS,
        "compactness": Param(float, 10.0, "colour vs space weight (larger: squarer)", min=1e-3),
        "sigma": Param(float, 0.0, "Gaussian pre-smoothing in pixels", min=0.0),
        "backend": Param(str, "numba", "'numba' (ours) or 'skimage'", choices=("numba", "skimage")),
    }

    def warm_up(self):
        """Done ahead of a match, in the background: OpenCV's CIELAB tables (slic.py)."""
        if self.backend == "numba":
            prepare_lab()

    def _run(self, image, n):
        if self.backend == "numba":
            return slic(image, int(max(1, round(n))), self.compactness, sigma=self.sigma)
        from skimage import segmentation as sks  # deferred: it loads scipy, rarely needed
        return sks.slic(_rgb(image), n_segments=int(max(1, n)), compactness=self.compactness,
                        sigma=self.sigma, start_label=0, channel_axis=-1)

    def labels(self, image):
        labels = self._run(image, self.n_segments)
        got = int(labels.max()) + 1
        if abs(got - self.n_segments) > 0.1 * self.n_segments:
            labels = self._run(image, self.n_segments * self.n_segments / max(got, 1))
        return labels


class Felzenszwalb(Segmenter):
    """Felzenszwalb-Huttenlocher graph segmentation; ``scale`` searched to approach the count.

    The graph method has no count parameter: a bisection on ``scale`` (8 steps at most)
    brings the number of regions near ``n_segments``; regions below ``min_size`` are merged.
    The smoothed image's sorted graph is built once for all the steps, each of which only
    merges (``felzenszwalb.merge``); every step's labels equal scikit-image's
    ``felzenszwalb`` at that scale.
    """

    name = "felzenszwalb"
    summary = "Felzenszwalb-Huttenlocher graph segmentation, scale bisected towards n_segments"
    parameters = {
        "n_segments": N_SEGMENTS,
        "sigma": Param(float, 0.8, "Gaussian pre-smoothing in pixels", min=0.0),
        "min_size": Param(int, 20, "smallest region in pixels", min=1),
    }

    def labels(self, image):
        lo, hi = np.log(1.0), np.log(1e5)
        best = None
        edges, weights = felzenszwalb.graph(_rgb(image), self.sigma)
        for _ in range(8):
            mid = 0.5 * (lo + hi)
            labels = felzenszwalb.merge(edges, weights, image.shape[0] * image.shape[1],
                                        float(np.exp(mid)), self.min_size).reshape(image.shape[:2])
            got = int(labels.max()) + 1
            if best is None or abs(got - self.n_segments) < abs(best[1] - self.n_segments):
                best = (labels, got)
            if abs(got - self.n_segments) <= 0.1 * self.n_segments:
                break
            if got > self.n_segments:
                lo = mid  # larger scale, fewer regions
            else:
                hi = mid
        return best[0]


class Quickshift(Segmenter):
    """Quickshift mode seeking (Vedaldi & Soatto 2008, scikit-image) in CIELAB + position.

    The kernel size starts from the count (regions of about H W / n_segments pixels) and is
    corrected up to three times (the count falls roughly as the kernel's area grows), keeping
    the closest result; the count usually lands within 20% of ``n_segments``.
    """

    name = "quickshift"
    summary = "quickshift mode seeking (scikit-image), kernel fitted to n_segments; slow on large images"
    parameters = {
        "n_segments": N_SEGMENTS,
        "ratio": Param(float, 0.5, "colour vs space weight in [0, 1]", min=0.0, max=1.0),
    }

    def labels(self, image):
        H, W = image.shape[:2]
        side = np.sqrt(H * W / self.n_segments)
        kernel = float(np.clip(side / 3.0, 0.5, 30.0))
        rgb = _rgb(image).astype(np.float64)
        from skimage import segmentation as sks  # deferred: it loads scipy, rarely needed
        best = None
        for _ in range(4):
            labels = sks.quickshift(rgb, ratio=self.ratio, kernel_size=kernel,
                                    max_dist=2.5 * kernel, channel_axis=-1)
            n = int(labels.max()) + 1
            miss = abs(np.log(n / self.n_segments))
            if best is None or miss < best[1]:
                best = (labels, miss)
            if miss <= np.log(1.2):
                break
            kernel = float(np.clip(kernel * np.sqrt(n / self.n_segments), 0.5, 30.0))
        return best[0]


class Grid(Segmenter):
    """Regular grid of rectangular blocks, rows x cols chosen for near-square blocks."""

    name = "grid"
    summary = "regular grid of near-square blocks, count within 20% of n_segments"
    parameters = {"n_segments": N_SEGMENTS}

    def labels(self, image):
        H, W = image.shape[:2]
        cols = max(1, min(W, int(round(np.sqrt(self.n_segments * W / H)))))
        rows = max(1, min(H, int(round(self.n_segments / cols))))
        ys = (np.arange(H) * rows) // H
        xs = (np.arange(W) * cols) // W
        return ys[:, None] * cols + xs[None, :]


@hookimpl
def register_segmenters(register):
    for cls in (SLIC, Felzenszwalb, Quickshift, Grid):
        register(cls)
