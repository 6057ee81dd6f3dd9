"""The fuzzy fuser: a rule base over the costs' scores and confidence inputs, on the compiled
path, equal to the rule base's exact path within its tolerance, in both support modes."""
import dataclasses

import numpy as np
import pytest
from fusionstereo_plugins.fuser import confidence
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fusionstereo import FuseContext, Support, fuzzy
from fusionstereo.matching.cache import StageCache
from fusionstereo.fuzzy import volume
from fusionstereo.matching.pipeline import Pipeline

from fixtures import DROP, synthetic_pair, write_study


@pytest.fixture(scope="module")
def pair():
    return synthetic_pair(90, 64, 8, seed=4)


def _scores(registry, pair, support):
    return {n: registry.create("cost", n).score(pair.left, pair.right, pair.disparities, support)
            for n in ("census", "zncc")}


@pytest.mark.parametrize("mode", ["pixels", "segments"])
def test_the_fused_volume_is_the_rule_bases_own_rating(registry, pair, mode):
    seg = registry.create("segmenter", "slic", {"n_segments": 80}).segment(pair.left)
    support = Support(mode, radius=1, bounded=mode == "pixels", segmentation=seg)
    scores = _scores(registry, pair, support)
    fuser = registry.create("fuser", "fuzzy", {"rulebase": "fusion-texture",
                                               "inputs": ["census", "zncc", "texture"]})
    fused = fuser.fuse(scores, FuseContext(pair.left, pair.right, support))["score"]
    c, z = scores["census"].values, scores["zncc"].values
    assert fused.shape == c.shape and fused.dtype == np.float32
    assert np.array_equal(np.isnan(fused), np.isnan(c) | np.isnan(z))
    tex = confidence.per_region(confidence.window_confidence("texture", pair.left, 2), support)
    system = fuzzy.load("fusion-texture")
    ok = ~np.isnan(fused)
    exact = system.evaluate_exact(c[ok], z[ok], np.broadcast_to(tex, c.shape)[ok])
    grid = volume.grid(system, (False, False, True), fuser.tolerance)
    assert grid is not None and grid.max_error <= fuser.tolerance
    # the measured error is a maximum over sample points; these are others
    assert np.max(np.abs(fused[ok] - exact)) <= fuser.tolerance
    assert np.mean(np.abs(fused[ok] - exact)) <= 2e-3


def _reordered(system, perm):
    from fusionstereo.fuzzy.system import FuzzySystem, Rule
    rules = [Rule([r.antecedent[i] for i in perm], list(r.consequent), r.weight, r.connection)
             for r in system.rules]
    return FuzzySystem("reordered", [system.inputs[i] for i in perm], system.outputs, rules)


def test_the_grid_kernel_reads_what_its_error_was_measured_on():
    """The numba kernel and the table's own lookup (on which max_error is measured) agree,
    NaN in any input gives NaN, and where the confidence stands among the inputs does not
    change a number."""
    system = fuzzy.load("fusion-texture")
    rng = np.random.default_rng(3)
    a, b = rng.random((2, 6, 500)).astype(np.float32)
    c = rng.random((1, 500)).astype(np.float32)
    a[1, 7], b[2, 9], c[0, 11] = np.nan, np.nan, np.nan
    fused = system.rate(a, b, c, tolerance=2e-2)
    grid = volume.grid(system, (False, False, True), 2e-2)
    want = grid.lookup([a.ravel(), b.ravel(), np.broadcast_to(c, a.shape).ravel()]).reshape(a.shape)
    nan = np.isnan(a) | np.isnan(b) | np.isnan(c)
    assert np.array_equal(np.isnan(fused), nan)
    assert np.allclose(fused[~nan], want[~nan], atol=1e-6)
    first = _reordered(system, [2, 0, 1])
    assert np.array_equal(first.rate(c, a, b, tolerance=2e-2), fused, equal_nan=True)


