"""Winner takes all: the disparity of the best score, with optional parabola sub-pixel."""
from __future__ import annotations

import numpy as np

from fusionstereo import Param, ParameterError, Selector


def best_of(values: np.ndarray, disparities: np.ndarray, subpixel: bool) -> np.ndarray:
    """Disparity of the highest value along axis 0, NaN skipped; all-NaN -> NaN.

    Ties go to the smallest disparity. With ``subpixel`` a parabola through the best value
    and its two neighbours moves the result by at most half a pixel.
    """
    filled = np.where(np.isnan(values), -np.inf, values)
    idx = np.argmax(filled, axis=0)
    best = np.take_along_axis(filled, idx[None], 0)[0]
    out = disparities[idx].astype(np.float32)
    if subpixel and len(disparities) >= 3:
        i = np.clip(idx, 1, len(disparities) - 2)
        lo = np.take_along_axis(filled, (i - 1)[None], 0)[0]
        mid = np.take_along_axis(filled, i[None], 0)[0]
        hi = np.take_along_axis(filled, (i + 1)[None], 0)[0]
        with np.errstate(invalid="ignore"):
            den = lo - 2 * mid + hi
        inner = (idx == i) & np.isfinite(lo) & np.isfinite(hi) & (den < -1e-12)
        with np.errstate(invalid="ignore", divide="ignore"):
            off = np.where(inner, 0.5 * (lo - hi) / np.where(inner, den, 1.0), 0.0)
        out = out + np.clip(off, -0.5, 0.5).astype(np.float32)
    out[~np.isfinite(best)] = np.nan
    return out


class Argmax(Selector):
    """Winner takes all: the disparity of the highest score of one input (ties: smallest)."""

    name = "argmax"
    summary = "winner takes all on one input, NaN skipped, optional parabola sub-pixel"
    parameters = {
        "input": Param(str, None, "which fused input (default: the only, or the first)",
                       nullable=True),
        "subpixel": Param(bool, False, "refine by a parabola through the best three scores"),
    }

    def select(self, inputs, disparities):
        key = self.input or next(iter(inputs))
        if key not in inputs:
            raise ParameterError(
                f"selector 'argmax': no input {key!r}; inputs: {', '.join(inputs)}")
        return best_of(inputs[key], disparities, self.subpixel), {}
