import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from fusionstereo.matching.types import Segmentation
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


@given(st.integers(0, 2 ** 31 - 1), st.sampled_from([np.int8, np.int32, np.int64, np.uint16]),
       st.integers(1, 40), st.integers(-5, 5000))
@settings(max_examples=60, deadline=None)
def test_relabelling_is_the_rank_among_the_labels_present(seed, dtype, n, offset):
    # the counting path (small non-negative labels) and np.unique's (the rest) agree
    rng = np.random.default_rng(seed)
    hi = np.iinfo(dtype).max
    values = rng.choice(np.arange(max(0, min(offset, hi - n)), min(hi, max(0, offset) + 3 * n)), n)
    if np.issubdtype(dtype, np.signedinteger) and seed % 2:
        values = values - np.int64(n)                  # some negative labels
    labels = rng.choice(values, (7, 9)).astype(dtype)
    seg = Segmentation.from_labels(labels)
    _, inverse = np.unique(labels, return_inverse=True)
    assert seg.labels.dtype == np.int32
    assert np.array_equal(seg.labels, inverse.reshape(labels.shape))
    assert seg.n == len(np.unique(labels))


def test_slic_colour_sums_are_the_sequential_ones_for_any_split():
    # the sums run in parallel over groups of labels; each label's colours must still be
    # added in raster order, so the centres (and labels) are the sequential pass's
    import sys

    from fusionstereo_plugins import segmenter  # noqa: F401
    slic_module = sys.modules["fusionstereo_plugins.segmenter.slic"]
    rng = np.random.default_rng(3)
    H, W, K = 70, 90, 30
    L, A, B = (rng.normal(0, 30, (H, W)).astype(np.float32) for _ in range(3))
    centers = np.column_stack([rng.normal(0, 30, (K, 3)), rng.uniform(0, H - 1, K),
                               rng.uniform(0, W - 1, K)])
    step = 12.0
    labels = np.full((H, W), -1, np.int32)
    for k in range(K):              # each label within a step of its centre's row, as _assign
        cy = centers[k, 3]
        y0, y1 = max(0, int(cy - step)), min(H, int(cy + step) + 1)
        rows = rng.integers(y0, y1, 40)
        labels[rows, rng.integers(0, W, 40)] = k
    expected = np.zeros((K, 6))
    for y in range(H):
        for x in range(W):
            k = labels[y, x]
            if k >= 0:
                expected[k, :3] += (L[y, x], A[y, x], B[y, x])
                expected[k, 3:] += (y, x, 1)
    for groups in (1, 2, 5, 13):
        sums = np.empty((K, 6))
        slic_module._sums(L, A, B, labels, centers, step, groups, sums)
        assert np.array_equal(sums, expected), groups


@given(st.integers(0, 2 ** 31 - 1), st.integers(1, 40), st.integers(1, 50), st.integers(1, 30),
       st.floats(0.6, 25.0), st.data())
@settings(max_examples=60, deadline=None)
def test_slic_assignment_is_the_nearest_centre_whose_window_holds_the_pixel(
        seed, H, W, K, step, data):
    # _assign visits, for each band of rows, only the centres listed as meeting it, and
    # computes the distances in vectors: the result must be the plain loop's, each pixel to
    # the nearest centre among those whose 2S x 2S window holds it, ties to the lower centre
    import sys

    from fusionstereo_plugins import segmenter  # noqa: F401
    slic_module = sys.modules["fusionstereo_plugins.segmenter.slic"]
    rng = np.random.default_rng(seed)
    bands = data.draw(st.integers(1, H))
    # few distinct colours, so that equal distances (ties) are common
    L, A, B = (rng.integers(0, 3, (H, W)).astype(np.float32) for _ in range(3))
    centers = np.column_stack([rng.integers(0, 3, (K, 3)).astype(float),
                               rng.integers(-2, H + 2, K) + rng.choice([0.0, 0.5], K),
                               rng.integers(-2, W + 2, K) + rng.choice([0.0, 0.5], K)])
    order = rng.permutation(K)
    wsp = 0.3
    labels = np.full((H, W), -1, np.int32)
    dist = np.empty((H, W))
    slic_module._assign(L, A, B, centers, order, step, wsp, labels, dist, bands)
    want_d, want_l = np.full((H, W), np.inf), np.full((H, W), -1, np.int32)
    for k in range(K):
        l0, a0, b0, cy, cx = centers[k]
        y0, y1 = max(0, int(cy - step)), min(H, int(cy + step) + 1)
        x0, x1 = max(0, int(cx - step)), min(W, int(cx + step) + 1)
        if y0 >= y1 or x0 >= x1:
            continue
        ys, xs = np.mgrid[y0:y1, x0:x1]
        dl = L[y0:y1, x0:x1].astype(np.float64) - l0
        da = A[y0:y1, x0:x1].astype(np.float64) - a0
        db = B[y0:y1, x0:x1].astype(np.float64) - b0
        dd = dl * dl + da * da + db * db + wsp * ((xs - cx) ** 2 + (ys - cy) ** 2)
        better = dd < want_d[y0:y1, x0:x1]              # k ascending: a tie keeps the lower
        want_d[y0:y1, x0:x1][better] = dd[better]
        want_l[y0:y1, x0:x1][better] = k
    assert np.array_equal(labels, want_l)
    assert np.array_equal(dist, want_d)


