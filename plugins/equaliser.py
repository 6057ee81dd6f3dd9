"""Built-in equalisers: make the views the costs see alike where the pair's views differ.

``defocus`` blurs the sharper view of a pair to the blurrier one's detail, as the stereo
literature does for defocus before matching: every cost then compares two views of the same
blur instead of a sharp one with a blurred one. The blur is an anisotropic Gaussian whose
variance along the rows, the columns and both diagonals is the one that brings the sharper
view's ratios of fine to mid detail (``confidence.detail_ratios``) down to the blurrier
view's, found on a sample of rows; so a Gaussian point spread and a motion streak (a blur
along one direction) are both matched. A pair whose ``blur`` confidence reads at most
``below`` (0.2, where the fuser's blur High begins to rise; the paper's exposure and
illumination changes, noise and JPEG read at most 0.14 on the tuning scenes) is handed back
as it is, after a check of a few milliseconds (bench_core.py's equaliser rows).

``denoise`` smooths the noisier view of a pair whose ``noise`` confidence reads above 0.5
by a bilateral filter whose range follows the noise it carries beyond the other view's.
"""
from __future__ import annotations

import cv2
import numpy as np

from fusionstereo import Equaliser, Param, grey, hookimpl

from .fuser.confidence import (DETAIL_MARGIN, blur_apart, detail_ratios, noise_apart,
                               noise_level, view_confidence)

# variances (pixels^2) along a direction at which the sharper view's detail ratios are read
# when the blur is estimated; read between them linearly, beyond the last not at all
VARIANCES = np.array([0.0, 0.5, 1.0, 2.0, 3.0, 4.5, 6.5, 9.0, 12.5])
# the unit directions of detail_ratios' derivative filters: rows, columns, both diagonals
# (image coordinates, x along a row and y down the columns)
UNITS = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [-1.0, 1.0]]) / np.array(
    [[1.0], [1.0], [np.sqrt(2)], [np.sqrt(2)]])


def gaussian_kernel(cov: np.ndarray) -> np.ndarray:
    """The anisotropic Gaussian of covariance ``cov`` (2 x 2 over x, y; pixels^2) on an odd
    square grid of three standard deviations each side, unit sum, float32."""
    cov = np.asarray(cov, np.float64) + np.eye(2) * 1e-3
    r = max(1, int(np.ceil(3 * np.sqrt(np.linalg.eigvalsh(cov).max()))))
    y, x = np.mgrid[-r:r + 1, -r:r + 1].astype(np.float64)
    inv = np.linalg.inv(cov)
    k = np.exp(-0.5 * (inv[0, 0] * x * x + 2 * inv[0, 1] * x * y + inv[1, 1] * y * y))
    return (k / k.sum()).astype(np.float32)


def row_band(image: np.ndarray, share: float) -> np.ndarray:
    """The middle ``share`` of the view's rows (at least ``4 DETAIL_MARGIN + 8``): where the
    blur is checked and estimated, one band so that no derivative spans a seam."""
    H = image.shape[0]
    n = min(H, max(int(round(H * share)), 4 * DETAIL_MARGIN + 8))
    top = (H - n) // 2
    return image[top:top + n]


