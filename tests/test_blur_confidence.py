"""The pair's blur and streak confidences: what they read and what they do not (exposure,
illumination)."""
import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionstereo_plugins.fuser import confidence


def _view(seed: int, grain: float) -> np.ndarray:
    """A textured view in [0.2, 0.8]: white noise smoothed by a Gaussian of ``grain`` pixels
    plus a slow shading, so that a gain and an offset below keep it inside [0, 1]."""
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.standard_normal((96, 128)).astype(np.float32), (0, 0), grain)
    noise *= 0.15 / max(float(noise.std()), 1e-6)
    yy, xx = np.mgrid[0:96, 0:128]
    shade = 0.1 * np.sin(xx / 23.0) * np.cos(yy / 17.0)
    return np.clip(0.5 + shade + noise, 0.2, 0.8).astype(np.float32)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 16), grain=st.floats(0.5, 2.0), gain=st.floats(0.25, 1.25),
       offset=st.floats(-0.05, 0.15), sigma=st.floats(0.0, 3.0))
def test_blur_ignores_a_gain_and_an_offset_of_either_view(seed, grain, gain, offset, sigma):
    """Exposure is a gain and an offset of a view: the blur confidence of a pair does not
    move when either view takes one, whether the other view is blurred or not."""
    view = _view(seed, grain)
    other = cv2.GaussianBlur(view, (0, 0), sigma) if sigma > 0 else view.copy()
    base = confidence.view_confidence("blur", view, other)
    assert abs(confidence.view_confidence("blur", gain * view + offset, other) - base) < 1e-3
    assert abs(confidence.view_confidence("blur", view, gain * other + offset) - base) < 1e-3
    assert confidence.view_confidence("blur", view, gain * view + offset) < 1e-3


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 16), grain=st.floats(0.5, 2.0),
       sigmas=st.lists(st.floats(0.3, 4.0), min_size=2, max_size=4, unique=True))
def test_blur_rises_with_the_blur_of_one_view(seed, grain, sigmas):
    """Blurring one view by a Gaussian of a larger sigma never reads as less blur; no blur
    reads 0, and a Gaussian of 2 pixels reads clearly (more than 0.3)."""
    view = _view(seed, grain)
    read = [confidence.view_confidence("blur", view, cv2.GaussianBlur(view, (0, 0), s))
            for s in sorted(sigmas)]
    assert all(b >= a - 1e-6 for a, b in zip(read, read[1:])), (sorted(sigmas), read)
    assert confidence.view_confidence("blur", view, view) == 0.0
    assert confidence.view_confidence("blur", cv2.GaussianBlur(view, (0, 0), 2.0), view) > 0.3


def test_motion_blur_reads_along_its_direction():
    """A motion streak of 9 pixels at 30 degrees lowers the detail in some directions more
    than in others, and the pair reads as blurred (above 0.3) while a change of
    illumination (a smooth multiplicative field) reads below 0.1."""
    view = _view(3, 0.8)
    n, t = 9, np.linspace(-4, 4, 36)
    k = np.zeros((n, n), np.float32)
    rows, cols = np.rint(4 - t * np.sin(np.pi / 6)), np.rint(4 + t * np.cos(np.pi / 6))
    np.add.at(k, (rows.astype(int), cols.astype(int)), 1)
    streaked = cv2.filter2D(view, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT)
    assert confidence.view_confidence("blur", view, streaked) > 0.3
    lost = 1 - (confidence.detail_ratios(streaked) - 1) / (confidence.detail_ratios(view) - 1)
    assert lost.max() > 1.3 * lost.min()     # rows, columns, diagonals: most lost along it
    yy, xx = np.mgrid[0:96, 0:128]
    lit = view * (0.6 + 0.4 * xx / 127.0 * (0.8 + 0.2 * yy / 95.0))
    assert confidence.view_confidence("blur", view, lit.astype(np.float32)) < 0.1


def _streaked(view: np.ndarray, length: int, degrees: float) -> np.ndarray:
    """``view`` smeared by a box-weighted line of ``length`` (odd) pixels at ``degrees`` from
    the rows."""
    n, t = length, np.linspace(-(length // 2), length // 2, 4 * length)
    k = np.zeros((n, n), np.float32)
    a = np.deg2rad(degrees)
    rows, cols = np.rint(n // 2 - t * np.sin(a)), np.rint(n // 2 + t * np.cos(a))
    np.add.at(k, (rows.astype(int), cols.astype(int)), 1)
    return cv2.filter2D(view, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT)


def test_streak_reads_a_streak_high_and_a_gaussian_low():
    """Known answers: a Gaussian lowers the detail alike in every direction (streak below 0.1
    while blur reads above 0.3, at 1 and 2 pixels); a streak of 9 pixels along the rows lowers
    the rows' detail most (their reading is the largest, the spread above 0.25: the columns'
    ratio moves too, as the Gaussians of the ratio are round), and one at 30 degrees reads
    above 0.15; no blur reads 0."""
    view = _view(7, 0.8)
    for sigma in (1.0, 2.0):
        gauss = cv2.GaussianBlur(view, (0, 0), sigma)
        assert confidence.view_confidence("blur", view, gauss) > 0.3
        assert confidence.view_confidence("streak", view, gauss) < 0.1
    rows = _streaked(view, 9, 0.0)
    apart = confidence.apart_by_direction(confidence.detail_ratios(view), confidence.detail_ratios(rows))
    assert np.argmax(apart) == 0
    assert confidence.view_confidence("streak", view, rows) > 0.25
    assert confidence.view_confidence("streak", _streaked(view, 9, 30.0), view) > 0.15
    assert confidence.view_confidence("streak", view, view) == 0.0


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 16), grain=st.floats(0.5, 2.0), gain=st.floats(0.25, 1.25),
       offset=st.floats(-0.05, 0.15), degrees=st.floats(-90.0, 90.0), length=st.sampled_from([1, 3, 5, 9, 11]))
def test_streak_ignores_a_gain_and_an_offset_of_either_view(seed, grain, gain, offset, degrees, length):
    """Exposure moves neither view's detail ratios, so not the streak confidence either,
    streaked or not; it stays in [0, 1] and never above blur (a spread of readings in [0, 1]
    below their largest)."""
    view = _view(seed, grain)
    other = _streaked(view, length, degrees) if length > 1 else view.copy()
    base = confidence.view_confidence("streak", view, other)
    assert 0.0 <= base <= confidence.view_confidence("blur", view, other) + 1e-9
    assert abs(confidence.view_confidence("streak", gain * view + offset, other) - base) < 1e-3
    assert abs(confidence.view_confidence("streak", view, gain * other + offset) - base) < 1e-3
    assert confidence.view_confidence("streak", view, gain * view + offset) < 1e-3
