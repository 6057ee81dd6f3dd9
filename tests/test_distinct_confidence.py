"""distinct:COST, how distinct a cost's winners are on a pair: against a plain reference, what
it reads (a shift the cost can match, noise it cannot) and what it does not (a gain and an
offset of a view, for the costs those leave alone)."""
import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionstereo import Scores
from fusionstereo.matching.types import FuseContext, Support
from fusionstereo_plugins.fuser import confidence, distinct

from fixtures import RAMP, holed_volume, term

SUPPORT = Support(mode="pixels", radius=1)
SHIFT = 5


def _reference(volume, ds, r=distinct.RADIUS):
    """The same share from numpy and the lr confidence: the box (of radius ``r``) is the
    mean of the window's finite scores inside the image, NaN where the pixel's own score is."""
    D, H, W = volume.shape
    k = 2 * r + 1
    finite = np.isfinite(volume)
    pad = ((0, 0), (r, r), (r, r))
    total = np.pad(np.where(finite, volume, 0.0), pad).astype(np.float64)
    count = np.pad(finite, pad).astype(np.float64)
    box_total = sum(total[:, i:i + H, j:j + W] for i in range(k) for j in range(k))
    box_count = sum(count[:, i:i + H, j:j + W] for i in range(k) for j in range(k))
    with np.errstate(invalid="ignore", divide="ignore"):
        boxed = np.where(finite & (box_count > 0), box_total / box_count, np.nan)
    boxed = boxed[:, distinct.sampled_rows(H)]
    agree = seen = 0
    for row in np.moveaxis(boxed, 1, 0):            # D x W per sampled row
        b = np.where(np.isfinite(row), row, -np.inf)
        for x in range(W):
            if not np.isfinite(row[:, x]).any():
                continue
            seen += 1
            d = ds[int(np.argmax(b[:, x]))]
            xr = min(max(x - d, 0), W - 1)
            # the right pixel's scores: disparity ds[i] at left pixel xr + ds[i]
            right = [b[i, xr + ds[i]] if 0 <= xr + ds[i] < W else -np.inf for i in range(D)]
            if np.isfinite(max(right)) and abs(ds[int(np.argmax(right))] - d) <= 1:
                agree += 1
    return agree / seen if seen else 0.0


def _views(seed, noise=0.0, shift=SHIFT):
    """A textured left view in [0.2, 0.8] and the right view: it shifted by ``shift`` pixels
    (the true disparity everywhere), with Gaussian noise of ``noise``."""
    rng = np.random.default_rng(seed)
    big = cv2.GaussianBlur(rng.standard_normal((48, 80 + shift)).astype(np.float32), (0, 0), 1.0)
    big = np.clip(0.5 + 0.12 * big / max(float(big.std()), 1e-6), 0.2, 0.8).astype(np.float32)
    left, right = big[:, :-shift], big[:, shift:].copy()   # right x - shift is left x
    if noise:
        right = right + rng.normal(0, noise, right.shape).astype(np.float32)
    return left, right


def _score(registry, cost, left, right):
    return registry.create("cost", cost, {}).score(left, right, (0, 12), SUPPORT)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2 ** 16), D=st.integers(2, 9), H=st.integers(1, 14),
       W=st.integers(1, 24), holes=st.floats(0.0, 0.6), lo=st.integers(-3, 3),
       radius=st.integers(0, 7))
def test_distinctness_equals_the_reference(seed, D, H, W, holes, lo, radius):
    """On random volumes with NaN holes (also whole pixels), any disparity range, the
    default box and any other: the kernel gives the numpy reference's share, in [0, 1], and
    the same twice."""
    rng = np.random.default_rng(seed)
    v = holed_volume(rng, D, H, W, holes)
    ds = np.arange(lo, lo + D)
    got = distinct.distinctness(v, ds)
    assert got == pytest.approx(_reference(v, ds), abs=1e-9)
    assert 0.0 <= got <= 1.0 and distinct.distinctness(v, ds) == got
    assert distinct.distinctness(v, ds, radius) == pytest.approx(_reference(v, ds, radius), abs=1e-9)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2 ** 16), gain=st.floats(0.5, 1.2), offset=st.floats(-0.08, 0.08),
       which=st.sampled_from(["left", "right"]))
def test_a_gain_and_an_offset_of_a_view_leave_census_and_zncc_as_they_are(
        registry, seed, gain, offset, which):
    """census (an order of grey levels) and zncc (a normalised correlation) do not see a gain
    and an offset of one view; so neither does their distinctness (zncc's to the rounding of
    its float scores: within 1e-3)."""
    left, right = _views(seed, noise=0.02)
    moved = (gain * left + offset, right) if which == "left" else (left, gain * right + offset)
    for cost, tol in (("census", 1e-12), ("zncc", 1e-3)):
        a, b = _score(registry, cost, left, right), _score(registry, cost, *moved)
        assert distinct.distinctness(b.values, b.disparities) == pytest.approx(
            distinct.distinctness(a.values, a.disparities), abs=tol)


