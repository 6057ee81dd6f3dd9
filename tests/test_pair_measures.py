"""The pair's measures (noise, blur, blocking) against their defining formulas in NumPy on
generated views, and the pair's confidences carried as one value each, not planes."""
import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionstereo import FuseContext, Scores, Support, fuzzy, grey
from fusionstereo.fuzzy import rated
from fusionstereo_plugins.fuser import confidence, distinct, following

from fixtures import synthetic_pair


def _noise_formula(g):
    """Immerkaer's estimate as defined: the 3 x 3 Laplacian difference's mean absolute
    response inside the border, times sqrt(pi / 2) / 6 (float64 throughout)."""
    g = g.astype(np.float64)
    k = confidence.LAPLACE_DIFFERENCE.astype(np.float64)
    H, W = g.shape
    r = sum(k[i, j] * g[i:H - 2 + i, j:W - 2 + j] for i in range(3) for j in range(3))
    return np.sqrt(np.pi / 2) / 6 * np.abs(r).mean()


def _detail_formula(g):
    """Fine over mid detail per direction, as first written: each derivative filter's plane
    by cv2.filter2D after each Gaussian, squared and averaged inside the margin."""
    m = confidence.DETAIL_MARGIN if min(g.shape) > 4 * confidence.DETAIL_MARGIN else 0
    inner = (slice(m, g.shape[0] - m), slice(m, g.shape[1] - m))
    energy = []
    for s in confidence.DETAIL_SCALES:
        b = cv2.GaussianBlur(g, (0, 0), s, borderType=cv2.BORDER_REFLECT)
        energy.append([np.square(cv2.filter2D(b, cv2.CV_32F, k)[inner], dtype=np.float64).mean()
                       for k in confidence.DIRECTIONS])
    fine, mid = np.asarray(energy)
    return np.where(mid > 0, fine / np.maximum(mid, 1e-30), 1.0)


def _blockiness_formula(g):
    """The mean step across the 8 x 8 grid's lines over the mean step elsewhere, minus 1,
    from the planes of steps (np.diff), summed in float64."""
    b = confidence.JPEG_BLOCK
    dx = np.abs(np.diff(g.astype(np.float64), axis=1))
    dy = np.abs(np.diff(g.astype(np.float64), axis=0))
    on = dx[:, b - 1::b].sum() + dy[b - 1::b].sum()
    n_on = dx[:, b - 1::b].size + dy[b - 1::b].size
    off = (dx.sum() + dy.sum() - on) / max(dx.size + dy.size - n_on, 1)
    return on / max(n_on, 1) / max(off, 1e-12) - 1.0


def _view(seed, height, width, grain, levels=None):
    """A textured grey view in [0, 1]: smoothed white noise plus a shading; on ``levels``
    steps of 1 / levels when given."""
    rng = np.random.default_rng(seed)
    v = cv2.GaussianBlur(rng.random((height, width)).astype(np.float32), (0, 0), grain)
    v = (v - v.min()) / max(float(v.max() - v.min()), 1e-6)
    yy, xx = np.mgrid[0:height, 0:width]
    v = np.clip(0.2 + 0.6 * v + 0.1 * np.sin(xx / 7.0) * np.cos(yy / 5.0), 0, 1)
    if levels:
        v = np.rint(v * levels) / levels
    return v.astype(np.float32)


SIZES = dict(seed=st.integers(0, 2 ** 16), height=st.integers(3, 90), width=st.integers(3, 120),
             grain=st.floats(0.3, 3.0))


@settings(max_examples=40, deadline=None)
@given(**SIZES)
def test_noise_level_is_immerkaers_formula(seed, height, width, grain):
    """The same number as the plane of responses averaged in NumPy (to 1e-6), and as the
    definition in float64 to the float32 rounding of the responses."""
    g = _view(seed, height, width, grain)
    plane = np.abs(cv2.filter2D(g, -1, confidence.LAPLACE_DIFFERENCE)[1:-1, 1:-1]).mean()
    assert confidence.noise_level(g) == pytest.approx(np.sqrt(np.pi / 2) / 6 * plane, rel=1e-6)
    assert confidence.noise_level(g) == pytest.approx(_noise_formula(g), abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(**SIZES, levels=st.sampled_from([None, 255]))
def test_detail_ratios_are_the_filters_energies(seed, height, width, grain, levels):
    """Small views (no margin: the filters' own reflected border) and large ones alike."""
    g = _view(seed, height, width, grain, levels)
    np.testing.assert_allclose(confidence.detail_ratios(g), _detail_formula(g), rtol=1e-6)


@settings(max_examples=40, deadline=None)
@given(**SIZES)
def test_blockiness_is_its_formula_exactly_on_dyadic_levels(seed, height, width, grain):
    """On levels of 1/256 every step and every sum is exact in float64: the same number to
    the last bit; on any levels, within the float32 rounding of a step."""
    g = _view(seed, height, width, grain, levels=256)
    assert confidence.blockiness(g) == _blockiness_formula(g)
    g = _view(seed, height, width, grain)
    assert confidence.blockiness(g) == pytest.approx(_blockiness_formula(g), rel=1e-6, abs=1e-9)


def test_the_blocking_of_a_jpeg_view_is_its_formula(registry):
    """A view with blocks (JPEG at quality 15 of Motorcycle's right view), on levels of 1/256
    (exact steps and sums): the same number to the last bit."""
    right = grey(registry.create("dataset", "motorcycle").load("motorcycle").right)
    ok, code = cv2.imencode(".jpg", np.rint(right * 255).astype(np.uint8),
                            [cv2.IMWRITE_JPEG_QUALITY, 15])
    jpeg = cv2.imdecode(code, cv2.IMREAD_GRAYSCALE).astype(np.float32) / 256
    assert confidence.blockiness(jpeg) == _blockiness_formula(jpeg)
    assert confidence.blockiness(jpeg) > 0.5


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2 ** 16), height=st.integers(1, 40), width=st.integers(1, 40))
def test_the_measures_luma_is_grey_within_a_float32_step(seed, height, width):
    rgb = np.random.default_rng(seed).random((height, width, 3), dtype=np.float32)
    assert np.max(np.abs(confidence.luma(rgb) - grey(rgb))) <= 2.0 ** -23
    assert np.array_equal(confidence.luma(rgb[..., 0]), grey(rgb[..., 0]))