def estimate_covariance(sharp: np.ndarray, blurred: np.ndarray,
                        target: np.ndarray | None = None) -> np.ndarray:
    """The 2 x 2 covariance (x, y; pixels^2) of the Gaussian that, applied to ``sharp``,
    brings its detail ratios along the four directions to ``blurred``'s. Per direction the
    variance is read from the sharper view's ratios after isotropic Gaussians of the
    ``VARIANCES`` (a ratio falls as the variance along that direction grows); the covariance
    is then the least-squares fit of the four variances (along u: u' C u), kept positive
    semi-definite. Exact for a round Gaussian (within 10 % for sigma 1 to 2); a blur along
    one direction is found along it but under-read (about half its variance), since the
    isotropic probe also takes detail across it."""
    s = grey(sharp)
    target = detail_ratios(blurred) if target is None else target   # blurred's, if known
    curve = []
    for v in VARIANCES:
        probe = s if v == 0 else cv2.GaussianBlur(s, (0, 0), float(np.sqrt(v)),
                                                   borderType=cv2.BORDER_REFLECT)
        curve.append(detail_ratios(probe))
    curve = np.asarray(curve)                        # variances x directions, falling
    per_direction = np.empty(len(UNITS))
    for j in range(len(UNITS)):
        c = curve[:, j]
        if target[j] >= c[0]:
            per_direction[j] = 0.0
        elif target[j] <= c[-1]:
            per_direction[j] = VARIANCES[-1]
        else:
            i = int(np.argmax(c <= target[j]))      # first variance whose ratio is below
            t = (c[i - 1] - target[j]) / max(c[i - 1] - c[i], 1e-12)
            per_direction[j] = VARIANCES[i - 1] + t * (VARIANCES[i] - VARIANCES[i - 1])
    # u' C u = a ux^2 + 2 b ux uy + c uy^2, linear in (a, b, c)
    A = np.stack([UNITS[:, 0] ** 2, 2 * UNITS[:, 0] * UNITS[:, 1], UNITS[:, 1] ** 2], axis=1)
    a, off, c = np.linalg.lstsq(A, per_direction, rcond=None)[0]
    w, V = np.linalg.eigh(np.array([[a, off], [off, c]]))
    return (V * np.clip(w, 0.0, VARIANCES[-1])) @ V.T


def blur(image: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """``image`` under the Gaussian of covariance ``cov``: separable (OpenCV's GaussianBlur
    along x and y) when its axes are the image's, else the whole kernel. Borders reflect."""
    if abs(cov[0, 1]) <= 0.05 * np.sqrt(max(cov[0, 0] * cov[1, 1], 1e-12)):
        sx, sy = (float(np.sqrt(max(v, 1e-6))) for v in (cov[0, 0], cov[1, 1]))
        return cv2.GaussianBlur(image, (0, 0), sx, sigmaY=sy, borderType=cv2.BORDER_REFLECT)
    return cv2.filter2D(image, -1, gaussian_kernel(cov), borderType=cv2.BORDER_REFLECT)


def gate(measure: str, default: float) -> Param:
    """The ``below`` parameter of an equaliser that leaves a pair alone up to ``default`` of
    the pair's ``measure`` confidence."""
    return Param(float, default, f"the pair's {measure} confidence (docs/conventions.md) up "
                 "to which the views are left as they are (1: always)", min=0.0, max=1.0)


class Defocus(Equaliser):
    """Blurs the sharper view of a pair to the blurrier one's detail, per direction."""

    name = "defocus"
    summary = "blur the sharper view to the blurrier one's detail (Gaussian or motion blur)"
    parameters = {
        "below": gate("blur", 0.2),
        "blocking": Param(float, 1.0, "the pair's blocking confidence above which the views "
                          "are equalised in blur whatever the blur reads (JPEG takes fine "
                          "detail off one view; 1: never)", min=0.0, max=1.0),
        "rows": Param(float, 0.5, "share of the rows, the middle ones, that the blur is "
                      "checked and estimated on", min=0.05, max=1.0),
    }

    def equalise(self, left, right):
        bl, br = row_band(left, self.rows), row_band(right, self.rows)
        rl, rr = detail_ratios(bl), detail_ratios(br)      # each band's, read once
        if blur_apart(rl, rr) <= self.below and (
                self.blocking >= 1.0 or view_confidence("blocking", left, right) <= self.blocking):
            return None
        # the sharper view: more fine detail over the four directions
        swap = float(np.sum(rr)) > float(np.sum(rl))
        sharp, s, b, target = (right, br, bl, rl) if swap else (left, bl, br, rr)
        cov = estimate_covariance(s, b, target)
        if np.trace(cov) < 1e-3:
            return None
        return (left, blur(sharp, cov)) if swap else (blur(sharp, cov), right)



# ---------------------------------------------------------------------------------------
# denoise: a pair whose views differ in noise


def excess_noise(left: np.ndarray, right: np.ndarray, levels=None) -> tuple[float, bool]:
    """(sigma, right_noisier): the standard deviation (grey levels in [0, 1]) of the noise
    the noisier view carries beyond the other's, sqrt(sN^2 - sC^2) of the views' Immerkaer
    estimates (``confidence.noise_level``; ``levels``: the two, if already read): the
    texture both views share reads alike in both and cancels, so the difference is the
    added noise; a gain and an offset of a view leave it (an offset has no Laplacian; a
    gain scales the texture of one view only, which the square difference takes as a
    little noise)."""
    sl, sr = (noise_level(left), noise_level(right)) if levels is None else levels
    hi, lo = max(sl, sr), min(sl, sr)
    return float(np.sqrt(max(hi * hi - lo * lo, 0.0))), sr > sl


def smooth(image: np.ndarray, sigma: float, method: str, strength: float) -> np.ndarray:
    """``image`` smoothed against noise of ``sigma`` (grey levels in [0, 1]), float32 in
    [0, 1] of its shape: OpenCV's bilateral filter (5 x 5, spatial sigma 1.5 pixels) of range
    sigma ``strength`` x ``sigma`` (a step of the scene larger than that is kept), its
    non-local means (8-bit) of h = ``strength`` x ``sigma``, or a Gaussian whose width
    takes white noise's deviation down by ``strength``."""
    img = np.ascontiguousarray(image, np.float32)
    if method == "bilateral":
        out = cv2.bilateralFilter(img, 5, float(strength * sigma), 1.5,
                                  borderType=cv2.BORDER_REFLECT)
    elif method == "nlm":
        u8 = np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)
        h = float(strength * sigma * 255.0)
        out = (cv2.fastNlMeansDenoisingColored(u8, None, h, h, 3, 9) if img.ndim == 3
               else cv2.fastNlMeansDenoising(u8, None, h, 3, 9)).astype(np.float32) / 255.0
    else:
        # a Gaussian of width s keeps 1 / (2 sqrt(pi) s) of white noise's deviation
        s = max(float(strength) / (2.0 * np.sqrt(np.pi)), 0.3)
        out = cv2.GaussianBlur(img, (0, 0), s, borderType=cv2.BORDER_REFLECT)
    return np.clip(out, 0.0, 1.0).astype(np.float32)