def test_a_matchable_pair_reads_distinct_and_noise_lowers_it(registry):
    """Views that differ by a shift read as distinct (all pixels but the border's agree);
    more noise on one view lowers census's share step by step; two views of unrelated noise
    read lower still."""
    d = [distinct.distinctness(s.values, s.disparities) for s in (
        _score(registry, "census", *_views(4, noise=n)) for n in (0.0, 0.3, 0.5))]
    rng = np.random.default_rng(9)
    junk = _score(registry, "census", *(rng.random((2, 48, 80)).astype(np.float32)))
    d.append(distinct.distinctness(junk.values, junk.disparities))
    assert d[0] > 0.9 and d[0] > d[1] > d[2] > d[3], d


def test_the_fuser_reads_each_cost_over_the_most_distinct(registry, rulebase_file):
    """distinct:COST in a rule base: 1 for the most distinct of the pipeline's costs, the
    others' share over it, one value for the whole volume; a rule base that leans on it
    (a cost's rules fire only where it is High) follows the more distinct cost."""
    left, right = _views(2, noise=0.02)
    scores = {c: _score(registry, c, left, right) for c in ("census", "zncc")}
    rng = np.random.default_rng(5)
    scores["junk"] = Scores(rng.random(scores["census"].values.shape).astype(np.float32),
                            scores["census"].disparities, "pixels")
    shares = {c: distinct.distinctness(s.values, s.disparities) for c, s in scores.items()}
    rel = distinct.relative(shares)
    assert max(rel.values()) == 1.0 and rel["junk"] < 0.7
    lean = [term("High", "linsmf", 0.9, 1.0)]
    rb = rulebase_file([f"if {c} is {t} and distinct:{c} is High then score is {t}"
                        for c in ("census", "junk") for t in ("Low", "High")],
                       inputs={"census": RAMP, "junk": RAMP, "distinct:census": lean,
                               "distinct:junk": lean})
    fuser = registry.create("fuser", "fuzzy", {"rulebase": str(rb)})
    ctx = FuseContext(left, right, SUPPORT)
    two = {c: scores[c] for c in ("census", "junk")}
    out = fuser.fuse(two, ctx)["score"]
    census = scores["census"].values
    seen = np.isfinite(census) & np.isfinite(out)
    assert np.allclose(out[seen], census[seen], atol=1e-5)   # junk's rules never fire


def test_distinct_is_measured_only_where_a_rule_reading_it_can_fire(registry):
    """fusion-learned reads distinct:COST in its noisy and blocking corners only: on a pair
    that reads clean no rule reading it can fire, so it is not measured, and the fused
    volume equals the exact rule base's at any value of it; under noise it is needed."""
    from fusionstereo import fuzzy
    system = fuzzy.load("fusion-learned")
    names = [v.name for v in system.inputs]
    late = [i for i, n in enumerate(names) if n.startswith("distinct:")]
    assert late
    one = {n: np.full((1, 2, 3), 0.0, np.float32) for n in ("noise", "blur", "blocking")}
    clean = {names.index(n): p for n, p in one.items()}
    assert not any(distinct.needed(system, i, clean) for i in late)
    noisy = {**clean, names.index("noise"): np.full((1, 2, 3), 0.9, np.float32)}
    assert distinct.needed(system, names.index("distinct:census"), noisy)
    assert distinct.needed(system, names.index("distinct:gradient-sad"), noisy)
    left, right = _views(6)
    scores = {c: _score(registry, c, left, right) for c in ("census", "zncc", "gradient-sad")}
    out = registry.create("fuser", "fuzzy", {}).fuse(scores, FuseContext(left, right, SUPPORT))["score"]
    cut = (slice(None), slice(20, 23), slice(30, 34))
    conf = {n: confidence.view_confidence(n, left, right) for n in ("noise", "blur", "blocking")}
    assert conf["noise"] < 0.15 and conf["blocking"] < 0.35 and conf["blur"] < 0.2
    shape = scores["census"].values[cut].shape
    args = [scores[n].values[cut] if n in scores else np.full(shape, conf.get(n, 0.37))
            for n in names if n != "COST"]
    exact = system_without_template(system).evaluate_exact(*[a.ravel() for a in args])
    assert np.allclose(out[cut].ravel(), exact, atol=1e-5)


def system_without_template(system):
    from fusionstereo_plugins.fuser import following
    return following.following(system, ["census", "zncc", "gradient-sad"], "test")[0]


def test_a_segment_volume_singles_no_cost_out():
    """Segment support has no right view's winners: every cost reads 1."""
    v = np.random.default_rng(1).random((5, 40)).astype(np.float32)
    assert distinct.distinctness(v) == 1.0
    assert distinct.relative({"census": 1.0, "zncc": 1.0}) == {"census": 1.0, "zncc": 1.0}