def test_two_score_volumes_on_the_grid_and_a_tolerance_it_cannot_meet():
    system = fuzzy.load("radiometric-36")
    rng = np.random.default_rng(4)
    a, b = rng.random((2, 5, 300)).astype(np.float32)
    grid = volume.grid(system, (False, False), 1e-2)
    assert grid is not None and grid.codes.ndim == 2 and grid.max_error <= 1e-2
    exact = system.evaluate_exact(a.ravel(), b.ravel()).reshape(a.shape)
    assert np.max(np.abs(system.rate(a, b, tolerance=1e-2) - exact)) <= 1e-2
    # nearest nodes cannot reach 1e-4: no grid, and the multilinear table serves instead
    assert volume.grid(system, (False, False), 1e-4) is None
    assert volume.grid(system, (True, False), 1e-2) is None      # a confidence and one score: not a grid


def test_confidences_have_their_documented_values():
    flat = np.full((20, 30), 0.4, np.float32)
    noise = np.random.default_rng(0).random((20, 30)).astype(np.float32)
    assert np.allclose(confidence.window_confidence("texture", flat, 2), 0.0, atol=1e-6)
    assert confidence.window_confidence("texture", noise, 2)[5:-5, 5:-5].min() > 0.99
    two_levels = np.where(np.indices((20, 30)).sum(0) % 2 == 0, 100 / 255, 104 / 255).astype(np.float32)
    # a deviation of two 8-bit levels scores 1 - exp(-(2 / 255) / 0.02) = 0.324
    assert np.allclose(confidence.window_confidence("texture", two_levels, 2)[5:-5, 5:-5], 0.324, atol=0.03)
    black = flat.copy()
    black[:, :15] = 0.0
    sat = confidence.window_confidence("saturation", black, 1)
    assert sat[10, 3] == 1.0 and sat[10, 25] == 0.0 and abs(sat[10, 15] - 1 / 3) < 1e-6
    # one region, curve peaked at d = 2 (0.9), second best outside its neighbours 0.5
    curve = np.array([0.5, 0.7, 0.9, 0.8, 0.3, 0.2], np.float32)[:, None]
    assert np.allclose(confidence.curve_confidence("margin", curve), 0.4)
    assert np.allclose(confidence.curve_confidence("peak-ratio", curve), 1 - 0.5 / 0.9)


def test_left_right_agreement_of_one_cost():
    """Left winners d = 2 agree with the right view's winners; left pixel 8 of row 1 prefers
    d = 4, but right pixel 4 is better matched by left pixel 6 at d = 2: it disagrees."""
    D, H, W = 5, 3, 12
    v = np.full((D, H, W), 0.1, np.float32)
    v[2] = 0.9
    v[:, 1, 8] = 0.1
    v[4, 1, 8] = 0.95
    v[2, 1, 6] = 0.99
    lr = confidence.curve_confidence("lr", v)
    assert lr[0, 6] == 1.0 and lr[1, 8] == 0.0
    # the same volume read as disparities -3..1 (a negative range): the same agreement
    assert np.array_equal(confidence.curve_confidence("lr", v, np.arange(-3, 2))[:, 4:W - 4],
                          confidence.curve_confidence("lr", v)[:, 4:W - 4])


@pytest.mark.parametrize("rulebase, inputs", [
    ("fusion-texture", ["census", "zncc", "texture"]),       # the grid table, a confidence
    ("fusion-rated", ["census", "zncc"]),                    # one score per rule
    ("fusion-confidence", ["census", "zncc", "texture"])])   # affine in the scores
def test_the_fuzzy_fuser_in_the_default_pipeline_matches_in_strips_as_whole(registry, rulebase,
                                                                            inputs):
    # a strip's scores are views of rows, rated plane by plane: the same numbers
    pair = synthetic_pair(120, 90, 12, seed=5)
    cfg = registry.get("matcher", "fusion").default_pipeline()
    cfg["fuser"] = {"plugin": "fuzzy", "rulebase": rulebase, "inputs": inputs}
    whole = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    tiled = Pipeline(cfg, cache=StageCache(enabled=False), rows=17).run(pair)
    assert tiled.extras["strip_rows"] == 17
    assert np.array_equal(whole.values, tiled.values, equal_nan=True)
    bad1 = np.mean(np.abs(whole.values - pair.gt)[np.isfinite(pair.gt)] > 1)
    assert bad1 < 0.15


