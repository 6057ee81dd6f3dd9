import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fusionstereo
from fusionstereo.matching.cache import StageCache
from fusionstereo.matching.metrics import evaluate_pair
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo.plugin.errors import FusionStereoError, InputError, ParameterError

PAPER_LIKE = {
    "segmenter": {"plugin": "slic", "n_segments": 200},
    "costs": {"ncc": {}, "nmi": {"bins": 16}, "gsad": {"plugin": "gradient-sad"}},
    "fuser": {"plugin": "mix", "inputs": {"dc1": ["ncc"], "dc2": ["nmi", "gsad"]}, "weight": 0.5},
    "selector": {"plugin": "argmax", "input": "dc2"},
}


def test_api_match_recovers_synthetic_shift(shift_pair):
    cfg = {"support": {"mode": "pixels", "radius": 3, "bounded": False},
           "costs": {"census": {}}, "refiners": [{"plugin": "lr-check"}]}
    out = fusionstereo.match(shift_pair.left, shift_pair.right, shift_pair.disparities, config=cfg)
    assert out.values.shape == shift_pair.shape and out.values.dtype == np.float32
    assert {"segment", "score", "select", "refine:lr-check", "total"} <= set(out.timings)
    m = evaluate_pair(out.values, shift_pair)
    assert m["nonocc_bad1"] < 8.0


def test_default_pipeline_runs_and_beats_census_floor_on_synthetic(shift_pair):
    out = fusionstereo.match(shift_pair.left, shift_pair.right, shift_pair.disparities)
    assert evaluate_pair(out.values, shift_pair)["bad1"] < 10.0


def test_stage_cache_reuses_segments_and_scores_when_alpha_changes(shift_pair):
    cache = StageCache()
    results = []
    for alpha in (0.1, 0.5, 0.9):
        cfg = dict(PAPER_LIKE, fuser=dict(PAPER_LIKE["fuser"], weight=alpha))
        results.append(Pipeline(cfg, cache=cache).run(shift_pair).values)
    # 1 segmentation + 3 cost scores computed once; the other two runs hit the cache
    assert cache.misses == 4 and cache.hits == 8
    assert not np.array_equal(results[0], results[2], equal_nan=True)


def test_disk_cache_survives_a_new_process_cache(tmp_path, shift_pair):
    a = StageCache(folder=tmp_path)
    Pipeline(PAPER_LIKE, cache=a).run(shift_pair)
    b = StageCache(folder=tmp_path)
    Pipeline(PAPER_LIKE, cache=b).run(shift_pair)
    assert b.misses == 0 and b.hits == 4


def test_segment_mode_paints_segments(shift_pair):
    out = Pipeline(PAPER_LIKE, cache=StageCache(enabled=False)).run(shift_pair)
    labels = out.extras["segmentation"].labels
    for s in range(0, labels.max(), 17):
        vals = out.values[labels == s]
        assert np.all(vals == vals[0]) or np.isnan(vals).all()


@pytest.mark.parametrize("cfg,msg", [
    ({"costs": {"census": {}}, "selecter": {}}, "unknown key 'selecter'.*did you mean 'selector'"),
    ({"costs": {"census": {}}}, "support mode 'segments' needs a segmenter"),
    ({"support": {"mode": "pixel"}, "costs": {"census": {}}}, "not one of segments, pixels"),
    ({"support": {"mode": "pixels"}, "costs": {}}, "one or more costs"),
    ({"support": {"mode": "pixels"}, "costs": {"x": {"plugin": "nope"}}}, "unknown cost 'nope'"),
    ({"support": {"mode": "pixels"}, "costs": {"census": {"window": 3}}},
     r"costs.census: unknown parameter 'window'.*valid parameters: window_height, window_width"),
    ({"support": {"mode": "pixels"}, "costs": {"census": {}}, "fuser": {"weight": 1}},
     "fuser: missing 'plugin'"),
])
def test_config_errors(cfg, msg):
    with pytest.raises(FusionStereoError, match=msg):
        Pipeline(cfg)


