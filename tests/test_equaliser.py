"""The equalisers: the blur and the noise they find, what they leave alone, and what they gain."""
import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionstereo import StereoPair, get_registry
from fusionstereo.matching.cache import StageCache
from fusionstereo.matching.metrics import evaluate_pair
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo_plugins.equaliser import estimate_covariance, excess_noise, row_band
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


def _census_sgm(pair, equaliser):
    """({False: bad1 without ``equaliser``, True: with it}, the pair the costs see with it)
    of census with SGM on ``pair``."""
    table = {"support": {"mode": "pixels", "radius": 1, "bounded": False},
             "costs": {"census": {}}, "selector": {"plugin": "sgm"}}
    bad = {}
    for eq in (None, equaliser):
        pipe = Pipeline({**table, "equaliser": eq}, cache=StageCache(enabled=False),
                        confidence=False)
        bad[eq is not None] = evaluate_pair(pipe.run(pair).values, pair)["bad1"]
    return bad, pipe.equalise(pair)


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


@pytest.mark.parametrize("name", ["defocus", "denoise"])
def test_a_clean_pair_is_left_alone(name):
    """A pair that does not differ in blur or noise (here in exposure and by a shift) is
    handed back as it is, the pipeline's pair itself: same key, so the same cached scores."""
    eq = get_registry().create("equaliser", name, {})
    view = _view(3)
    right = np.ascontiguousarray(0.8 * np.roll(view, -4, axis=1) + 0.05)
    assert eq.equalise(view, right) is None
    pipe = Pipeline({"support": {"mode": "pixels", "radius": 1, "bounded": False},
                     "equaliser": {"plugin": name}, "costs": {"census": {}}},
                    cache=StageCache(enabled=False), confidence=False)
    pair = StereoPair(view, right, (0, 8))
    assert pipe.equalise(pair) is pair


def test_a_jpeg_blocked_view_is_smoothed_when_asked():
    """JPEG at quality 15 does not read as a blur (its blur confidence stays under 0.2; its
    blocks' edges add fine detail as it takes some off): defocus leaves the pair by default,
    and with ``blocking = 0.5`` (the default pipeline's) it blurs the view with more fine
    detail on the middle rows towards the other's (on the tuning scenes the blocked one), so
    the two read nearer alike in detail."""
    view = _view(8)
    ok, code = cv2.imencode(".jpg", np.round(view * 255).astype(np.uint8),
                            [cv2.IMWRITE_JPEG_QUALITY, 15])
    jpeg = cv2.imdecode(code, cv2.IMREAD_GRAYSCALE).astype(np.float32) / 255.0
    assert confidence.view_confidence("blocking", view, jpeg) > 0.5
    assert confidence.view_confidence("blur", view, jpeg) < 0.2
    reg = get_registry()
    assert reg.create("equaliser", "defocus", {}).equalise(view, jpeg) is None
    out = reg.create("equaliser", "defocus", {"blocking": 0.5}).equalise(view, jpeg)
    assert out is not None and (out[0] is view) != (out[1] is jpeg)
    band = [confidence.detail_ratios(row_band(v, 0.5)) for v in (view, jpeg, *out)]
    assert confidence.blur_apart(*band[2:]) < confidence.blur_apart(*band[:2])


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
    bad, seen = _census_sgm(pair, {"plugin": "defocus"})
    assert confidence.view_confidence("blur", pair.left, pair.right) > 0.5
    assert confidence.view_confidence("blur", seen.left, seen.right) < 0.15
    assert bad[True] < bad[False] - 2.0, bad


def _noisy(view: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    """``view`` with Gaussian noise of ``sigma`` 8-bit steps, 8-bit quantised, as the noise
    condition adds it."""
    rng = np.random.default_rng(seed)
    out = np.round((view + rng.normal(0.0, sigma / 255.0, view.shape)) * 255.0) / 255.0
    return np.clip(out, 0.0, 1.0).astype(np.float32)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2 ** 16), sigma=st.floats(4.0, 12.0), noisier=st.booleans())