def test_inputs_that_name_nothing_are_refused_with_the_known_names(registry, pair):
    from fusionstereo import ParameterError
    support = Support("pixels", radius=1)
    scores = _scores(registry, pair, support)
    fuser = registry.create("fuser", "fuzzy", {"rulebase": "fusion-texture",
                                               "inputs": ["census", "zncc", "textur"]})
    with pytest.raises(ParameterError, match="'textur' is neither a cost .* nor a confidence .*texture"):
        fuser.fuse(scores, FuseContext(pair.left, pair.right, support))
    fuser = registry.create("fuser", "fuzzy", {"rulebase": "fusion-texture",
                                               "inputs": ["census", "texture"]})
    with pytest.raises(ParameterError, match="takes 3 inputs"):
        fuser.fuse(scores, FuseContext(pair.left, pair.right, support))


def test_the_papers_rule_base_as_a_fuser_before_sgm(registry):
    """paper-fuzzy-sgm: radiometric-36 over dc1 = ncc and dc2 = alpha nmi + (1 - alpha) gsad,
    mixed as the mix fuser mixes them, then SGM; alpha is the fuser's weight."""
    from fusionstereo_plugins.fuser import Mix
    pair = synthetic_pair(96, 72, 10, seed=6)
    cfg = registry.get("matcher", "fusion").preset("paper-fuzzy-sgm")
    support = Support("pixels", radius=2)
    scores = {label: registry.create("cost", table.get("plugin", label),
                                     {k: v for k, v in table.items() if k != "plugin"})
              .score(pair.left, pair.right, pair.disparities, support)
              for label, table in cfg["costs"].items()}
    fuser = registry.create("fuser", "fuzzy", {**{k: v for k, v in cfg["fuser"].items() if k != "plugin"},
                                               "weight": 0.3})
    fused = fuser.fuse(scores, FuseContext(pair.left, pair.right, support))["score"]
    mixed = Mix(inputs={"dc1": ["ncc"], "dc2": ["nmi", "gsad"]}, weight=0.3).fuse(scores)
    want = fuzzy.load("radiometric-36").rate(mixed["dc1"], mixed["dc2"], tolerance=1e-2)
    assert np.array_equal(fused, want, equal_nan=True)
    out = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    bad1 = np.mean(np.abs(out.values - pair.gt)[np.isfinite(pair.gt)] > 1)
    assert bad1 < 0.2, bad1


def rulebase_study(rules, variable):
    """A Taguchi L4 over a term's corner (of ``variable``), a rule's weight and the defuzzifier."""
    return dict(
        study={"name": "rule-base-factors"},
        data={"dataset": {"width": 96, "height": 72, "max_disparity": 10, "seeds": [2]}},
        pipeline={"support": {"bounded": False}, "costs": {"sad": DROP, "census": {}, "zncc": {}},
                  "fuser": {"plugin": "fuzzy", "rulebase": str(rules), "inputs": ["census", "zncc"]},
                  "selector": {"plugin": "argmax"}},
        experiment={
            "name": "terms",
            "design": {"plugin": "taguchi", "array": "L4"},
            "factors": {"radius": DROP,
                        "high_b": {"path": f"pipeline.fuser.mf.{variable}.High.b", "levels": [0.6, 1.0]},
                        "weight": {"path": "pipeline.fuser.rule_weights.2", "levels": [0.1, 1.0]},
                        "defuzz": {"path": "pipeline.fuser.defuzz", "levels": ["centroid", "mom"]}},
            "analyses": [{"plugin": "taguchi-sn", "kind": "smaller"}],
        })


