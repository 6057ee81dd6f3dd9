import numpy as np
import pytest
from scipy import ndimage

from fusionstereo.plugin.errors import ParameterError


def _connected(labels):
    for s in range(labels.max() + 1):
        _, n = ndimage.label(labels == s)
        if n != 1:
            return False
    return True


@pytest.mark.parametrize("name", ["slic", "grid"])
@pytest.mark.parametrize("n", [100, 600, 800, 1500])
def test_count_within_20_percent(registry, motorcycle, name, n):
    seg = registry.create("segmenter", name, {"n_segments": n}).segment(motorcycle.left)
    assert seg.labels.shape == motorcycle.shape
    assert abs(seg.n - n) <= 0.2 * n
    assert seg.labels.min() == 0 and seg.labels.max() == seg.n - 1


def test_slic_regions_connected_and_close_to_skimage(registry, motorcycle):
    img = motorcycle.left[:200, :300]
    ours = registry.create("segmenter", "slic", {"n_segments": 150}).segment(img)
    ref = registry.create("segmenter", "slic", {"n_segments": 150, "backend": "skimage"}).segment(img)
    assert _connected(ours.labels)
    assert abs(ours.n - ref.n) <= 0.2 * ref.n
    # both follow image edges: mean within-segment variance far below the image's
    from fusionstereo.matching.support import grey
    g = grey(img)
    for seg in (ours, ref):
        within = np.mean([g[seg.labels == s].var() for s in range(seg.n)])
        assert within < 0.25 * g.var()


@pytest.mark.parametrize("name", ["felzenszwalb", "quickshift"])
def test_other_segmenters_label_map(registry, shift_pair, name):
    seg = registry.create("segmenter", name, {"n_segments": 60}).segment(shift_pair.left)
    assert seg.labels.shape == shift_pair.shape and seg.n >= 2
    assert seg.labels.max() == seg.n - 1


def test_more_segments_than_pixels(registry):
    img = np.random.default_rng(0).random((10, 10)).astype(np.float32)
    with pytest.raises(ParameterError, match="n_segments=101 is more than the image's 100 pixels"):
        registry.create("segmenter", "grid", {"n_segments": 101}).segment(img)


def test_slic_deterministic(registry, shift_pair):
    a = registry.create("segmenter", "slic", {"n_segments": 50}).segment(shift_pair.left)
    b = registry.create("segmenter", "slic", {"n_segments": 50}).segment(shift_pair.left)
    assert np.array_equal(a.labels, b.labels)
