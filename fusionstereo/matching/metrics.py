"""Error measures of a disparity map against ground truth (Middlebury conventions).

Over ground-truth-known pixels (optionally only non-occluded ones): a pixel is bad when its
error exceeds the threshold or when the result is unknown (NaN); density is the fraction of
pixels with a result; avgerr and rms are over pixels with both values known.
"""
from __future__ import annotations

import numpy as np

from .benchmarks import flat, score


def occlusion_from_disparities(gt_left: np.ndarray, gt_right: np.ndarray | None = None,
                               tolerance: float = 1.0) -> np.ndarray:
    """Non-occluded mask of the left view.

    With the right view's ground truth: a left-right check (|d_L(x) - d_R(x - d_L)| <= tol).
    Without it: left pixels hidden in the right view by a pixel of larger disparity landing
    on the same right column (a z-buffer forward warp).
    """
    H, W = gt_left.shape
    known = np.isfinite(gt_left)
    if gt_right is not None:
        xr = np.rint(np.arange(W)[None, :] - np.nan_to_num(gt_left)).astype(np.int64)
        inside = known & (xr >= 0) & (xr < W)
        back = gt_right[np.arange(H)[:, None], np.clip(xr, 0, W - 1)]
        with np.errstate(invalid="ignore"):
            return inside & np.isfinite(back) & (np.abs(back - gt_left) <= tolerance)
    d = np.nan_to_num(gt_left, nan=-np.inf)
    xr = np.rint(np.arange(W)[None, :] - np.where(known, gt_left, 0)).astype(np.int64)
    inside = known & (xr >= 0) & (xr < W)
    # the z-buffer: the largest disparity landing on each right pixel, by sorting the
    # landings by pixel (half the time of np.maximum.at's scatter)
    target = np.arange(H)[:, None] * W + np.clip(xr, 0, W - 1)
    where, value = target[inside], d[inside]
    order = np.argsort(where, kind="stable")
    where, value = where[order], value[order]
    zbuf = np.full(H * W, -np.inf)
    if where.size:
        starts = np.flatnonzero(np.r_[True, where[1:] != where[:-1]])
        zbuf[where[starts]] = np.maximum.reduceat(value, starts)
    return inside & (d >= zbuf[target] - tolerance)


def evaluate(disp: np.ndarray, gt: np.ndarray, mask: np.ndarray | None = None,
             thresholds=(0.5, 1.0, 2.0, 4.0)) -> dict[str, float]:
    """bad<t> (%), density (%), avgerr and rms (pixels) over known ground truth (& mask)."""
    if disp.shape != gt.shape:
        raise ValueError(f"disparity map {disp.shape} and ground truth {gt.shape} differ in size")
    region = np.isfinite(gt)
    if mask is not None:
        region &= mask
    n = int(region.sum())
    out: dict[str, float] = {"pixels": n}
    if n == 0:
        return out
    d, g = disp[region], gt[region]
    known = np.isfinite(d)
    err = np.abs(d - g)
    for t in thresholds:
        bad = (~known) | (err > t)
        out[f"bad{t:g}"] = 100.0 * float(bad.mean())
    out["density"] = 100.0 * float(known.mean())
    if known.any():
        out["avgerr"] = float(err[known].mean())
        out["rms"] = float(np.sqrt((err[known] ** 2).mean()))
    else:
        out["avgerr"] = out["rms"] = float("nan")
    return out


def evaluate_pair(disp: np.ndarray, pair, thresholds=(0.5, 1.0, 2.0, 4.0)) -> dict[str, float]:
    """Metrics over all known pixels, plus ``nonocc_*`` over non-occluded ones."""
    out = evaluate(disp, pair.gt, thresholds=thresholds)
    mask = pair.nonocc
    if mask is None:
        mask = occlusion_from_disparities(pair.gt, pair.gt_right)
    for k, v in evaluate(disp, pair.gt, mask, thresholds).items():
        out[f"nonocc_{k}"] = v
    official = score(disp, pair)            # the benchmark's own measures, for its datasets
    if official:
        out.update(flat(pair.benchmark, official))
    return out