def test_rule_base_numbers_are_study_factors(tmp_path, rulebase_file):
    """A Taguchi L4 over a term's corner, a rule's weight and the defuzzifier, through run;
    a misspelt variable fails before any run, naming it and the known ones."""
    import pandas as pd

    from fusionstereo.study import run_study
    from fusionstereo.study.schema import StudyError
    two = rulebase_file(["if census is Low and zncc is Low then score is Low",
                         "if census is Low and zncc is High then score is Middle",
                         "if census is High and zncc is Low then score is Middle",
                         "if census is High and zncc is High then score is High"],
                        system={"type": "mamdani"},
                        inputs={"census": ["Low", "High"], "zncc": ["Low", "High"]},
                        outputs={"score": ["Low", "Middle", "High"]})
    path = write_study(tmp_path, rulebase_study(two, "census"), filename="s.toml")
    s = run_study(path, tmp_path / "out", quiet=True)
    assert s.failed == 0 and not s.analysis_errors, (s.failures, s.analysis_errors)
    runs = pd.read_csv(tmp_path / "out" / "tables" / "runs.csv")
    runs = runs[runs["phase"] == "design"]                      # beside the optimum's confirmation
    assert len(runs) == 4 and runs["bad1"].nunique() > 1       # the factors change the result
    write_study(tmp_path, rulebase_study(two, "censsu"), filename="s.toml")
    with pytest.raises(StudyError, match="mf.censsu: no variable 'censsu' .did you mean 'census'"):
        run_study(path, tmp_path / "out2", quiet=True)
    assert not (tmp_path / "out2").exists()


def test_a_volume_the_table_cannot_serve_is_refused_not_rated_for_minutes():
    """mom jumps with its inputs, so its table misses a 1e-2 tolerance; rating a full volume
    on the exact path instead would take minutes: refused with the reason and the way out."""
    import fusionstereo.fuzzy as fz
    base = fz.load("radiometric-36")
    mom = fz.adjusted(base, defuzz="mom")
    a = np.random.default_rng(0).random((4, 100, 100)).astype(np.float32)
    small = mom.rate(a[:1, :10, :10], a[:1, :10, :10], tolerance=1e-2)      # fine on the exact path
    assert np.allclose(small.ravel(), mom.evaluate_exact(a[0, :10, :10].ravel(), a[0, :10, :10].ravel()))
    with pytest.raises(fz.FuzzyError, match="exceeds 0.01 of the output range, and the exact path over 40,000"):
        mom.rate(a, a, tolerance=1e-2, exact_limit=10_000)


def test_a_built_grid_table_is_read_back_from_the_cache_not_built_again(tmp_path, monkeypatch):
    from fusionstereo.fuzzy import grid_table as grid_module
    monkeypatch.setenv("FUSIONSTEREO_TABLE_CACHE", str(tmp_path))
    built = []
    real = grid_module.build
    monkeypatch.setattr(grid_module, "build", lambda *a, **k: built.append(1) or real(*a, **k))
    import copy

    def fresh():    # a system object of its own: its in-memory tables empty
        system = copy.deepcopy(fuzzy.load("radiometric-36"))
        system.clear_derived()
        return system

    first = volume.grid(fresh(), (False, False), 1e-2)
    again = volume.grid(fresh(), (False, False), 1e-2)
    assert built == [1] and len(list(tmp_path.glob("*.npz"))) == 1
    assert np.array_equal(first.codes, again.codes) and again.max_error == first.max_error
    # a tolerance no grid meets is remembered too; a damaged file is built again
    assert volume.grid(fresh(), (False, False), 1e-5) is None
    assert volume.grid(fresh(), (False, False), 1e-5) is None and built == [1, 1]
    for f in tmp_path.glob("*.npz"):
        f.write_bytes(b"not a table")
    assert volume.grid(fresh(), (False, False), 1e-2) is not None and len(built) == 3
    monkeypatch.setenv("FUSIONSTEREO_TABLE_CACHE", "off")
    volume.grid(fresh(), (False, False), 1e-2)
    assert len(built) == 4