def test_the_excess_noise_of_generated_noise_is_found(seed, sigma, noisier):
    """Gaussian noise of sigma 4 to 12 steps added to one view of a textured pair is read
    within 15 % of its sigma, on the view it was added to."""
    view = _view(seed)
    pair = (view, _noisy(view, sigma, seed + 1))
    found, right = excess_noise(*(pair if noisier else pair[::-1]))
    assert right == noisier
    assert abs(found * 255.0 - sigma) <= 0.15 * sigma, (found * 255.0, sigma)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2 ** 16), gain=st.floats(0.6, 1.25), offset=st.floats(-0.05, 0.1))
def test_an_offset_leaves_the_noise_estimate_and_a_gain_scales_it(seed, gain, offset):
    """An offset of either view has no Laplacian, so it leaves the excess noise; a gain of
    the pair scales the noise in grey levels, and the estimate with it."""
    view = _view(seed)
    noisy = _noisy(view, 8.0, seed + 1)
    base, _ = excess_noise(view, noisy)
    assert excess_noise(view + offset, noisy)[0] == pytest.approx(base, rel=1e-3)
    assert excess_noise(view, noisy + offset)[0] == pytest.approx(base, rel=1e-3)
    assert excess_noise(gain * view, gain * noisy)[0] == pytest.approx(gain * base, rel=1e-3)


def test_a_pair_alike_in_noise_is_left_alone():
    """Two views that carry the same noise (6 steps each) are not smoothed: only a view
    noisier than the other is."""
    eq = get_registry().create("equaliser", "denoise", {})
    view = _view(4)
    right = np.ascontiguousarray(np.roll(view, -4, axis=1))
    assert eq.equalise(_noisy(view, 6.0, 1), _noisy(right, 6.0, 2)) is None
    assert eq.equalise(view, _noisy(right, 8.0, 2)) is not None


def test_denoising_a_noisy_view_lowers_bad1():
    """On a generated scene of weak texture (contrast 0.3) whose right view carries Gaussian
    noise of 8 steps, census with SGM finds more of the true disparities when the noisy
    view is smoothed against it (11.3 against 12.3 % bad1), and the smoothed pair reads as
    nearer alike in noise."""
    reg = get_registry()
    ds = reg.create("dataset", "synthetic", {"seeds": [5], "width": 192, "height": 144,
                                             "max_disparity": 16, "contrast": 0.3})
    pair = ds.load(ds.pairs()[0])
    pair.right = _noisy(pair.right, 8.0, 0)
    pair._key = None
    bad, seen = _census_sgm(pair, {"plugin": "denoise"})
    before = confidence.view_confidence("noise", pair.left, pair.right)
    assert before > 0.5
    assert confidence.view_confidence("noise", seen.left, seen.right) < before - 0.15
    assert bad[True] < bad[False] - 0.5, bad


def test_equalisers_in_a_list_run_in_order():
    """``equaliser = [defocus, denoise]``: each on the views the one before gave. A pair
    whose right view is noisy is denoised (defocus leaves it); one with a blurred right
    view is blurred to match and then left (the equalised views read alike in noise); a
    clean pair is handed back as it is."""
    view = _view(6)
    chain = Pipeline({"support": {"mode": "pixels", "radius": 1, "bounded": False},
                      "equaliser": [{"plugin": "defocus"}, {"plugin": "denoise"}],
                      "costs": {"census": {}}}, cache=StageCache(enabled=False),
                     confidence=False)
    assert [e.name for e in chain.equalisers] == ["defocus", "denoise"]
    assert chain.describe()["equaliser"][1]["plugin"] == "denoise"
    clean = StereoPair(view, np.ascontiguousarray(np.roll(view, -3, axis=1)), (0, 8))
    assert chain.equalise(clean) is clean
    noisy = StereoPair(view, _noisy(view, 8.0, 1), (0, 8))
    seen = chain.equalise(noisy)
    reg = get_registry()
    alone = reg.create("equaliser", "denoise", {}).equalise(noisy.left, noisy.right)
    assert np.array_equal(seen.left, view) and np.array_equal(seen.right, alone[1])
    blurred = StereoPair(view, cv2.GaussianBlur(view, (0, 0), 2.0), (0, 8))
    seen = chain.equalise(blurred)
    first = reg.create("equaliser", "defocus", {}).equalise(blurred.left, blurred.right)
    assert all(np.array_equal(a, b) for a, b in zip((seen.left, seen.right), first))
