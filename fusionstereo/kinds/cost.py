"""The cost contract and a base class that turns per-pixel terms into scores.

A cost plugin scores every (support region, disparity) of a pair: ``score(left, right,
disparities, support) -> Scores`` with similarities in [0, 1], 1 = best, NaN where the
region does not land inside the right image. :class:`TermCost` does the looping and the
aggregation; a subclass gives

- ``features(image) -> array``: what it compares (grey levels, gradients, census codes ...),
  computed once per view;
- ``n_terms`` and ``terms(fl, fr, d, out)``: fill ``out`` (n_terms x H x W float32) with
  per-pixel terms of left pixels against right pixels x - d (any value where x - d is
  outside the right image: those columns are ignored);
- ``finish(sums, count) -> similarity``: from the sums of the terms over each region and the
  number of pixels summed.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import ClassVar

import numpy as np

from ..matching.support import Aggregator
from ..matching.threads import n_threads
from ..matching.types import Scores, Support
from ..plugin.base import Plugin

# Closed vocabulary of invariances a cost may declare (docs/conventions.md).
INVARIANCES = frozenset({
    "bias",        # I -> I + b on one view
    "gain",        # I -> g I
    "gamma",       # I -> I ** g
    "monotonic",   # any strictly increasing map of grey levels
    "bijective",   # any one-to-one map of grey levels
    "colour-gain", # independent gains per colour channel
})


class Cost(Plugin):
    """A matching cost. Subclasses declare ``invariances`` from :data:`INVARIANCES`.

    ``row_reach``: how many rows above and below a pixel its features look at (a census
    window's half height; 0 for grey levels), so that a tall pair can be scored in strips of
    rows with that many rows of margin (plus the support's radius). None: the features depend
    on the whole image (a rank over all pixels), and the cost is always scored whole.

    ``right_view``: its score at (x, d) is also the right view's score at (x - d, d), so the
    right view's disparities can be read from the same volume (a left-right check then needs
    no second match).
    """

    kind: ClassVar[str] = "cost"
    invariances: ClassVar[frozenset] = frozenset()
    row_reach: int | None = None
    right_view: bool = True

    def score(self, left: np.ndarray, right: np.ndarray, disparities: tuple[int, int],
              support: Support) -> Scores:
        raise NotImplementedError


class TermCost(Cost):
    """A cost whose score is a function of sums of per-pixel terms over the region."""

    n_terms: ClassVar[int] = 1

    def features(self, image: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def terms(self, fl: np.ndarray, fr: np.ndarray, d: int, out: np.ndarray) -> None:
        raise NotImplementedError

    def finish(self, sums: np.ndarray, count: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def score(self, left, right, disparities, support):
        fl, fr = self.features(left), self.features(right)
        agg = Aggregator(support, left.shape[:2])
        return score_terms(self, fl, fr, disparities, agg)


def score_terms(cost: TermCost, fl, fr, disparities, agg: Aggregator) -> Scores:
    """Run ``cost.terms`` at every disparity, aggregate, finish; threads share disparities."""
    dmin, dmax = disparities
    ds = np.arange(dmin, dmax + 1)
    H, W = agg.shape
    values = np.empty((len(ds),) + agg.region_shape, np.float32)
    nt = n_threads()

    def work(chunk):
        buf = np.zeros((cost.n_terms, H, W), np.float32)
        for i in chunk:
            d = int(ds[i])
            cost.terms(fl, fr, d, buf)
            sums = agg.sum(buf, d)
            count = sums[-1]
            with np.errstate(invalid="ignore", divide="ignore"):
                sim = cost.finish(sums[:-1], np.maximum(count, 1.0))
            sim = np.clip(sim, 0.0, 1.0)
            sim[agg.undefined(count)] = np.nan
            values[i] = sim

    chunks = [range(i, len(ds), nt) for i in range(nt)]
    if nt == 1 or len(ds) < 2:
        work(range(len(ds)))
    else:
        with ThreadPoolExecutor(nt) as ex:
            list(ex.map(work, chunks))
    return Scores(values, ds, agg.mode)