def _sugeno(confidence_terms, consequents, defuzz="wtaver", no_fire="midpoint", score_rule=False):
    """Two score inputs (s1, s2) and one confidence c: a rule per confidence term, each with a
    linear consequent [p_s1, p_s2, p_c, constant]; ``score_rule`` adds a rule reading s1."""
    from fusionstereo.fuzzy.system import FuzzySystem, Rule, Term, Variable
    scores = [Variable(n, (0.0, 1.0), [Term("Low", "trimf", [-1.0, 0.0, 1.0])]) for n in ("s1", "s2")]
    conf = Variable("c", (0.0, 1.0), [Term(f"T{i}", kind, list(p))
                                      for i, (kind, p) in enumerate(confidence_terms)])
    out = Variable("y", (0.0, 1.0), [Term(f"O{i}", "linear", list(p)) for i, p in enumerate(consequents)])
    rules = [Rule([0, 0, i + 1], [i + 1]) for i in range(len(consequents))]
    if score_rule:
        rules.append(Rule([1, 0, 0], [1]))
    return FuzzySystem("affine", scores + [conf], [out], rules, kind="sugeno", and_method="min",
                       or_method="max", defuzz=defuzz, no_fire=no_fire)


_width = st.floats(0.05, 1.0, allow_nan=False)
_corners = st.tuples(st.floats(0.0, 1.0, allow_nan=False), _width, _width).map(
    lambda t: (t[0] - t[1], t[0], t[0] + t[2]))
_coef = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=25, deadline=None)
@given(corners=st.lists(_corners, min_size=1, max_size=3),
       coefs=st.lists(st.tuples(_coef, _coef, _coef, _coef), min_size=3, max_size=3),
       defuzz=st.sampled_from(["wtaver", "wtsum"]), seed=st.integers(0, 2**16))
# a term's corner inside a cell of the nodes, off its middle
@example(corners=[(-1.0, 0.0, 1.0), (0.0, 1.0, 2.0), (0.81645, 0.87145, 1.87145)],
         coefs=[(0.0,) * 4, (0.0,) * 4, (0.0, 0.0, 1.0, 1.0)], defuzz="wtaver", seed=0)
def test_sugeno_rules_on_confidences_alone_rate_a_volume_exactly(corners, coefs, defuzz, seed):
    """First-order Sugeno rules whose antecedents read the confidence alone make the output
    affine in the scores: rated as constant + coefficients x scores per region, it equals the
    exact path at every voxel (scores outside their range clipped as there, NaN -> NaN), with
    the rules fired per region, or read from nodes along the confidence within a tolerance."""
    system = _sugeno([("trimf", c) for c in corners], coefs[:len(corners)], defuzz=defuzz)
    assert volume.affine_inputs(system, (False, False, True))
    rng = np.random.default_rng(seed)
    for n, tolerance in ((300, 1e-3), (20_000, 1e-3), (20_000, 2e-2)):
        a, b = rng.uniform(-0.2, 1.2, (2, 3, n)).astype(np.float32)
        c = rng.random((1, n)).astype(np.float32)
        a[0, 5], b[2, 8], c[0, 13] = np.nan, np.nan, np.nan
        fused = system.rate(a, b, c, tolerance=tolerance)
        exact = system.evaluate_exact(a, b, np.broadcast_to(c, a.shape))
        assert np.array_equal(np.isnan(fused), np.isnan(exact))
        ok = ~np.isnan(exact)
        # float32 coefficients: 1e-5 of the four terms' reach; nodes: within the tolerance
        assert np.max(np.abs(fused[ok] - exact[ok])) <= (1e-5 if n == 300 else tolerance + 1e-5)


def test_the_affine_path_is_taken_only_where_it_is_exact():
    mamdani = fuzzy.load("fusion-texture")
    assert not volume.affine_inputs(mamdani, (False, False, True))
    reads_a_score = _sugeno([("trimf", (0, 0.5, 1))], [(1, 0, 0, 0)], score_rule=True)
    assert not volume.affine_inputs(reads_a_score, (False, False, True))
    system = fuzzy.load("fusion-confidence")
    assert volume.affine_inputs(system, (False, False, True))
    assert not volume.affine_inputs(system, (False, False, False))     # no confidence given once per region
    # a term that jumps (Flat's corners meet) is not read between nodes: fired at each region
    step = fuzzy.adjusted(system, mf={"texture": {"Flat": {"b": 0.3}}})
    assert volume.affine_nodes(step, (False, False, True), 2e-2) is None
    assert volume.affine_nodes(system, (False, False, True), 2e-2) is not None
    rng = np.random.default_rng(2)
    a, b = rng.random((2, 2, 20_000)).astype(np.float32)
    c = rng.random((1, 20_000)).astype(np.float32)
    c[0, :2000] = np.linspace(0.29, 0.31, 2000)
    exact = step.evaluate_exact(a, b, np.broadcast_to(c, a.shape))
    assert np.max(np.abs(step.rate(a, b, c, tolerance=2e-2) - exact)) <= 1e-5


