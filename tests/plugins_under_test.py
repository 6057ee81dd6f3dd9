"""Deliberately wrong costs that the kit must catch (tests only)."""
import numpy as np
from fusionstereo_plugins.cost.difference import abs_terms

from fusionstereo.kinds.cost import TermCost
from fusionstereo.matching.support import grey


class _Base(TermCost):
    n_terms = 1
    parameters = {}

    def features(self, image):
        return grey(image)[None]

    def terms(self, fl, fr, d, out):
        abs_terms(fl, fr, d, out)

    def finish(self, sums, n):
        return np.exp(-(sums[0] / n) / 0.1)


class WrongGain(_Base):
    """SAD that claims gain invariance."""
    name = "wrong-gain"
    invariances = frozenset({"gain"})


class WrongRange(_Base):
    """Scores up to 1.5."""
    name = "wrong-range"

    def finish(self, sums, n):
        return 1.5 * super().finish(sums, n)

    def score(self, left, right, disparities, support):
        from fusionstereo.matching.support import Aggregator
        agg = Aggregator(support, left.shape[:2])
        fl, fr = self.features(left), self.features(right)
        ds = np.arange(disparities[0], disparities[1] + 1)
        vals = np.empty((len(ds),) + agg.region_shape, np.float32)
        buf = np.zeros((1,) + left.shape[:2], np.float32)
        for i, d in enumerate(ds):
            self.terms(fl, fr, int(d), buf)
            s = agg.sum(buf, int(d))
            v = self.finish(s[:-1], np.maximum(s[-1], 1))
            v[agg.undefined(s[-1])] = np.nan
            vals[i] = v
        from fusionstereo.matching.types import Scores
        return Scores(vals, ds, support.mode)


class WrongDisparity(_Base):
    """Compares left x with right x - d - 1: the best score sits one disparity too high."""
    name = "wrong-disparity"

    def terms(self, fl, fr, d, out):
        abs_terms(fl, fr, d + 1, out)