def test_fuser_names_unknown_cost(shift_pair):
    cfg = dict(PAPER_LIKE, fuser={"plugin": "mix", "inputs": {"dc1": ["zncc"]}})
    with pytest.raises(ParameterError, match="no cost named 'zncc'; costs: ncc, nmi, gsad"):
        Pipeline(cfg, cache=StageCache(enabled=False)).run(shift_pair)


@pytest.mark.parametrize("disparities,msg", [((5, 2), "empty"), ((0, 500), "wider than the image")])
def test_bad_ranges(shift_pair, disparities, msg):
    with pytest.raises(InputError, match=msg):
        fusionstereo.match(shift_pair.left, shift_pair.right, disparities)


def test_bad_images(shift_pair):
    with pytest.raises(InputError, match="differ in size"):
        fusionstereo.match(shift_pair.left, shift_pair.right[:, :-1], (0, 4))
    bad = shift_pair.right.copy()
    bad[3, 3] = np.nan
    with pytest.raises(InputError, match="NaN or inf"):
        fusionstereo.match(shift_pair.left, bad, (0, 4))


def test_mix_fuser_formula():
    from fusionstereo_plugins.fuser import Mix

    from fusionstereo.matching.types import Scores
    a = Scores(np.array([[0.2, 0.4]], np.float32), np.array([0]), "segments")
    b = Scores(np.array([[1.0, np.nan]], np.float32), np.array([0]), "segments")
    c = Scores(np.array([[0.0, 0.5]], np.float32), np.array([0]), "segments")
    out = Mix(inputs={"x": ["a", "b"]}, weight=0.25).fuse({"a": a, "b": b})
    assert out["x"][0, 0] == pytest.approx(0.25 * 0.2 + 0.75 * 1.0) and np.isnan(out["x"][0, 1])
    out = Mix(inputs={"x": ["a", "b", "c"]}, weights={"x": [2, 1, 1]}).fuse({"a": a, "b": b, "c": c})
    assert out["x"][0, 0] == pytest.approx(0.5 * 0.2 + 0.25 * 1.0)
    with pytest.raises(ParameterError, match="3 costs need 3 weights"):
        Mix(inputs={"x": ["a", "b", "c"]}).fuse({"a": a, "b": b, "c": c})


def test_argmax_ties_nan_and_subpixel():
    from fusionstereo_plugins.selector.wta import best_of
    ds = np.arange(3, 8)
    v = np.array([[0.1, np.nan, 0.5], [0.9, np.nan, 0.5], [0.9, np.nan, 0.5],
                  [0.2, np.nan, 0.7], [0.1, np.nan, 0.6]], np.float32)
    out = best_of(v, ds, False)
    assert out[0] == 4 and np.isnan(out[1]) and out[2] == 6
    # parabola through (5, 0.5), (6, 0.7), (7, 0.6): vertex at 6 + 0.5 * (0.5 - 0.6) / (0.5 - 1.4 + 0.6)
    sub = best_of(v, ds, True)
    assert sub[2] == pytest.approx(6 + 0.5 * (-0.1) / (-0.3), abs=1e-5)


def test_same_inputs_same_numbers(shift_pair):
    a = Pipeline(PAPER_LIKE, cache=StageCache(enabled=False)).run(shift_pair).values
    b = Pipeline(PAPER_LIKE, cache=StageCache(enabled=False)).run(shift_pair).values
    assert np.array_equal(a, b, equal_nan=True)


def test_sgm_selector_smooths_a_noisy_volume_and_needs_pixel_mode():
    from fusionstereo_plugins.selector.sgm import SGM
    from fusionstereo_plugins.selector.wta import best_of
    rng = np.random.default_rng(0)
    D, H, W = 16, 40, 60
    truth = np.where(np.arange(W)[None, :] < 30, 4, 9) * np.ones((H, 1), int)
    sim = np.full((D, H, W), 0.5, np.float32)
    sim[truth, np.arange(H)[:, None], np.arange(W)[None, :]] = 0.6
    sim += rng.normal(0, 0.08, sim.shape).astype(np.float32)
    ds = np.arange(D)
    wta = np.mean(best_of(sim, ds, False) == truth)              # about 1/3 right
    default = np.mean(SGM(paths=8).select({"s": sim}, ds)[0] == truth)
    strong = np.mean(SGM(p1=0.2, p2=2.0, paths=4).select({"s": sim}, ds)[0] == truth)
    assert wta < 0.4 and default > 2 * wta and strong > 0.95
    with pytest.raises(ParameterError, match="pixel support"):
        SGM().select({"s": sim[:, 0, :]}, ds)