def test_the_shipped_sugeno_rule_base_is_census_where_flat_and_the_mean_in_texture(registry, pair):
    """fusion-confidence in the fuzzy fuser, pixel support: census alone where the texture is
    Flat only, the weighted sum's mean where it is Textured only, a blend between."""
    from fusionstereo.matching.types import StereoPair
    left, right = pair.left.copy(), pair.right.copy()
    left[:, :40], right[:, :40] = 0.5, 0.5          # a flat stretch beside the textured scene
    pair = StereoPair(left, right, pair.disparities)
    support = Support("pixels", radius=1, bounded=True)
    scores = _scores(registry, pair, support)
    fuser = registry.create("fuser", "fuzzy", {"rulebase": "fusion-confidence", "radius": 2})
    fused = fuser.fuse(scores, FuseContext(pair.left, pair.right, support))["score"]
    c, z = scores["census"].values, scores["zncc"].values
    assert np.array_equal(np.isnan(fused), np.isnan(c) | np.isnan(z))
    tex = np.broadcast_to(confidence.window_confidence("texture", pair.left, 2)[None], c.shape)
    flat, textured = (tex <= 0.3) & ~np.isnan(fused), (tex >= 0.7) & ~np.isnan(fused)
    assert flat.sum() > 100 and textured.sum() > 100
    assert np.allclose(fused[flat], c[flat], atol=1e-5)
    assert np.allclose(fused[textured], 0.5 * (c + z)[textured], atol=1e-5)
    # its consequents are study factors, named by the inputs they multiply
    more = registry.create("fuser", "fuzzy", {"rulebase": "fusion-confidence", "radius": 2,
                                              "mf": {"score": {"Census": {"census": 0.5, "c": 0.25}}}})
    shifted = more.fuse(scores, FuseContext(pair.left, pair.right, support))["score"]
    assert np.allclose(shifted[flat], 0.5 * c[flat] + 0.25, atol=1e-5)
    with pytest.raises(fuzzy.FuzzyError, match=r"a linear term's parameters are census, zncc, texture, c"):
        fuzzy.adjusted(fuzzy.load("fusion-confidence"), mf={"score": {"Mean": {"p1": 1.0}}})


def _one_score_rules(terms, rules, defuzz="wtaver"):
    """Two score inputs; ``terms`` per input as (kind, params); ``rules`` as (input, term
    index from 1, negative for NOT, weight, constant)."""
    from fusionstereo.fuzzy.system import FuzzySystem, Rule, Term, Variable
    inputs = [Variable(n, (0.0, 1.0), [Term(f"T{k}", kind, list(p)) for k, (kind, p) in enumerate(ts)])
              for n, ts in zip(("s1", "s2"), terms)]
    out = Variable("y", (0.0, 1.0), [Term(f"C{r}", "constant", [c]) for r, (_, _, _, c) in enumerate(rules)])
    made = []
    for r, (i, t, w, _) in enumerate(rules):
        antecedent = [0, 0]
        antecedent[i] = t
        made.append(Rule(antecedent, [r + 1], w))
    return FuzzySystem("one-score", inputs, [out], made, kind="sugeno", defuzz=defuzz)


_pl_term = st.one_of(
    _corners.map(lambda c: ("trimf", c)),
    st.tuples(st.floats(-0.2, 1.0), _width, _width, _width).map(
        lambda t: ("trapmf", (t[0], t[0] + t[1], t[0] + t[1] + t[2], t[0] + t[1] + t[2] + t[3]))))


