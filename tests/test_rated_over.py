"""The rated path written over its first score's plane (a one-shot match's fused volume in
a cost's memory): on generated rule bases, the same bytes as rated into a volume of its own,
in the first score's memory where the confidences are the pair's own, and in a volume of its
own (the scores left as they were) where they are per region or the first score may not be
written over."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from test_rated_generated import rule_bases

from fusionstereo.fuzzy import rated

# more regions than two of the blocks the kernel copies, and a last block of a few
D, N = 3, 2 * rated.BLOCK + 77


def _planes(per_region, pair, rng):
    """Scores (D x N, out of range and NaN in places) and confidences (1 x N: one value for
    the pair's, else one per region)."""
    planes, pairs = [], iter(pair)
    for r in per_region:
        if not r:
            p = rng.uniform(-0.1, 1.1, (D, N)).astype(np.float32)
            p.flat[rng.integers(p.size, size=5)] = np.nan
        else:
            p = np.full((1, N), rng.random(), np.float32) if next(pairs) else \
                rng.random((1, N)).astype(np.float32)
        planes.append(p)
    return planes


@settings(max_examples=30, deadline=None)
@given(case=rule_bases(), seed=st.integers(0, 2 ** 16),
       first=st.sampled_from(["own", "shared", "strided", "read-only"]))
def test_rated_over_the_first_score_gives_the_same_bytes(case, seed, first):
    """``first``: the first score a C-contiguous volume of its own, the second score's memory
    too, in Fortran order, or read-only beside writable others (the last three not written
    over)."""
    system, per_region, pair = case
    planes = _planes(per_region, pair, np.random.default_rng(seed))
    if first == "shared":
        planes[1] = planes[0]
    elif first == "strided":
        planes[0] = np.asfortranarray(planes[0])
    elif first == "read-only":
        planes[0].flags.writeable = False
    want = rated.rate(system, [p.copy() for p in planes])
    before = planes[0].copy()
    got = rated.rate(system, planes, over=True)
    assert got.tobytes() == want.tobytes()
    if first == "own" and all(pair):
        assert np.shares_memory(got, planes[0])
    else:
        assert not np.shares_memory(got, planes[0])
        assert np.array_equal(planes[0], before, equal_nan=True)
