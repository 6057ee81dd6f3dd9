"""The fast paths give what the plain ones give: fused cost kernels equal the costs' reference
terms and finish, a pair matched in strips of rows equals it matched whole, two threads
equal one, and the right view read from the volume is the right view."""
import numpy as np
import pytest

from fusionstereo import Segmentation, Support
from fusionstereo.kinds.cost import TermCost
from fusionstereo.matching.cache import StageCache
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo.matching.threads import n_threads, set_threads

from fixtures import synthetic_pair

COSTS = ["census", "rank", "ncc", "zncc", "sad", "ssd", "bt", "gradient-sad", "nmi"]


@pytest.fixture(scope="module")
def pair():
    # slanted, occluding, colour: every kind of window near every border
    return synthetic_pair(80, 60, 9, seed=7)


@pytest.fixture(scope="module")
def supports(registry, pair):
    seg = registry.create("segmenter", "slic", {"n_segments": 60}).segment(pair.left)
    return {"segments": Support("segments", segmentation=seg),
            "pixels bounded r1": Support("pixels", radius=1, bounded=True, segmentation=seg),
            # radius 1 has a one-pass path of its own for the moments and census
            # (plugins/cost/window3.py)
            "pixels box r1, any overlap": Support("pixels", radius=1, bounded=False, min_overlap=0.0),
            "pixels bounded r1, whole windows": Support("pixels", radius=1, bounded=True,
                                                        segmentation=seg, min_overlap=1.0),
            "pixels bounded r3": Support("pixels", radius=3, bounded=True, segmentation=seg),
            "pixels box r2": Support("pixels", radius=2, bounded=False)}


@pytest.mark.parametrize("name", COSTS)
def test_fused_kernel_equals_the_reference_terms_and_finish(registry, pair, supports, name):
    cost = registry.create("cost", name)
    reference = getattr(cost, "reference", None) or (lambda *a: TermCost.score(cost, *a))
    for label, sup in supports.items():
        for disparities in ((0, 9), (-4, 3), (70, 79)):
            fast = cost.score(pair.left, pair.right, disparities, sup).values
            ref = reference(pair.left, pair.right, disparities, sup).values
            assert fast.shape == ref.shape
            assert np.array_equal(np.isnan(fast), np.isnan(ref)), f"{label} {disparities}: NaN differ"
            diff = np.nanmax(np.abs(fast - ref))
            assert diff <= 1e-5, f"{name}, {label}, disparities {disparities}: differs by {diff:.2e}"



@pytest.mark.parametrize("bins", [2, 7, 256])
def test_nmi_kernel_equals_the_reference_at_any_bin_count(registry, pair, supports, bins):
    # the kernel keys its joint cells as a x bins + b with one cell more for the pixels the
    # image's edge cuts off: 256 bins make 65,536 real cells, past any 16-bit key
    cost = registry.create("cost", "nmi", {"bins": bins})
    for label in ("segments", "pixels bounded r1", "pixels box r2"):
        for disparities in ((0, 9), (-4, 3)):
            fast = cost.score(pair.left, pair.right, disparities, supports[label]).values
            ref = cost.reference(pair.left, pair.right, disparities, supports[label]).values
            assert np.array_equal(np.isnan(fast), np.isnan(ref)), f"{label} {disparities}"
            diff = np.nanmax(np.abs(fast - ref))
            assert diff <= 1e-5, f"{bins} bins, {label}, {disparities}: differs by {diff:.2e}"

def test_a_pair_matched_in_strips_equals_it_matched_whole(registry):
    pair = synthetic_pair(150, 110, 14, seed=5)
    cfg = registry.get("matcher", "fusion").default_pipeline()
    whole = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    assert "strip_rows" not in whole.extras
    for rows in (5, 23):
        tiled = Pipeline(cfg, cache=StageCache(enabled=False), rows=rows).run(pair)
        assert tiled.extras["strip_rows"] == rows
        assert np.array_equal(whole.values, tiled.values, equal_nan=True), f"strips of {rows} rows"


def test_strips_are_chosen_when_the_volumes_would_not_fit(registry):
    pair = synthetic_pair(100, 80, 10, seed=1)
    cfg = registry.get("matcher", "fusion").default_pipeline()
    # 3 float volumes of 100 x 80 x 11: 1 MB; a 200 kB budget forces strips
    small = Pipeline(cfg, cache=StageCache(enabled=False), volume_bytes=200_000).run(pair)
    assert 0 < small.extras["strip_rows"] < 80
    cfg["costs"]["nmi"] = {}          # a cost that ranks the whole image cannot be stripped
    assert "strip_rows" not in Pipeline(cfg, cache=StageCache(enabled=False),
                                        volume_bytes=200_000).run(pair).extras


def test_two_threads_give_what_one_gives(registry):
    pair = synthetic_pair(120, 90, 12, seed=9)
    before = n_threads()
    out = {}
    try:
        for k in (1, 2):
            assert set_threads(k) == k
            for name, cfg in (("default", registry.get("matcher", "fusion").default_pipeline()),
                              ("paper", registry.get("matcher", "fusion").preset("paper-fuzzy"))):
                out[(name, k)] = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair).values
    finally:
        set_threads(before)
    for name in ("default", "paper"):
        assert np.array_equal(out[(name, 1)], out[(name, 2)], equal_nan=True), name


def test_the_right_view_comes_from_the_volume_unless_a_cost_says_no(registry, monkeypatch):
    pair = synthetic_pair(120, 90, 12, seed=4)
    cfg = registry.get("matcher", "fusion").default_pipeline()
    runs = []
    original = Pipeline.run

    def counting(self, p, refine=True):
        runs.append(p.name)
        return original(self, p, refine)
    monkeypatch.setattr(Pipeline, "run", counting)
    result = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    assert runs == [pair.name], "the right view needed a second pipeline"
    right = result.extras["right"]
    known = np.isfinite(pair.gt_right) & np.isfinite(right)
    assert np.mean(np.abs(right[known] - pair.gt_right[known]) <= 1) > 0.8
    census = registry.get("cost", "census")
    monkeypatch.setattr(census, "right_view", False)
    runs.clear()
    Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    assert runs == [pair.name, pair.name + "-flipped"]


def test_segment_labels_are_what_a_cropped_strip_sees(pair):
    """Segmentation keeps its labels when cut to rows (the strips rely on it)."""
    labels = np.arange(12).reshape(3, 4)
    seg = Segmentation(labels[1:], 12)
    assert seg.n == 12 and seg.labels.shape == (2, 4)