class Denoise(Equaliser):
    """Smooths the noisier view of a pair against the noise it carries beyond the other's.

    Only a pair whose ``noise`` confidence reads above ``below`` (0.5: 0.62 to 0.66 under
    noise-8 on the tuning scenes, at most 0.43 under the other degradations and the paper's
    changes there) is touched; a bilateral filter of range 3 x the excess noise's sigma then
    takes most of the noise off that view and keeps the scene's larger steps. The other
    view is left as it is: smoothing it the same way too (``both``) lowered bad1 less on
    the tuning cells, and so did a Gaussian or non-local means (docs/fuzzy-fusion.md)."""

    name = "denoise"
    summary = "smooth the noisier view against its excess noise (bilateral, NLM or Gaussian)"
    parameters = {
        "below": gate("noise", 0.5),
        "method": Param(str, "bilateral", "the smoothing: bilateral, nlm (non-local means) "
                        "or gaussian", choices=("bilateral", "nlm", "gaussian")),
        "strength": Param(float, 3.0, "the bilateral range and NLM's h in units of the "
                          "excess noise's sigma; the Gaussian's reduction of it", min=0.1, max=10.0),
        "both": Param(bool, False, "smooth the other view the same way too (false: the "
                      "noisier view alone)"),
    }

    def equalise(self, left, right):
        levels = noise_level(left), noise_level(right)      # each view's, read once
        if noise_apart(*levels) <= self.below:
            return None
        sigma, right_noisier = excess_noise(left, right, levels)

        def view(image, noisier):
            return smooth(image, sigma, self.method, self.strength) if noisier or self.both else image
        return view(left, not right_noisier), view(right, right_noisier)


@hookimpl
def register_equalisers(register):
    register(Defocus)
    register(Denoise)