def test_slic_does_not_depend_on_the_threads(registry, motorcycle):
    from fusionstereo.matching.threads import n_threads, set_threads

    before, out = n_threads(), []
    try:
        for k in (1, 2):
            set_threads(k)
            out.append(registry.create("segmenter", "slic", {"n_segments": 300})
                       .segment(motorcycle.left[:240, :320]).labels)
    finally:
        set_threads(before)
    assert np.array_equal(out[0], out[1])


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (7, 1), (2, 2), (2, 9), (40, 3)])
def test_slic_on_images_a_pixel_or_two_thin(registry, shape):
    # the seeds' gradient reads the pixels around each seed: on a border-only image every
    # read is clamped (a one-row image has no row below its seeds)
    img = np.random.default_rng(2).random(shape + (3,)).astype(np.float32)
    n = min(2, shape[0] * shape[1])
    seg = registry.create("segmenter", "slic", {"n_segments": n}).segment(img)
    assert seg.labels.shape == shape
    assert seg.labels.min() == 0 and seg.labels.max() == seg.n - 1


@pytest.mark.parametrize("scale", [1.0, 60.0, 900.0, 20000.0])
def test_felzenszwalb_merge_equals_skimage_at_each_scale(motorcycle, scale):
    from fusionstereo_plugins.segmenter import _rgb
    from fusionstereo_plugins.segmenter.felzenszwalb import graph, merge
    from skimage.segmentation import felzenszwalb as sk_felzenszwalb

    img = _rgb(motorcycle.left[100:260, 200:420])
    edges, weights = graph(img, 0.8)
    ours = merge(edges, weights, img.shape[0] * img.shape[1], scale, 20).reshape(img.shape[:2])
    ref = sk_felzenszwalb(img, scale=scale, sigma=0.8, min_size=20, channel_axis=-1)
    assert np.array_equal(ours, ref)


@given(st.integers(0, 2 ** 31 - 1), st.integers(1, 5), st.floats(0.0, 2.0),
       st.integers(1, 30), st.floats(0.5, 3000.0))
@settings(max_examples=40, deadline=None)
def test_felzenszwalb_merge_equals_skimage_on_generated_images(seed, levels, sigma, min_size,
                                                              scale):
    # few grey levels: many equal edge weights, whose order the labels depend on
    from fusionstereo_plugins.segmenter.felzenszwalb import graph, merge
    from skimage.segmentation import felzenszwalb as sk_felzenszwalb

    rng = np.random.default_rng(seed)
    h, w = rng.integers(2, 40, size=2)
    img = (rng.integers(0, levels + 1, size=(h, w, 3)) / levels).astype(np.float32)
    edges, weights = graph(img, sigma)
    ours = merge(edges, weights, h * w, scale, min_size).reshape(h, w)
    ref = sk_felzenszwalb(img, scale=scale, sigma=sigma, min_size=min_size, channel_axis=-1)
    assert np.array_equal(ours, ref)


def test_felzenszwalb_segmenter_returns_skimage_labels_at_the_scale_it_found(registry,
                                                                           motorcycle,
                                                                           monkeypatch):
    from fusionstereo_plugins.segmenter import _rgb
    from fusionstereo_plugins.segmenter import felzenszwalb as fz
    from skimage.segmentation import felzenszwalb as sk_felzenszwalb

    tried, merge = [], fz.merge

    def watched(edges, weights, n, scale, min_size):
        out = merge(edges, weights, n, scale, min_size)
        tried.append((scale, out.max() + 1))
        return out

    monkeypatch.setattr(fz, "merge", watched)
    img = motorcycle.left[:200, :300]
    seg = registry.create("segmenter", "felzenszwalb", {"n_segments": 150}).segment(img)
    scale = min(tried, key=lambda t: abs(t[1] - 150))[0]   # the search keeps the closest count
    ref = sk_felzenszwalb(_rgb(img), scale=scale, sigma=0.8, min_size=20, channel_axis=-1)
    assert len(tried) > 1 and abs(seg.n - 150) <= 0.1 * 150
    assert np.array_equal(seg.labels, ref)