@settings(max_examples=30, deadline=None)
@given(terms=st.tuples(st.lists(_pl_term, min_size=1, max_size=4), st.lists(_pl_term, min_size=1, max_size=4)),
       picks=st.lists(st.tuples(st.integers(0, 1), st.integers(0, 3), st.booleans(),
                                st.floats(0.1, 1.0), st.floats(0.0, 1.0)), min_size=1, max_size=8),
       defuzz=st.sampled_from(["wtaver", "wtsum"]), seed=st.integers(0, 2**16))
def test_rules_on_one_score_each_rate_a_volume_exactly(terms, picks, defuzz, seed):
    """Zero-order Sugeno rules that read one score each through piecewise-linear terms: the
    output is a ratio of sums of piecewise-linear functions of one input each, rated per
    voxel from their knots; it equals the exact path (NOT, weights, scores outside the range,
    regions where no rule fires and the no-fire value, NaN) to float32 rounding."""
    rules = [(i, (t % len(terms[i]) + 1) * (-1 if negated else 1), w, c) for i, t, negated, w, c in picks]
    system = _one_score_rules(terms, rules, defuzz)
    assert volume.separable_inputs(system, (False, False)) is not None
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-0.2, 1.2, (2, 3, 4000)).astype(np.float32)
    a[0, 5], b[2, 8] = np.nan, np.nan
    fused = system.rate(a, b)
    exact = system.evaluate_exact(a, b)
    assert np.array_equal(np.isnan(fused), np.isnan(exact))
    # where the total firing is within 1e-5 of its largest of 0, the ratio is 0 / 0 in the
    # limit, and the no-fire value is given (as at 0 exactly)
    total = system.firing(system.prepare((a, b))[0]).sum(axis=0).reshape(a.shape)
    ok = ~np.isnan(exact) & ((total > 3e-5 * total.max()) | (total == 0))
    assert np.max(np.abs(fused[ok] - exact[ok])) <= 2e-5 * max(1.0, np.max(np.abs(exact[ok])))


def test_the_one_score_path_takes_only_what_it_rates_exactly():
    ramp = [("trimf", (-1.0, 0.0, 1.0)), ("trimf", (0.0, 1.0, 2.0))]
    system = _one_score_rules((ramp, ramp), [(0, 1, 1.0, 0.0), (0, 2, 1.0, 1.0), (1, 2, 1.0, 0.5)])
    assert volume.separable_inputs(system, (False, False)) is not None
    # a term whose corners meet jumps: not continuous, found by the check when built
    jump = _one_score_rules(([("trapmf", (0.2, 0.2, 0.6, 0.8))], ramp), [(0, 1, 1.0, 1.0), (1, 1, 1.0, 0.0)])
    assert volume.separable_inputs(jump, (False, False)) is None
    assert not np.isnan(jump.rate(*np.random.default_rng(0).random((2, 2, 50)).astype(np.float32),
                                  tolerance=2e-2)).any()
    # a rule that reads both scores, or a Mamdani system: other paths
    assert volume.separable_inputs(fuzzy.load("radiometric-36"), (False, False)) is None
    assert volume.separable_inputs(fuzzy.load("fusion-confidence"), (False, False, True)) is None


