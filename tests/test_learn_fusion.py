"""The recipe of fusion-learned (studies/learn-fusion.py): the rules it writes rate a cost,
take it as it is, or mix the two, and its choice is item 5's bound."""
import importlib.util
from pathlib import Path

import numpy as np

from fusionstereo import fuzzy
from fusionstereo_plugins.fuser import following

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("learn_fusion", ROOT / "studies" / "learn-fusion.py")
recipe = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(recipe)
BASE = ROOT / "plugins" / "rulebase" / "fusion-learned.toml"
CORNER = {"noise": 0.0, "blur": 0.0, "blocking": 0.0}        # the clean corner


def _census(tmp_path, share):
    """census's fused score over [0, 1] in the clean corner, census alone at ``share`` as
    it is, and fusion-rated's rating of it."""
    path = tmp_path / f"share-{share}.toml"
    recipe.write({c: (np.array([1.0, 0.0, 0.0]), share, 0.0, 0.0) for c in recipe.CORNERS}, path, BASE)
    system, _ = following.following(fuzzy.read(path), ["census"], "test")
    x = np.linspace(0, 1, 201)
    args = [x if v.name == "census" else np.full_like(x, CORNER.get(v.name, 1.0)) for v in system.inputs]
    rated = fuzzy.load("fusion-rated").evaluate_exact(x, x)
    return x, system.evaluate_exact(*args), rated


def test_a_cost_as_it_is_is_its_score_and_half_is_the_mean_with_its_rating(tmp_path):
    x, same, rated = _census(tmp_path, 1.0)
    np.testing.assert_allclose(same, x, atol=1e-9)
    _, fused, _ = _census(tmp_path, 0.0)
    np.testing.assert_allclose(fused, rated, atol=1e-9)
    _, half, _ = _census(tmp_path, 0.5)
    np.testing.assert_allclose(half, 0.5 * (x + rated), atol=1e-9)


def test_the_choice_counts_cells_over_the_bound_then_the_worst_then_the_mean():
    """Per cell the regret is bad1 over the best single cost as it is; the point with the
    fewest cells more than 0.5 over wins, then the lowest worst regret, then the lowest mean."""
    points = recipe.mixture()
    singles = [k for k, (w, share, *_) in enumerate(points) if share == 1 and np.count_nonzero(w) == 1]
    bad = np.full((len(points), 3), 50.0)
    bad[singles[0]] = [10.0, 10.0, 10.0]           # census as it is: the best single cost
    bad[0] = [8.0, 8.0, 11.0]                      # census rated: lower mean, +1 in a cell
    bad[5] = [9.5, 9.5, 10.4]                      # within the bound, worst +0.4
    bad[6] = [9.9, 9.9, 10.0]                      # worst 0 (as census as it is), mean 9.93
    assert recipe.choose(bad, points) == 6         # the worst before the mean
    bad[5] = [9.5, 9.5, 10.0]                      # worst 0 too, lower mean
    assert recipe.choose(bad, points) == 5
    bad[5, 2] = bad[6, 2] = 12.0                   # one cell over: census as it is, none
    assert recipe.choose(bad, points) == singles[0]
    # each single cost best in one cell, 2 points worse in the others: one cell over by 4
    # beats three cells over by 0.6 and the singles' two cells over by 2
    bad[singles] = 12.0 - 2.0 * np.eye(3)
    bad[6] = 50.0
    bad[0] = [10.6, 10.6, 10.6]
    bad[5] = [10.0, 10.0, 14.0]
    assert recipe.choose(bad, points) == 5


