"""Data passed between stages and handed to plugins. Images are float32 in [0, 1], H x W or
H x W x 3."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..plugin.errors import InputError
from .calibration import Calibration
from .pairmeta import adopt


def array_key(*arrays: np.ndarray | None) -> str:
    """A content hash of arrays (shape, dtype and bytes): equal inputs give equal keys."""
    h = hashlib.sha1()
    for a in arrays:
        if a is None:
            h.update(b"none")
            continue
        a = np.ascontiguousarray(a)
        h.update(f"{a.shape}{a.dtype}".encode())
        h.update(a.reshape(-1).view(np.uint8))      # the buffer itself, not a copy of it
    return h.hexdigest()[:16]


@dataclass
class StereoPair:
    """A rectified pair; the left view is the reference (left x matches right x - d).

    ``disparities`` is the inclusive integer range (dmin, dmax) to search. ``gt`` and
    ``gt_right`` are ground-truth disparities of the left and right views in pixels, NaN where
    unknown; ``nonocc`` is a boolean mask of non-occluded left pixels, when known;
    ``calibration`` turns disparities into metres, when known (it plays no part in matching).

    What a benchmark's dataset adds for its official scoring
    (:mod:`fusionstereo.matching.benchmarks`): ``benchmark`` (middlebury, kitti2015,
    kitti2012, eth3d), ``split`` (training, test), ``resolution`` (Q, H, F), ``ndisp``
    (calib.txt's), ``integer_truth`` (calib.txt's isint: results are rounded before scoring),
    ``nonocc_source`` (where ``nonocc`` comes from), ``foreground`` (KITTI 2015's obj_map >
    0), the other ground truths it scores on (``gt_noc``: KITTI's disp_noc; ``gt_full``,
    ``nonocc_full``: MiddEval3's trainingF; ``gt_refl_noc``, ``gt_refl_all``: KITTI 2012's
    reflective regions) and ``upload``, the result's place in the benchmark's upload.
    ``meta`` shows them under the keys of :mod:`fusionstereo.matching.pairmeta`, beside any
    other key a plugin stores.
    """

    left: np.ndarray
    right: np.ndarray
    disparities: tuple[int, int]
    gt: np.ndarray | None = None
    gt_right: np.ndarray | None = None
    nonocc: np.ndarray | None = None
    name: str = "pair"
    calibration: Calibration | None = None
    meta: dict = field(default_factory=dict, repr=False)
    _key: str | None = field(default=None, repr=False)
    benchmark: str | None = None
    split: str | None = None
    resolution: str | None = None
    ndisp: int | None = None
    integer_truth: bool = False
    nonocc_source: str | None = None
    foreground: np.ndarray | None = field(default=None, repr=False)
    gt_noc: np.ndarray | None = field(default=None, repr=False)
    gt_full: np.ndarray | None = field(default=None, repr=False)
    nonocc_full: np.ndarray | None = field(default=None, repr=False)
    gt_refl_noc: np.ndarray | None = field(default=None, repr=False)
    gt_refl_all: np.ndarray | None = field(default=None, repr=False)
    upload: str | None = None

    def __post_init__(self):
        self.meta = adopt(self, self.meta)

    @property
    def shape(self) -> tuple[int, int]:
        return self.left.shape[:2]

    @property
    def key(self) -> str:
        if self._key is None:
            self._key = array_key(self.left, self.right) + f":{self.disparities}"
        return self._key

    def validate(self) -> "StereoPair":
        check_image(self.left, "left image")
        check_image(self.right, "right image")
        kinds = ["colour" if im.ndim == 3 and im.shape[2] == 3 else "grey"
                 for im in (self.left, self.right)]
        if self.left.shape[:2] == self.right.shape[:2] and kinds[0] != kinds[1]:
            raise InputError(f"the left view is {kinds[0]} and the right view {kinds[1]}; both "
                             "grey or both colour expected")
        if self.left.shape != self.right.shape:
            raise InputError(
                f"left and right images differ in size: {self.left.shape[:2][::-1]} vs "
                f"{self.right.shape[:2][::-1]} (W x H); a rectified pair of equal size is expected")
        check_disparities(self.disparities, self.left.shape[1])
        return self


def check_image(img: np.ndarray, what: str) -> None:
    if not isinstance(img, np.ndarray) or img.ndim not in (2, 3) or (
            img.ndim == 3 and img.shape[2] not in (1, 3)):
        shape = getattr(img, "shape", None)
        raise InputError(f"{what}: expected an H x W or H x W x 3 array, got shape {shape}")
    if img.shape[0] < 2 or img.shape[1] < 2:
        raise InputError(f"{what}: image of size {img.shape[:2]} is too small")
    if not np.isfinite(img).all():
        bad = int((~np.isfinite(img)).sum())
        raise InputError(f"{what}: {bad} NaN or inf pixel values; finite values in [0, 1] expected")


def check_disparities(disparities, width: int) -> tuple[int, int]:
    try:
        dmin, dmax = (int(v) for v in disparities)
    except (TypeError, ValueError):
        raise InputError(f"disparity range {disparities!r}: expected two integers MIN:MAX") from None
    if dmax < dmin:
        raise InputError(f"disparity range {dmin}:{dmax} is empty; MIN <= MAX expected")
    if dmax - dmin + 1 > width or abs(dmin) >= width or abs(dmax) >= width:
        raise InputError(
            f"disparity range {dmin}:{dmax} is wider than the image ({width} pixels)")
    return dmin, dmax


def to_float_image(img: np.ndarray) -> np.ndarray:
    """uint8/uint16/float image -> float32 in [0, 1] (H x W or H x W x 3)."""
    if img.ndim == 3 and img.shape[2] == 4:
        img = img[..., :3]
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    if img.dtype == np.uint8:
        return img.astype(np.float32) / 255.0
    if img.dtype == np.uint16:
        return img.astype(np.float32) / 65535.0
    return np.asarray(img, dtype=np.float32)


@dataclass
class Segmentation:
    """Labels 0..n-1 of the left image, shape H x W, int32."""

    labels: np.ndarray
    n: int
    key: str = ""

    @classmethod
    def from_labels(cls, labels: np.ndarray, key: str = "") -> "Segmentation":
        # Relabel to 0..n-1 so aggregation arrays are dense: each label becomes its rank
        # among the labels present (np.unique's inverse), by a count where the labels are
        # small non-negative integers (every built-in segmenter's; no sort), else by
        # np.unique.
        labels = np.asarray(labels)
        if labels.size == 0:
            return cls(labels.astype(np.int32), 0, key)
        if (np.issubdtype(labels.dtype, np.integer) and labels.min() >= 0
                and labels.max() < 4 * labels.size):
            present = np.bincount(labels.ravel()) > 0
            if present.all():
                dense = labels.astype(np.int32)
            else:
                dense = (np.cumsum(present) - 1).astype(np.int32)[labels]
        else:
            _, inverse = np.unique(labels, return_inverse=True)
            dense = inverse.reshape(labels.shape).astype(np.int32)
        return cls(dense, int(dense.max()) + 1, key)


@dataclass
class Support:
    """Where a cost aggregates.

    ``mode='segments'``: one score per segment and disparity (values shape D x S).
    ``mode='pixels'``: one score per pixel from a (2 radius + 1)^2 window around it, cut to the
    pixel's own segment when ``bounded`` (values shape D x H x W).
    A score is NaN when less than ``min_overlap`` of the region lands inside the right image.
    """

    mode: str = "segments"
    radius: int = 4
    bounded: bool = True
    min_overlap: float = 0.5
    segmentation: Segmentation | None = None

    def token(self) -> str:
        seg = self.segmentation.key if self.segmentation is not None else "-"
        return f"{self.mode}:{self.radius}:{self.bounded}:{self.min_overlap}:{seg}"


@dataclass
class Scores:
    """Similarities in [0, 1] (1 = best), NaN where not computable.

    ``values`` has shape (D, S) in segment mode or (D, H, W) in pixel mode; ``disparities``
    holds the D disparities of the first axis.
    """

    values: np.ndarray
    disparities: np.ndarray
    mode: str

    @property
    def region_shape(self) -> tuple[int, ...]:
        return self.values.shape[1:]


@dataclass
class DisparityMap:
    """Left-view disparities in pixels, H x W float32, NaN where unknown; ``confidence``:
    H x W in [0, 1] (1 = surest) when the method gives one, else None."""

    values: np.ndarray
    timings: dict[str, float] = field(default_factory=dict)
    extras: dict = field(default_factory=dict)
    confidence: np.ndarray | None = None

    @property
    def density(self) -> float:
        return float(np.isfinite(self.values).mean())


@dataclass
class ConditionContext:
    view: str = "right"
    disparity: np.ndarray | None = None
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))


@dataclass
class RefineContext:
    """What a refiner may use: the pair, the left segmentation (or None), the right view's
    disparity map computed on demand (right x matches left x + d), and the scores and fused
    inputs where the match keeps them (``extras``; empty in strips, on the 8-bit path, and
    the scores once a match that owns them has fused them)."""

    pair: StereoPair
    segmentation: Segmentation | None
    right_disparity: Callable[[], np.ndarray]
    seed: int = 0
    extras: dict = field(default_factory=dict)


@dataclass
class FuseContext:
    """What a fuser that declares ``uses_views`` gets beside the scores.

    ``left``, ``right``: the views (H' x W or H' x W x 3 float32), ``support``: the support
    the scores were aggregated over, ``rows``: (first, end) rows of ``left`` that the scores
    cover, when the pair is matched in strips of rows (None: all; the views then hold a
    margin of rows around the strip, so that windows see what they would whole); ``pair``:
    the whole pair's (left, right) views when these are a strip's, for measures of the pair
    (None: ``left`` and ``right`` are whole); ``spare``: the scores' volumes are the match's
    own and nothing reads them after the fuser, which may write its output over one of them
    rather than touch a new volume.
    """

    left: np.ndarray
    right: np.ndarray
    support: object
    rows: tuple[int, int] | None = None
    pair: tuple[np.ndarray, np.ndarray] | None = None
    spare: bool = False

    def whole(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole pair's (left, right) views, in strips as whole."""
        return (self.left, self.right) if self.pair is None else self.pair

    def cut(self, plane: np.ndarray) -> np.ndarray:
        """An H' x W plane of the views cut to the rows the scores cover."""
        return plane if self.rows is None else plane[self.rows[0]:self.rows[1]]