def test_the_shipped_rating_rule_base_is_the_mean_of_two_ratings(registry, pair):
    """fusion-rated: each cost's rating is the line through its four consequents at the
    terms' peaks (0, 1/16, 15/16, 1), and the fused score their mean; a rule weight off 1
    leaves the terms' sums uneven and takes the general kernel, still the exact path."""
    support = Support("pixels", radius=1, bounded=True)
    scores = _scores(registry, pair, support)
    c, z = scores["census"].values, scores["zncc"].values
    fuser = registry.create("fuser", "fuzzy", {"rulebase": "fusion-rated", "inputs": ["census", "zncc"]})
    fused = fuser.fuse(scores, FuseContext(pair.left, pair.right, support))["score"]
    system = fuzzy.load("fusion-rated")
    peaks = [0.0, 0.0625, 0.9375, 1.0]
    values = [t.params[0] for t in system.outputs[0].terms]

    def rating(x):
        return np.interp(x, peaks, values)
    ok = ~np.isnan(fused)
    assert np.array_equal(~ok, np.isnan(c) | np.isnan(z))
    assert np.allclose(fused[ok], 0.5 * (rating(c[ok]) + rating(z[ok])), atol=1e-5)
    uneven = fuzzy.adjusted(system, rule_weights={"2": 0.5})
    exact = uneven.evaluate_exact(c[:, ok[0]], z[:, ok[0]])
    assert np.allclose(uneven.rate(c[:, ok[0]], z[:, ok[0]]), exact, atol=1e-5, equal_nan=True)


def test_the_default_in_strips_reads_the_whole_pair_s_noise_and_blur(registry, monkeypatch):
    """fusion-learned weighs the costs by the pair's noise, blur and blocking: in strips they
    are measured on the whole views, not on each strip's, so the strips give the whole map
    (one view blurred to read 0.31 blur and noise, between the corners, where each strip's
    own measures would give another map). The costs' distinct:COST, which the noisy corner
    also reads, is held out here (in strips it is the first strip's: the next test)."""
    import cv2
    from fusionstereo_plugins.fuser import distinct
    monkeypatch.setattr(distinct, "needed", lambda *args: False)
    pair = synthetic_pair(120, 90, 12, seed=5)
    pair = dataclasses.replace(pair, right=cv2.GaussianBlur(pair.right, (0, 0), 0.7))
    cfg = registry.get("matcher", "fusion").default_pipeline()
    whole = Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    tiled = Pipeline(cfg, cache=StageCache(enabled=False), rows=17).run(pair)
    assert tiled.extras["strip_rows"] == 17
    assert np.array_equal(whole.values, tiled.values, equal_nan=True)


def test_strips_measure_each_cost_s_distinctness_once_on_the_first_strip(registry, monkeypatch):
    """distinct:COST needs a cost's scores, which strips hold one strip at a time: it is
    measured once a pair, on the first strip's scores, for each cost."""
    import cv2
    from fusionstereo_plugins.fuser import distinct
    measured = []
    real = distinct.distinctness
    monkeypatch.setattr(distinct, "distinctness",
                        lambda v, ds=None: measured.append(v.shape) or real(v, ds))
    pair = synthetic_pair(120, 90, 12, seed=5)
    pair = dataclasses.replace(pair, right=cv2.GaussianBlur(pair.right, (0, 0), 0.7))
    cfg = registry.get("matcher", "fusion").default_pipeline()
    assert Pipeline(cfg, cache=StageCache(enabled=False), rows=17).run(pair).extras["strip_rows"] == 17
    assert len(measured) == 3 and all(s[1] == 17 for s in measured), measured
    measured.clear()
    Pipeline(cfg, cache=StageCache(enabled=False)).run(pair)
    assert len(measured) == 3 and all(s[1] == 90 for s in measured), measured


def test_strips_measure_the_pair_s_view_confidences_once(registry, monkeypatch):
    from fusionstereo_plugins.fuser import confidence
    measured, ratios = [], []
    real, real_ratios = confidence.view_confidence, confidence.detail_ratios
    monkeypatch.setattr(confidence, "view_confidence",
                        lambda kind, *views, **kw: measured.append(kind) or real(kind, *views, **kw))
    monkeypatch.setattr(confidence, "detail_ratios",
                        lambda view: ratios.append(view.shape) or real_ratios(view))
    pair = synthetic_pair(120, 90, 12, seed=5)
    cfg = registry.get("matcher", "fusion").default_pipeline()
    assert Pipeline(cfg, cache=StageCache(enabled=False), rows=17).run(pair).extras["strip_rows"] == 17
    # once each, not once a strip; blur and streak from one reading of each whole view
    assert sorted(measured) == ["blocking", "blur", "noise", "streak"]
    assert ratios == [(90, 120)] * 2
