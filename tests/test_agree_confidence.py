"""agree:COST, where a cost's winners hold left against right around a pixel against the
other costs': its per-pixel agreement against lr:COST's, a known answer on a generated
volume, and what it does not see (a cost's own units: any increasing map of its scores)."""
import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionstereo.matching.types import FuseContext, Support
from fusionstereo_plugins.fuser import agreement, confidence

from fixtures import RAMP, holed_volume

SUPPORT = Support(mode="pixels", radius=1)


def _reference(v, ds):
    """The per-pixel agreement by loops: the left winner (the largest finite score, the
    smaller disparity on ties) against the right view's at x - d (clipped to the image), whose
    scores at disparity ds[i] are the left pixel x + ds[i]'s; none there: no agreement."""
    D, H, W = v.shape
    b = np.where(np.isfinite(v), v, -np.inf)
    out = np.full((H, W), np.nan)
    for y in range(H):
        for x in range(W):
            if not np.isfinite(v[:, y, x]).any():
                continue
            d = ds[int(np.argmax(b[:, y, x]))]
            xr = min(max(x - d, 0), W - 1)
            right = [b[i, y, xr + ds[i]] if 0 <= xr + ds[i] < W else -np.inf for i in range(D)]
            out[y, x] = float(np.isfinite(max(right)) and abs(ds[int(np.argmax(right))] - d) <= 1)
    return out


def _box_reference(agree, r):
    """The box share by loops: the mean of the finite values of the window inside the image."""
    H, W = agree.shape
    out = np.full((H, W), np.nan)
    for y in range(H):
        for x in range(W):
            if np.isnan(agree[y, x]):
                continue
            win = agree[max(0, y - r):y + r + 1, max(0, x - r):x + r + 1]
            out[y, x] = np.nanmean(win)
    return out


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2 ** 16), D=st.integers(1, 9), H=st.integers(1, 12),
       W=st.integers(1, 20), holes=st.floats(0.0, 0.6), lo=st.integers(-3, 3),
       radius=st.integers(1, 5))
def test_agreement_is_lr_and_its_box_share_the_loops(seed, D, H, W, holes, lo, radius):
    """On random volumes with NaN holes (also whole pixels) and any disparity range: the
    kernel's per-pixel agreement is the loops', NaN where every score is, and lr:COST's
    where no score is NaN; its box share is the loops'."""
    rng = np.random.default_rng(seed)
    v = holed_volume(rng, D, H, W, holes)
    ds = np.arange(lo, lo + D)
    got = agreement.agreement(v, ds)
    np.testing.assert_array_equal(got, _reference(v, ds))
    full = rng.random((D, H, W)).astype(np.float32)
    np.testing.assert_array_equal(agreement.agreement(full, ds),
                                  confidence.curve_confidence("lr", full, ds))
    np.testing.assert_allclose(agreement.boxed_share(got, radius), _box_reference(got, radius),
                               atol=1e-6)


def _peaked(H, W, D, disparity):
    """Scores peaked at ``disparity`` (H x W) and falling linearly away from it."""
    d = np.arange(D)[:, None, None]
    return (1.0 - np.abs(d - disparity[None]) / D).astype(np.float32)


def test_a_cost_wrong_on_a_block_loses_there_and_only_there():
    """Two costs peaked at the true disparity 3 everywhere, one of them at 9 on a block of
    10 x 10 (columns 20 to 29): the right view's winners of the block's left six columns
    (x - 9, whose own pixel x - 6 is outside the block) are 3, a tie won by the smaller
    disparity, so those 60 pixels disagree and every other pixel agrees (the block's right
    four columns see their own scores' 9 from x - 9). agree:COST is then 1 for the other cost
    everywhere and, for the wrong one, its box share of that map."""
    H, W, D = 30, 40, 12
    good = _peaked(H, W, D, np.full((H, W), 3))
    wrong = np.full((H, W), 3)
    wrong[10:20, 20:30] = 9
    bad = _peaked(H, W, D, wrong)
    want = np.ones((H, W), np.float32)
    want[10:20, 20:26] = 0.0
    np.testing.assert_array_equal(agreement.agreement(bad), want)
    rel = agreement.relative({"good": (good, None), "bad": (bad, None)})
    assert rel["good"].min() == 1.0
    np.testing.assert_allclose(rel["bad"], _box_reference(want, agreement.RADIUS), atol=1e-6)
    assert rel["bad"][15, 22] == np.float32(27 / 81)      # 54 of the box's 81 disagree


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2 ** 16), D=st.integers(2, 8), H=st.integers(2, 12),
       W=st.integers(2, 16), power=st.sampled_from([0.5, 2.0, 3.0]),
       scale=st.sampled_from([0.25, 4.0]))
