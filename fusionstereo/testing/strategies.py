"""Hypothesis strategies: textured images, stereo pairs with a known shift, radiometric maps.

Images are float32 in [0.15, 0.65] so that the transforms below keep them inside [0, 1].
"""
from __future__ import annotations

import cv2
import numpy as np
from hypothesis import strategies as st


def _texture(seed: int, h: int, w: int, color: bool) -> np.ndarray:
    rng = np.random.default_rng(seed)
    planes = []
    for _ in range(3 if color else 1):
        t = np.zeros((h, w), np.float32)
        for sigma, amp in ((0.7, 1.0), (2.0, 0.7)):
            t += amp * cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), sigma) * sigma
        t = (t - t.min()) / max(float(np.ptp(t)), 1e-6)
        planes.append(0.15 + 0.5 * t)
    img = np.stack(planes, axis=-1) if color else planes[0]
    return img.astype(np.float32)


@st.composite
def textured_images(draw, min_side=16, max_side=40, color=None):
    """Band-limited noise images, H x W or H x W x 3."""
    h = draw(st.integers(min_side, max_side))
    w = draw(st.integers(min_side, max_side))
    c = draw(st.booleans()) if color is None else color
    return _texture(draw(st.integers(0, 2**31 - 1)), h, w, c)


@st.composite
def stereo_pairs(draw, max_disparity=6, color=None):
    """(left, right, d): a textured pair where left pixel x is right pixel x - d exactly."""
    d = draw(st.integers(0, max_disparity))
    h = draw(st.integers(20, 32))
    w = draw(st.integers(28, 40))
    c = draw(st.booleans()) if color is None else color
    wide = _texture(draw(st.integers(0, 2**31 - 1)), h, w + max_disparity, c)
    pad = max_disparity
    right = np.ascontiguousarray(wide[:, pad:pad + w])
    left = np.ascontiguousarray(wide[:, pad - d:pad - d + w])
    return left, right, d


def _monotonic_map(rng):
    knots = np.sort(rng.uniform(0, 1, 6))
    ys = np.sort(rng.uniform(0, 1, 6)) + np.linspace(0, 0.5, 6)   # strictly increasing
    xs = np.concatenate([[0.0], knots, [1.0]])
    ys = np.concatenate([[0.0], ys, [ys[-1] + 0.1]])
    ys = ys / ys[-1]
    return lambda im: np.interp(im, xs, ys).astype(np.float32)


def _bijective_map(rng):
    perm = rng.permutation(256)
    def f(im):
        q = np.clip(np.rint(im * 255), 0, 255).astype(int)
        return (perm[q] / 255.0).astype(np.float32)
    return f


@st.composite
def radiometric_transforms(draw, kind: str):
    """(description, function image -> image) of one kind of change of the grey levels:
    bias, gain, gamma, monotonic (any strictly increasing map), bijective (any one-to-one
    map of 8-bit levels) or colour-gain (independent gains per channel)."""
    if kind == "bias":
        b = draw(st.floats(-0.12, 0.3))
        return f"bias {b:+.3f}", lambda im: (im + b).astype(np.float32)
    if kind == "gain":
        g = draw(st.floats(0.4, 1.5))
        return f"gain x{g:.3f}", lambda im: (im * g).astype(np.float32)
    if kind == "gamma":
        g = draw(st.floats(0.4, 2.5))
        return f"gamma {g:.3f}", lambda im: (im ** g).astype(np.float32)
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    if kind == "monotonic":
        return "a random strictly increasing map", _monotonic_map(rng)
    if kind == "bijective":
        return "a random permutation of the 256 grey levels", _bijective_map(rng)
    if kind == "colour-gain":
        gains = np.asarray([draw(st.floats(0.5, 1.5)) for _ in range(3)], np.float32)
        def f(im):
            return (im * gains).astype(np.float32) if im.ndim == 3 else (im * gains[1]).astype(np.float32)
        return f"channel gains {np.round(gains, 3).tolist()}", f
    raise ValueError(f"unknown transform kind {kind!r}")
