"""Every built-in cost in both support modes: contract, known answers, exact recovery."""
import hypothesis.extra.numpy as hnp
import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings

from fusionstereo.matching.support import grey
from fusionstereo.matching.types import Segmentation, Support

COSTS = ["ncc", "zncc", "nmi", "gradient-sad", "sad", "ssd", "census", "rank", "bt"]


def grid_seg(h, w, by=8, bx=8):
    ys, xs = np.arange(h) // by, np.arange(w) // bx
    return Segmentation.from_labels(ys[:, None] * (w // bx + 1) + xs[None, :])


def supports(pair):
    seg = grid_seg(*pair.shape)
    return {
        "segments": Support("segments", segmentation=seg),
        "pixels": Support("pixels", radius=3, bounded=False),
        "pixels-bounded": Support("pixels", radius=3, bounded=True, segmentation=seg),
    }


@pytest.mark.parametrize("name", COSTS)
@pytest.mark.parametrize("mode", ["segments", "pixels", "pixels-bounded"])
def test_contract_range_shape_nan(registry, shift_pair, name, mode):
    cost = registry.create("cost", name)
    sup = supports(shift_pair)[mode]
    dmin, dmax = shift_pair.disparities
    sc = cost.score(shift_pair.left, shift_pair.right, (dmin, dmax), sup)
    D = dmax - dmin + 1
    H, W = shift_pair.shape
    assert sc.values.shape == ((D, sup.segmentation.n) if mode == "segments" else (D, H, W))
    v = sc.values
    finite = v[np.isfinite(v)]
    assert finite.min() >= 0.0 and finite.max() <= 1.0
    # NaN only where the region leaves the right image: never at d = 0 ...
    assert np.isfinite(v[0]).all()
    # ... and at the largest disparity, pixel mode: only columns whose window reaches
    # left of the right image's border
    if mode != "segments":
        nan_cols = np.where(np.isnan(v[-1]).any(axis=0))[0]
        assert nan_cols.size and nan_cols.max() < dmax + sup.radius
        assert np.isfinite(v[-1][:, dmax + sup.radius:]).all()


@pytest.mark.parametrize("name", COSTS)
def test_exact_shift_recovered_where_textured(registry, name, shift_pair):
    """Integer fronto-parallel scene: the true disparity wins at non-occluded pixels away
    from depth edges (pixel mode, 7x7 windows)."""
    from scipy import ndimage

    from fusionstereo.matching.metrics import occlusion_from_disparities
    cost = registry.create("cost", name)
    sup = Support("pixels", radius=3, bounded=False)
    sc = cost.score(shift_pair.left, shift_pair.right, shift_pair.disparities, sup)
    best = sc.disparities[np.nanargmax(np.nan_to_num(sc.values, nan=-1), axis=0)]
    gt = shift_pair.gt
    # pixels whose whole window sees one surface, visible in both views
    edges = ndimage.maximum_filter(gt, 9) != ndimage.minimum_filter(gt, 9)
    nonocc = occlusion_from_disparities(gt, shift_pair.gt_right)
    inner = ndimage.binary_erosion(nonocc, iterations=4) & ~edges
    inner[:, : int(gt.max()) + 4] = False
    inner[:4], inner[-4:], inner[:, -4:] = False, False, False
    assert inner.sum() > 500
    assert np.mean(best[inner] == gt[inner]) > 0.99


@pytest.mark.parametrize("name", ["ncc", "zncc", "nmi", "census", "rank"])
def test_view_with_itself_scores_one_at_zero(registry, motorcycle, name):
    img = motorcycle.left[:120, :160]
    sup = Support("segments", segmentation=grid_seg(120, 160, 20, 20))
    sc = registry.create("cost", name).score(img, img, (0, 4), sup)
    if name == "nmi":  # I(A;A)/H(A,A) = 1 exactly for a region with more than one bin
        assert np.allclose(sc.values[0], 1.0, atol=1e-6)
    else:
        assert np.allclose(sc.values[0], 1.0, atol=1e-5)
    assert (np.nan_to_num(sc.values[1:], nan=0) <= sc.values[0] + 1e-6).all()


def _direct_region_values(L, R, mask):
    a, b = L[mask].astype(np.float64), R[mask].astype(np.float64)
    ncc = (a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum())
    z = np.corrcoef(a, b)[0, 1]
    return ncc, 0.5 * (1 + z)


def test_ncc_zncc_match_direct_formula(registry, motorcycle):
    L, R = grey(motorcycle.left)[100:180, 200:320], grey(motorcycle.right)[100:180, 200:320]
    seg = grid_seg(80, 120, 16, 16)
    sup = Support("segments", segmentation=seg)
    d = 7
    ncc = registry.create("cost", "ncc").score(L, R, (d, d), sup).values[0]
    zncc = registry.create("cost", "zncc").score(L, R, (d, d), sup).values[0]
    Rs = np.zeros_like(R)
    Rs[:, d:] = R[:, :-d]
    for s in [0, 5, 17, seg.n - 1]:
        mask = (seg.labels == s)
        mask[:, :d] = False
        if mask.sum() < 0.5 * (seg.labels == s).sum():
            continue
        n_ref, z_ref = _direct_region_values(L, Rs, mask)
        assert ncc[s] == pytest.approx(n_ref, abs=1e-5)
        assert zncc[s] == pytest.approx(z_ref, abs=1e-5)


@pytest.mark.parametrize("mode", ["segments", "pixels"])
def test_nmi_uniform_bins_put_levels_outside_0_1_in_the_end_bins(registry, motorcycle, mode):
    # grey levels beyond [0, 1] (a gain or bias applied without clipping) fall in the first
    # or last bin, so the scores are those of the clipped views
    L, R = grey(motorcycle.left)[50:130, 300:420], grey(motorcycle.right)[50:130, 300:420]
    L, R = 1.6 * L - 0.3, 1.4 * R - 0.2
    assert L.min() < 0 and L.max() > 1 and R.min() < 0
    sup = Support(mode, radius=1, segmentation=grid_seg(80, 120, 20, 24))
    nmi = registry.create("cost", "nmi", {"bins": 16, "binning": "uniform"})
    got = nmi.score(L, R, (0, 8), sup).values
    ref = nmi.score(np.clip(L, 0, 1), np.clip(R, 0, 1), (0, 8), sup).values
    assert np.array_equal(got, ref, equal_nan=True)
    assert np.nanmin(got) >= 0 and np.nanmax(got) <= 1


def test_nmi_matches_histogram_definition(registry, motorcycle):
    from fusionstereo_plugins.cost.mutual_information import quantile_bins
    L, R = grey(motorcycle.left)[50:130, 300:420], grey(motorcycle.right)[50:130, 300:420]
    seg = grid_seg(80, 120, 20, 24)
    sup = Support("segments", segmentation=seg)
    d, bins = 5, 16
    got = registry.create("cost", "nmi", {"bins": bins}).score(L, R, (d, d), sup).values[0]
    bl, br = quantile_bins(L, bins), quantile_bins(R, bins)
    for s in range(seg.n):
        m = seg.labels == s
        m[:, :d] = False
        ys, xs = np.nonzero(m)
        if len(ys) < 0.5 * (seg.labels == s).sum():
            continue
        joint = np.zeros((bins, bins))
        np.add.at(joint, (bl[ys, xs], br[ys, xs - d]), 1)
        p = joint / joint.sum()
        pa, pb = p.sum(1), p.sum(0)

        def h(q):
            q = q[q > 0]
            return -(q * np.log(q)).sum()

        ref = (h(pa) + h(pb) - h(p)) / h(p)
        assert got[s] == pytest.approx(ref, abs=1e-6)


def test_census_hamming_matches_bitwise_reference(registry):
    r = np.random.default_rng(1)
    L = r.random((20, 30)).astype(np.float32)
    R = r.random((20, 30)).astype(np.float32)
    c = registry.create("cost", "census", {"window_height": 3, "window_width": 3})
    fl, fr = c.features(L), c.features(R)
    y, x = 10, 15
    # reference census of pixel (y, x): neighbours darker than the centre, row-major
    def bits(img, y, x):
        return [img[y + dy, x + dx] < img[y, x] for dy in (-1, 0, 1) for dx in (-1, 0, 1)
                if (dy, dx) != (0, 0)]
    assert [(int(fl[y, x]) >> i) & 1 for i in range(8)] == [int(b) for b in bits(L, y, x)]
    buf = np.zeros((1, 20, 30), np.float32)
    c.terms(fl, fr, 2, buf)
    ham = sum(a != b for a, b in zip(bits(L, y, x), bits(R, y, x - 2)))
    assert buf[0, y, x] == ham


def test_bt_is_insensitive_to_half_pixel_sampling(registry):
    """A linear ramp shifted by half a pixel has zero Birchfield-Tomasi dissimilarity,
    while plain absolute difference is not zero."""
    x = np.arange(64, dtype=np.float32)
    L = np.tile(x / 64, (8, 1))
    R = np.tile((x + 0.5) / 64, (8, 1))
    bt, sad = registry.create("cost", "bt"), registry.create("cost", "sad")
    buf = np.zeros((1, 8, 64), np.float32)
    bt.terms(bt.features(L), bt.features(R), 0, buf)
    assert np.abs(buf[0, :, 2:-2]).max() < 1e-6
    sad.terms(sad.features(L), sad.features(R), 0, buf)
    assert buf[0, :, 2:-2].min() > 0.005


@pytest.mark.parametrize("name", COSTS)
def test_constant_images_give_defined_scores(registry, name):
    flat = np.full((40, 50), 0.5, np.float32)
    black = np.zeros((40, 50), np.float32)
    seg = grid_seg(40, 50, 10, 10)
    for mode in ("segments", "pixels"):
        sup = Support(mode, radius=2, bounded=True, segmentation=seg)
        for L, R in ((flat, flat), (black, flat), (black, black)):
            v = registry.create("cost", name).score(L, R, (0, 3), sup).values
            assert np.isfinite(v[0]).all(), (name, mode)
            assert (v[np.isfinite(v)] >= 0).all() and (v[np.isfinite(v)] <= 1).all()


@pytest.mark.parametrize("name,transform", [
    ("zncc", lambda im: 0.6 * im + 0.2),
    ("ncc", lambda im: 0.5 * im),
    ("census", lambda im: im ** 2.2),
    ("rank", lambda im: im ** 0.5),
    ("nmi", lambda im: np.sqrt(im)),
    ("gradient-sad", lambda im: np.clip(im + 0.1, 0, 2)),
])
def test_declared_invariance_holds_on_a_real_view(registry, motorcycle, name, transform):
    L = grey(motorcycle.left)[100:200, 200:360]
    R = grey(motorcycle.right)[100:200, 200:360]
    sup = Support("segments", segmentation=grid_seg(100, 160, 20, 20))
    cost = registry.create("cost", name)
    a = cost.score(L, R, (0, 20), sup).values
    b = cost.score(L, transform(R).astype(np.float32), (0, 20), sup).values
    assert np.allclose(a, b, atol=2e-4, equal_nan=True)


def test_color_rgb_differs_from_grey_and_stays_in_range(registry, shift_pair):
    sup = Support("pixels", radius=2, bounded=False)
    g = registry.create("cost", "sad").score(shift_pair.left, shift_pair.right, (0, 4), sup).values
    c = registry.create("cost", "sad", {"color": "rgb"}).score(
        shift_pair.left, shift_pair.right, (0, 4), sup).values
    assert not np.allclose(g, c, equal_nan=True)
    assert np.nanmax(c) <= 1 and np.nanmin(c) >= 0


def test_bad_census_window(registry):
    from fusionstereo.plugin.errors import ParameterError
    with pytest.raises(ParameterError, match="odd"):
        registry.create("cost", "census", {"window_height": 4})
    with pytest.raises(ParameterError, match="at most 64"):
        registry.create("cost", "census", {"window_height": 9, "window_width": 9})


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(np.float32, st.integers(1, 400),
                  elements=st.sampled_from([-np.inf, -3.5, -2.0 ** -100, -0.0, 0.0, 2.0 ** -100, 0.25,
                                            1.0, 7e5, np.inf])
                  | st.floats(-1e6, 1e6, width=32)))
def test_sorting_order_sorts_as_argsort(v):
    from fusionstereo_plugins.cost.mutual_information import _rank_bins, sorting_order
    order = sorting_order(v)
    assert order.dtype == np.intp and np.array_equal(np.sort(order), np.arange(v.size))
    assert np.array_equal(v[order], np.sort(v))
    # the bins depend on the order only through the ranks, which ties share
    for bins in (2, 7, 32):
        assert np.array_equal(_rank_bins(v, order, bins), _rank_bins(v, np.argsort(v), bins))