def test_no_cost_units_enter(seed, D, H, W, power, scale):
    """Scores of any increasing map of a cost's (a power, a scale) have the same winners, so
    the same agree:COST; every pixel's largest is 1 and all are in [0, 1]."""
    rng = np.random.default_rng(seed)
    # distinct levels, so that no map merges two scores into a tie
    a = (rng.permutation(D * H * W).reshape(D, H, W) / (D * H * W)).astype(np.float32)
    b = rng.random((D, H, W)).astype(np.float32)
    one = agreement.relative({"a": (a, None), "b": (b, None)})
    moved = agreement.relative({"a": ((a ** power * scale).astype(np.float32), None), "b": (b, None)})
    for c in one:
        np.testing.assert_array_equal(one[c], moved[c])
        assert 0.0 <= one[c].min() and one[c].max() <= 1.0
    np.testing.assert_array_equal(np.maximum(one["a"], one["b"]), 1.0)


def test_a_segment_volume_singles_no_cost_out():
    """Segment support has no right view's winners: every cost reads 1."""
    v = np.random.default_rng(1).random((5, 40)).astype(np.float32)
    rel = agreement.relative({"census": (v, None), "zncc": (v * 0.5, None)})
    assert all(np.array_equal(r, np.ones(40, np.float32)) for r in rel.values())


def _views(seed, shift=5, noise=0.0):
    rng = np.random.default_rng(seed)
    big = cv2.GaussianBlur(rng.standard_normal((40, 72 + shift)).astype(np.float32), (0, 0), 1.0)
    big = np.clip(0.5 + 0.12 * big / max(float(big.std()), 1e-6), 0.2, 0.8).astype(np.float32)
    left, right = big[:, :-shift], big[:, shift:].copy()
    if noise:
        right = right + rng.normal(0, noise, right.shape).astype(np.float32)
    return left, right


def test_the_fuser_reads_it_per_pixel_and_only_where_a_rule_can_fire(registry, rulebase_file):
    """A rule base whose rules on each cost fire where its agree:COST is High: the fused
    score is, at each pixel, the mean of the costs weighted by it (the exact rule base's);
    fusion-learned reads none, so the default never measures it (tests/test_learn_fusion.py:
    nor does a rule base the recipe writes with a pixel lean, on a clean pair)."""
    from fusionstereo import fuzzy
    left, right = _views(3, noise=0.05)
    scores = {c: registry.create("cost", c, {}).score(left, right, (0, 10), SUPPORT)
              for c in ("census", "zncc")}
    rb = rulebase_file([f"if {c} is {t} and agree:{c} is High then score is {t}"
                        for c in ("census", "zncc") for t in ("Low", "High")],
                       inputs={n: RAMP for n in ("census", "zncc", "agree:census", "agree:zncc")})
    out = registry.create("fuser", "fuzzy", {"rulebase": str(rb)}).fuse(
        scores, FuseContext(left, right, SUPPORT))["score"]
    rel = agreement.relative({c: (s.values, s.disparities) for c, s in scores.items()})
    c, z = scores["census"].values, scores["zncc"].values
    want = (rel["census"] * c + rel["zncc"] * z) / (rel["census"] + rel["zncc"])
    seen = np.isfinite(want) & np.isfinite(out)
    assert seen.mean() > 0.8 and (rel["census"] < 1).any() and (rel["zncc"] < 1).any()
    np.testing.assert_allclose(out[seen], want[seen], atol=1e-5)
    assert not any(v.name.startswith("agree:") for v in fuzzy.load("fusion-learned").inputs)
