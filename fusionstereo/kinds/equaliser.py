"""The equaliser contract: the views the costs see, made alike where the pair's views differ.

An equaliser runs before the costs, on the pair's views (float32 in [0, 1], H x W or H x W x
3). ``equalise(left, right)`` returns the (left, right) views the costs score, of the same
shapes, or None when the pair needs nothing (the pipeline then scores the views as they are,
at no cost beyond the check). The segmenter, the fuser's confidences and the refiners keep
the original views: only the costs see the equalised pair.

Import from the package root: ``from fusionstereo import Equaliser``.
"""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..plugin.base import Plugin


class Equaliser(Plugin):
    kind: ClassVar[str] = "equaliser"

    def equalise(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        raise NotImplementedError
