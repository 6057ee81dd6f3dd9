"""The defocus equaliser: the blur it finds, what it leaves alone, and what it gains."""
import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionstereo import StereoPair, get_registry
from fusionstereo.matching.cache import StageCache
from fusionstereo.matching.metrics import evaluate_pair
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo_plugins.equaliser import estimate_covariance
from fusionstereo_plugins.fuser import confidence


def _view(seed: int, grain: float = 0.8, shape=(128, 160)) -> np.ndarray:
    """A textured view in [0.2, 0.8]: white noise smoothed by a Gaussian of ``grain`` pixels
    plus a slow shading, so that a gain and an offset keep it inside [0, 1]."""
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), grain)
    noise *= 0.15 / max(float(noise.std()), 1e-6)
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    shade = 0.1 * np.sin(xx / 23.0) * np.cos(yy / 17.0)
    return np.clip(0.5 + shade + noise, 0.2, 0.8).astype(np.float32)


def test_a_known_gaussian_is_found():
    """A view blurred by a Gaussian of sigma 1.5 (variance 2.25 along every direction) is
    estimated within 15 % of it, round; one blurred along the rows only (sigma 2 along x,
    none along y) is found along the rows, not the columns (under-read: an isotropic probe
    also loses detail across the streak; 1.8 of the 4 pixels^2 here)."""
    view = _view(7)
    cov = estimate_covariance(view, cv2.GaussianBlur(view, (0, 0), 1.5))
    assert np.allclose(np.diag(cov), 2.25, rtol=0.15), cov
    assert abs(cov[0, 1]) < 0.1 * 2.25, cov
    rows = cv2.GaussianBlur(view, (0, 0), 2.0, sigmaY=1e-3)
    cov = estimate_covariance(view, rows)
    assert cov[0, 0] > 1.5 and cov[1, 1] < 0.3 * cov[0, 0] and abs(cov[0, 1]) < 0.1, cov


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2 ** 16), gain=st.floats(0.5, 1.25), offset=st.floats(-0.05, 0.1),
       sigma=st.floats(0.8, 2.5))
def test_the_estimate_ignores_a_gain_and_an_offset_of_either_view(seed, gain, offset, sigma):
    """Exposure is a gain and an offset of a view: the blur found between a view and its
    blurred copy does not move when either takes one."""
    view = _view(seed)
    blurred = cv2.GaussianBlur(view, (0, 0), sigma)
    base = estimate_covariance(view, blurred)
    for a, b in ((gain * view + offset, blurred), (view, gain * blurred + offset)):
        assert np.allclose(estimate_covariance(a, b), base, atol=2e-3 * (1 + sigma ** 2))


def test_a_clean_pair_is_left_alone():
    """A pair that does not differ in blur (here in exposure and by a shift) is handed back
    as it is, the pipeline's pair itself: same key, so the same cached scores."""
    reg = get_registry()
    eq = reg.create("equaliser", "defocus", {})
    view = _view(3)
    right = np.ascontiguousarray(0.8 * np.roll(view, -4, axis=1) + 0.05)
    assert eq.equalise(view, right) is None
    pipe = Pipeline({"support": {"mode": "pixels", "radius": 1, "bounded": False},
                     "equaliser": {"plugin": "defocus"}, "costs": {"census": {}}},
                    cache=StageCache(enabled=False), confidence=False)
    pair = StereoPair(view, right, (0, 8))
    assert pipe.equalise(pair) is pair


def test_equalising_a_blurred_view_lowers_bad1():
    """On a generated scene whose right view is blurred by a Gaussian of 2 pixels, census
    with SGM finds more of the true disparities when the sharp view is blurred to match
    (and the equalised views read as alike in blur)."""
    reg = get_registry()
    ds = reg.create("dataset", "synthetic", {"seeds": [5], "width": 192, "height": 144,
                                             "max_disparity": 16})
    pair = ds.load(ds.pairs()[0])
    pair.right = cv2.GaussianBlur(pair.right, (0, 0), 2.0, borderType=cv2.BORDER_REFLECT)
    pair._key = None
    table = {"support": {"mode": "pixels", "radius": 1, "bounded": False},
             "costs": {"census": {}}, "selector": {"plugin": "sgm"}}
    bad = {}
    for eq in (None, {"plugin": "defocus"}):
        pipe = Pipeline({**table, "equaliser": eq}, cache=StageCache(enabled=False),
                        confidence=False)
        bad[eq is not None] = evaluate_pair(pipe.run(pair).values, pair)["bad1"]
    seen = Pipeline({**table, "equaliser": {"plugin": "defocus"}},
                    cache=StageCache(enabled=False), confidence=False).equalise(pair)
    assert confidence.view_confidence("blur", pair.left, pair.right) > 0.5
    assert confidence.view_confidence("blur", seen.left, seen.right) < 0.15
    assert bad[True] < bad[False] - 2.0, bad
