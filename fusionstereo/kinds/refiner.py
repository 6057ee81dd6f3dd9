"""The refiner contract: post-processing of a disparity map."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, ClassVar

import numpy as np

from ..matching.types import Segmentation, StereoPair
from ..plugin.base import Plugin


@dataclass
class RefineContext:
    """What a refiner may use: the pair, the left segmentation (or None), the right view's
    disparity map computed on demand (right x matches left x + d), and the scores."""

    pair: StereoPair
    segmentation: Segmentation | None
    right_disparity: Callable[[], np.ndarray]
    seed: int = 0
    extras: dict = field(default_factory=dict)


class Refiner(Plugin):
    """``refine(disparity, context) -> disparity``: H x W float32 maps, NaN unknown.

    ``needs_right`` declares that it calls ``context.right_disparity()``.
    """

    kind: ClassVar[str] = "refiner"
    needs_right: ClassVar[bool] = False

    def refine(self, disparity: np.ndarray, context: RefineContext) -> np.ndarray:
        raise NotImplementedError
