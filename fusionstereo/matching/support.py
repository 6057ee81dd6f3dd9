"""Aggregation of per-pixel terms over support regions, shared by every cost.

A cost computes, for one disparity d, K per-pixel terms of the left image (for example
|L - R_d|, or L, R_d and L*R_d). These kernels sum them over each segment (segment mode) or
over a window around each pixel, optionally cut to the pixel's segment with cross-shaped
arms (pixel mode). Left pixel x pairs with right pixel x - d; columns where x - d falls
outside the right image are excluded and counted, so a score can be NaN where too little of
its region lands inside the right image.
"""
from __future__ import annotations

import cv2
import numpy as np
from numba import njit

LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)  # ITU-R BT.601


def grey(img: np.ndarray) -> np.ndarray:
    """H x W x 3 -> H x W luma (BT.601 weights); H x W passes through. float32."""
    if img.ndim == 2:
        return np.ascontiguousarray(img, dtype=np.float32)
    return np.ascontiguousarray(img[..., :3] @ LUMA, dtype=np.float32)


def valid_columns(width: int, d: int) -> tuple[int, int]:
    """Left columns [x0, x1) whose match x - d lies inside the right image."""
    return max(0, d), min(width, width + d)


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
    """Arm lengths (left, right, up, down) per pixel: up to ``radius`` within the same label."""
    H, W = labels.shape
    arms = np.zeros((4, H, W), np.int32)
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


@njit(cache=True, nogil=True)
def cross_sums(terms, arms, x0, x1):
    """Sum terms (K x H x W) over each pixel's cross-based support -> (K+1) x H x W.

    The support of p is the union of the horizontal arms of the pixels on p's vertical arm.
    Columns outside [x0, x1) contribute nothing; the last plane counts the pixels summed.
    """
    K, H, W = terms.shape
    out = np.zeros((K + 1, H, W), np.float32)
    row = np.zeros(W + 1, np.float64)
    # vertical prefix sums of the horizontal sums, row by row (contiguous access)
    q = np.zeros((H + 1, W), np.float64)
    for k in range(K + 1):
        for y in range(H):
            row[0] = 0.0
            for x in range(W):
                v = 0.0
                if x >= x0 and x < x1:
                    v = 1.0 if k == K else terms[k, y, x]
                row[x + 1] = row[x] + v
            for x in range(W):
                q[y + 1, x] = q[y, x] + row[x + arms[1, y, x] + 1] - row[x - arms[0, y, x]]
        for y in range(H):
            for x in range(W):
                out[k, y, x] = q[y + arms[3, y, x] + 1, x] - q[y - arms[2, y, x], x]
    return out


def box_sums(terms: np.ndarray, radius: int, x0: int, x1: int) -> np.ndarray:
    """Sum terms (K x H x W) over (2r+1)^2 windows, columns [x0, x1) only -> (K+1) x H x W."""
    K, H, W = terms.shape
    out = np.empty((K + 1, H, W), np.float32)
    size = (2 * radius + 1, 2 * radius + 1)
    mask = np.zeros((H, W), np.float32)
    mask[:, x0:x1] = 1.0
    for k in range(K):
        plane = terms[k] * mask if (x0 > 0 or x1 < W) else terms[k]
        out[k] = cv2.boxFilter(plane, -1, size, normalize=False, borderType=cv2.BORDER_CONSTANT)
    out[K] = cv2.boxFilter(mask, -1, size, normalize=False, borderType=cv2.BORDER_CONSTANT)
    return out


class Aggregator:
    """Sums terms over the regions of one support, for any disparity.

    ``totals`` is the number of pixels in each region when nothing is cut off by the right
    image border; ``min_overlap`` of it must be matched for a score to be defined.
    """

    def __init__(self, support, shape: tuple[int, int]):
        self.support = support
        self.shape = shape
        H, W = shape
        self.mode = support.mode
        if self.mode == "segments":
            if support.segmentation is None:
                raise ValueError("segment support needs a segmentation")
            self.labels = np.ascontiguousarray(support.segmentation.labels, dtype=np.int32)
            self.n = support.segmentation.n
            self.totals = np.bincount(self.labels.ravel(), minlength=self.n).astype(np.float64)
        elif self.mode == "pixels":
            self.arms = None
            if support.bounded and support.segmentation is not None:
                labels = np.ascontiguousarray(support.segmentation.labels, dtype=np.int32)
                self.arms = cross_arms(labels, int(support.radius))
            self.totals = self.sum(np.zeros((0, H, W), np.float32), 0)[-1]
        else:
            raise ValueError(f"support mode {self.mode!r}: 'segments' or 'pixels' expected")

    @property
    def region_shape(self) -> tuple[int, ...]:
        return (self.n,) if self.mode == "segments" else self.shape

    def sum(self, terms: np.ndarray, d: int) -> np.ndarray:
        """(K x H x W) terms at disparity d -> (K+1) x regions sums, last = matched count."""
        x0, x1 = valid_columns(self.shape[1], d)
        if self.mode == "segments":
            return segment_sums(terms, self.labels, self.n, x0, x1)
        if self.arms is not None:
            return cross_sums(terms, self.arms, x0, x1)
        return box_sums(terms, int(self.support.radius), x0, x1)

    def undefined(self, count: np.ndarray) -> np.ndarray:
        """Regions with too little of themselves inside the right image."""
        return count < self.support.min_overlap * self.totals - 1e-9