def test_a_lean_moves_the_weight_to_the_most_distinct_cost(tmp_path):
    """census and gradient-sad at equal weights, rated, in the noisy corner: without a lean
    the fused score is the mean of their ratings whatever their distinct:COST; with a lean
    of 1 a cost whose distinct:COST is Low (0.8) drops out, and one of 0.5 halves it."""
    x = np.linspace(0, 1, 101)
    rating = fuzzy.load("fusion-rated").evaluate_exact(x, x)
    at = {"noise": 0.9, "blur": 0.0, "blocking": 0.0, "streak": 0.0, "distinct:census": 0.8,
          "distinct:gradient-sad": 1.0, "distinct:zncc": 0.0,
          **{f"agree:{c}": 0.3 for c in ("census", "zncc", "gradient-sad")}}
    for lean, want in ((0.0, 0.5 * rating), (1.0, 0.0 * rating), (0.5, rating / 3)):
        path = tmp_path / f"lean-{lean}.toml"
        recipe.write({c: (np.array([1.0, 0.0, 1.0]), 0.0, lean, 0.0) for c in recipe.CORNERS}, path, BASE)
        system, _ = following.following(fuzzy.read(path), ["census", "gradient-sad"], "test")
        args = [x if v.name == "census" else np.zeros_like(x) if v.name == "gradient-sad"
                else np.full_like(x, at[v.name]) for v in system.inputs]
        np.testing.assert_allclose(system.evaluate_exact(*args), want, atol=1e-9)


def test_a_pixel_lean_moves_the_weight_to_the_cost_that_agrees_there(tmp_path):
    """The same two costs, both as distinct as the other: with a pixel lean of 1 census drops
    out where its agree:COST is Low (0.5) and gradient-sad's High (1), and a pixel lean of
    0.5 halves it; where both agree alike (1) the lean changes nothing."""
    x = np.linspace(0, 1, 101)
    rating = fuzzy.load("fusion-rated").evaluate_exact(x, x)
    at = {"noise": 0.9, "blur": 0.0, "blocking": 0.0, "streak": 0.0, "distinct:census": 1.0,
          "distinct:gradient-sad": 1.0, "agree:gradient-sad": 1.0}
    for pixel, agree, want in ((1.0, 0.5, 0.0 * rating), (0.5, 0.5, rating / 3),
                               (1.0, 1.0, 0.5 * rating)):
        path = tmp_path / f"pixel-{pixel}.toml"
        recipe.write({c: recipe.CLEAN if c == "clean" else (np.array([1.0, 0.0, 1.0]), 0.0, 1.0, pixel)
                      for c in recipe.CORNERS}, path, BASE)
        system, _ = following.following(fuzzy.read(path), ["census", "gradient-sad"], "test")
        args = [x if v.name == "census" else np.zeros_like(x) if v.name == "gradient-sad"
                else np.full_like(x, {**at, "agree:census": agree}[v.name]) for v in system.inputs]
        np.testing.assert_allclose(system.evaluate_exact(*args), want, atol=1e-9)
    # its rules on agree:COST are in the degraded corners only: on a pair that reads clean
    # none can fire, so the fuser does not measure it
    from fusionstereo_plugins.fuser import distinct
    names = [v.name for v in system.inputs]
    late = [i for i, n in enumerate(names) if n.startswith("agree:")]
    assert len(late) == 2
    clean = {names.index(n): np.zeros((1, 2, 3), np.float32) for n in ("noise", "blur", "blocking")}
    assert not any(distinct.needed(system, i, clean) for i in late)
    noisy = {**clean, names.index("noise"): np.full((1, 2, 3), 0.9, np.float32)}
    assert all(distinct.needed(system, i, noisy) for i in late)


def test_a_cached_cell_follows_its_views_equalised_views_stages_and_code():
    """The recipe's cache key changes with the pair's views, the views the equalisers give,
    a stage's parameter and the sources, and only with them (the equalisers' and fuser's
    own tables are not part of it)."""
    from fusionstereo.matching.types import StereoPair
    rng = np.random.default_rng(0)
    left, right = rng.random((2, 8, 12, 3), dtype=np.float32)
    pair = StereoPair(left, right, (0, 3), name="p")
    config = recipe.pipeline("a.toml")
    key = recipe.cell_key(pair, pair, config, "code")
    assert key == recipe.cell_key(pair, pair, dict(config, fuser={"plugin": "x"},
                                                   equaliser=None), "code")
    other = StereoPair(left, right * 0.5, (0, 3), name="p")
    assert key != recipe.cell_key(other, other, config, "code")
    assert key != recipe.cell_key(pair, other, config, "code")
    assert key != recipe.cell_key(pair, pair, dict(config, selector={"plugin": "argmax"}), "code")
    assert key != recipe.cell_key(pair, pair, config, "changed code")
    assert recipe.source_digest() == recipe.source_digest()