def _noisy_pair(registry, steps, costs):
    """A small synthetic pair whose right view takes noise of ``steps`` 8-bit steps, the
    support and the costs' scores."""
    pair = synthetic_pair(80, 48, 8, seed=2)
    rng = np.random.default_rng(0)
    right = np.clip(pair.right + rng.normal(0, steps / 255, pair.right.shape), 0, 1).astype(np.float32)
    support = Support("pixels", radius=1, bounded=True)
    return pair, right, support, {c: registry.create("cost", c).score(pair.left, right, pair.disparities,
                                                                      support) for c in costs}


def test_the_pair_s_confidences_rate_as_full_planes(registry):
    """fusion-learned over census, zncc and gradient-SAD on a pair whose right view is noisy
    (the noisy corner, where distinct:COST is needed): the fuser's output, its pair-level
    confidences held as one value each, equals the rating of the same values as full
    planes, and distinct.needed answers alike for both."""
    costs = ["census", "zncc", "gradient-sad"]
    pair, right, support, scores = _noisy_pair(registry, 16, costs)
    fuser = registry.create("fuser", "fuzzy", {"rulebase": "fusion-learned"})
    got = fuser.fuse(scores, FuseContext(pair.left, right, support))["score"]
    system, _ = following.following(fuzzy.load("fusion-learned"), costs, "test")
    views = [confidence.luma(pair.left), confidence.luma(right)]
    shares = distinct.relative({c: distinct.distinctness(s.values, s.disparities)
                                for c, s in scores.items()})
    value = {n: confidence.view_confidence(n, *views) for n in confidence.VIEWS}
    value.update({f"distinct:{c}": v for c, v in shares.items()})
    assert value["noise"] > 0.5
    shape = (1,) + scores["census"].values.shape[1:]
    full = [scores[v.name].values if v.name in scores else np.full(shape, value[v.name], np.float32)
            for v in system.inputs]
    one = [p if p.shape[0] != 1 else np.broadcast_to(p[:, :1, :1], p.shape) for p in full]
    known = dict(enumerate(full))
    for i, v in enumerate(system.inputs):
        if v.name.startswith("distinct:"):
            assert distinct.needed(system, i, known) == distinct.needed(system, i, dict(enumerate(one)))
    assert all(rated.one_value(p) == rated.one_value(q) for p, q in zip(full, one) if p.shape[0] == 1)
    assert np.array_equal(got, rated.rate(system, full), equal_nan=True)
    assert np.array_equal(rated.rate(system, one), rated.rate(system, full), equal_nan=True)


@pytest.mark.parametrize("rulebase", ["fusion-texture", "fusion-confidence"])
def test_a_pair_confidence_on_the_table_paths_rates_as_a_full_plane(registry, rulebase):
    """A rule base whose third input is named ``noise`` (its grid table, or its Sugeno
    path): the pair's noise as one value gives what a full plane of it gives."""
    pair, right, support, scores = _noisy_pair(registry, 6, ["census", "zncc"])
    fuser = registry.create("fuser", "fuzzy", {"rulebase": rulebase, "inputs": ["census", "zncc", "noise"]})
    got = fuser.fuse(scores, FuseContext(pair.left, right, support))["score"]
    noise = confidence.view_confidence("noise", confidence.luma(pair.left), confidence.luma(right))
    assert 0.2 < noise < 0.8
    full = np.full((1,) + scores["census"].values.shape[1:], noise, np.float32)
    system = fuzzy.load(rulebase)
    want = system.rate(scores["census"].values, scores["zncc"].values, full, tolerance=fuser.tolerance)
    lo, hi = system.outputs[0].range
    assert np.array_equal(got, ((want - lo) / (hi - lo)).astype(np.float32), equal_nan=True)