def _textbook_path_sums(C, p1, p2, offsets):
    """Hirschmueller's recurrence (PAMI 2008, eq. 13) written plainly: for each path, whose
    previous pixel is p + offset, L(p, d) = C(p, d) + min(L(p', d), L(p', d -+ 1) + p1,
    min L(p') + p2) - min L(p'), and L = C where p' lies outside the image."""
    H, W, D = C.shape
    S = np.zeros((H, W, D), np.int64)
    for oy, ox in offsets:
        L = np.zeros((H, W, D), np.int64)
        for y in (range(H) if oy <= 0 else range(H - 1, -1, -1)):
            for x in (range(W) if ox <= 0 else range(W - 1, -1, -1)):
                yp, xp = y + oy, x + ox
                c = C[y, x].astype(np.int64)
                if not (0 <= yp < H and 0 <= xp < W):
                    L[y, x] = c
                    continue
                prev = L[yp, xp]
                m = prev.min()
                step = np.full(D, np.iinfo(np.int64).max // 2)
                step[1:] = np.minimum(step[1:], prev[:-1] + p1)
                step[:-1] = np.minimum(step[:-1], prev[1:] + p1)
                L[y, x] = c + np.minimum(np.minimum(prev, step), m + p2) - m
        S += L
    return S


@pytest.mark.parametrize("seed", range(6))
def test_sgm_padded_disparities_change_no_result(seed, monkeypatch):
    """The selector holds its costs at a padded count of disparities (so that its loops have
    no scalar remainder): its left and right disparities equal those of the costs held at
    the real count, with undefined pixels (every cost COST_SCALE: where the padded entries
    come nearest to the real ones) and a cheap last disparity next to the padding."""
    from fusionstereo_plugins.selector import sgm
    rng = np.random.default_rng(seed)
    H, W = int(rng.integers(3, 12)), int(rng.integers(3, 15))
    n = (3, 7, 12, 19, 29, 45)[seed]
    sim = rng.random((n, H, W)).astype(np.float32)
    sim[:, rng.random((H, W)) < 0.3] = np.nan
    sim[-1][rng.random((H, W)) < 0.3] = 1.0
    ds = np.arange(n) - 2
    params = [{}, {"p1": 0.0, "p2": 0.0, "paths": 4}, {"p1": 0.2, "p2": 0.2, "right": "diagonal"},
              {"p1": 0.1, "p2": 1.0, "subpixel": True}, {"uniqueness": 10.0},
              {"uniqueness": 30.0, "right": "diagonal"}][seed]
    assert sgm.padded(n) > n
    got = sgm.SGM(**params).select({"s": sim}, ds)
    monkeypatch.setattr(sgm, "padded", lambda k: k)
    want = sgm.SGM(**params).select({"s": sim}, ds)
    assert np.array_equal(got[0], want[0], equal_nan=True)
    assert np.array_equal(got[1]["right"], want[1]["right"], equal_nan=True)


def test_sgm_padding_rule():
    from fusionstereo_plugins.selector.sgm import padded
    # whole pairs of vectors kept; a remainder of 1 or 2 kept; 3 or more rounded up to 32
    assert [padded(k) for k in (16, 32, 33, 34, 35, 51, 64, 66, 75, 80, 112, 256)] == \
        [32, 32, 33, 34, 64, 64, 64, 66, 96, 96, 128, 256]


@pytest.mark.parametrize("paths", [4, 8])
# an odd and an even height: the downward and upward sweeps split the rows between their
# two phases
@pytest.mark.parametrize("H", [9, 8])
def test_sgm_path_sums_and_winners_equal_the_textbook_recurrence(paths, H):
    from fusionstereo_plugins.selector.sgm import path_sums, penalties, winners
    rng = np.random.default_rng(3)
    W, D = 13, 7
    C = rng.integers(0, 256, (H, W, D)).astype(np.uint8)
    C[2:5, 3:8] = (np.arange(D)[None, None, :] != 2) * 200      # a region that wants d = 2
    p1, p2 = penalties(0.03, 0.2)
    offsets = [(0, -1), (0, 1), (-1, 0), (1, 0)]
    if paths == 8:
        offsets += [(-1, -1), (-1, 1), (1, -1), (1, 1)]
    want = _textbook_path_sums(C, int(p1), int(p2), offsets)
    got = path_sums(C, p1, p2, paths)
    assert np.array_equal(got.astype(np.int64), want)
    # winners: the first d at the least sum, refused unless it beats every sum more than one
    # disparity away by the uniqueness ratio
    ds = np.arange(D) + 5
    ratio = 0.5
    left, _, around = winners(got, ds, np.ones((H, W), bool), ratio, False)
    arg = want.argmin(axis=2)
    best = want.min(axis=2)
    far = np.where(np.abs(np.arange(D)[None, None, :] - arg[..., None]) > 1, want, 1 << 40)
    unique = best * (1 + ratio) < far.min(axis=2)
    assert unique.any() and not unique.all()
    assert np.array_equal(np.isnan(left), ~unique)
    assert np.array_equal(left[unique], ds[arg[unique]])
    assert np.array_equal(around[1][unique], best[unique])


@given(st.integers(1, 70), st.integers(0, 2**32 - 1), st.integers(-6, 3))
@settings(max_examples=40, deadline=None)
def test_sgm_winners_take_the_first_least_sum(D, seed, shift):
    """Both winner kernels against numpy's argmin (the first of equal minima) on sums with
    many ties and values up to 65535: the kernels pack a uint16 sum above its index."""
    from fusionstereo_plugins.selector.sgm import right_winners, winners
    rng = np.random.default_rng(seed)
    H, W = 3, 17
    S = rng.choice(np.array([0, 1, 7, 65534, 65535], np.uint16), (H, W, D + rng.integers(0, 3)))
    ds = np.arange(D, dtype=np.int64) + shift
    left, _, _ = winners(S, ds, np.ones((H, W), bool), 0.0, False)
    assert np.array_equal(left, ds[S[:, :, :D].argmin(axis=2)].astype(np.float32))
    # uint16 sums (SGM's, packed) and float ones (a volume's negated scores, a scan)
    for sums in (S, S.astype(np.float32) - 3.5):
        right = right_winners(sums, ds, W)
        for y in range(H):
            for x in range(W):
                ok = [i for i in range(D) if 0 <= x + ds[i] < W]
                want = ds[ok[int(np.argmin(S[y, x, ok]))]] if ok else np.nan
                assert np.array_equal(right[y, x], np.float32(want), equal_nan=True)


def test_sgm_in_a_pipeline(shift_pair):
    cfg = {"support": {"mode": "pixels", "radius": 2, "bounded": False},
           "costs": {"census": {}}, "selector": {"plugin": "sgm", "paths": 4}}
    out = Pipeline(cfg, cache=StageCache(enabled=False)).run(shift_pair)
    assert evaluate_pair(out.values, shift_pair)["nonocc_bad1"] < 5.0


def test_every_ablation_pipeline_the_docs_cite_is_valid(registry):
    """benchmarks/ablation/*.toml are the configurations behind the README's and the docs'
    comparisons: each must pass the checks a study makes before any run (a rule-base path
    misspelt in one would otherwise surface minutes into a benchmark)."""
    import tomllib
    from pathlib import Path

    from fusionstereo.matching.pipeline import validate_pipeline
    files = sorted((Path(__file__).parents[1] / "benchmarks" / "ablation").glob("*.toml"))
    assert len(files) >= 5
    for f in files:
        validate_pipeline(tomllib.loads(f.read_text())["pipeline"], registry, where=f.name)
    broken = tomllib.loads((files[0].parent / "fuzzy-confidence-tuned.toml").read_text())["pipeline"]
    broken["fuser"]["mf"] = {"texture": {"Flatt": {"b": 0.6}}}
    with pytest.raises(FusionStereoError, match="no term 'Flatt' .did you mean 'Flat'"):
        validate_pipeline(broken, registry)
