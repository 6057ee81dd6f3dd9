"""Adaptive and sequential experiments: Montgomery's steepest-ascent example, the blocked
CCD, optuna's samplers replayed, an adaptive study killed and resumed, the time limit, and
the confirmation of every optimum."""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fusionstereo.cli import main
from fusionstereo.plugin.registry import get_registry
from fusionstereo.stats import sequential as S
from fusionstereo.stats.factors import make_factor
from fusionstereo.stats.rsm import fit_rsm
from fusionstereo.study import run_study

from fixtures import SEGMENTS_MIX, merged, run_and_kill, stored_runs, write_study

DATA = Path(__file__).resolve().parent / "data"
TIME_TEMP = [make_factor("time", {"low": 30, "high": 40}), make_factor("temp", {"low": 150, "high": 160})]
PATH_YIELD = [41.0, 42.9, 47.1, 49.7, 53.8, 59.9, 65.0, 70.4, 77.6, 80.3, 76.2, 75.1]


# -- Montgomery, Design and Analysis of Experiments, Example 11.1 --------------------------------
def test_montgomery_first_order_model_curvature_and_path():
    data = pd.read_csv(DATA / "montgomery_steepest.csv")
    fo = S.first_order(data, TIME_TEMP, "yield")
    assert fo["intercept"] == pytest.approx(40.44, abs=0.005)
    assert fo["coefficients"] == pytest.approx({"time": 0.775, "temp": 0.325}, abs=1e-9)
    curv = S.curvature_test(data, TIME_TEMP, "yield")
    assert curv["ss_curvature"] == pytest.approx(0.0027, abs=5e-5)
    assert curv["ms_pure_error"] == pytest.approx(0.0430, abs=1e-9)
    assert curv["P"] > 0.5                                   # no curvature: a path is worth taking
    coded, natural = S.path_step(fo["coefficients"], TIME_TEMP, "maximize")
    assert natural["time"] == pytest.approx(5.0) and coded["temp"] == pytest.approx(0.42, abs=0.005)
    assert natural["temp"] == pytest.approx(2.1, abs=0.01)   # "about 2 degrees"
    coded, natural = S.path_step(fo["coefficients"], TIME_TEMP, "maximize",
                                 resolution={"time": 1, "temp": 1})
    assert natural == {"time": 5.0, "temp": 2.0}
    pts = S.path_points({"time": 35, "temp": 155}, natural, 12)
    assert pts[9] == {"time": 85, "temp": 175}               # Montgomery's tenth step
    # his yields along the path: the rule stops at step 12, two steps after the best, step 10
    assert S.path_stop([curv["centre_mean"]] + PATH_YIELD, "maximize", curv["sd_pure_error"]) == (True, 10)
    assert S.path_stop([curv["centre_mean"]] + PATH_YIELD[:11], "maximize") == (False, 10)
    # descent walks the other way
    _, down = S.path_step(fo["coefficients"], TIME_TEMP, "minimize")
    assert down["time"] == pytest.approx(-5.0)


def test_montgomery_worksheet_through_analyze(capsys, tmp_path):
    code = main(["analyze", str(DATA / "montgomery_steepest.csv"), "--analysis", "steepest-ascent",
                 "--factors", "time,temp", "--response", "yield", "--ranges", "time=30:40,temp=150:160",
                 "--set", 'goal="maximize"', "--set", "resolution={time=1, temp=1}",
                 "--set", f"observed={PATH_YIELD}", "--json", "--out", str(tmp_path / "sa")])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    s = out["summary"]
    assert s["coefficients"]["time"] == pytest.approx(0.775)
    assert s["curvature"]["ss_curvature"] == pytest.approx(0.0027, abs=5e-5)
    assert s["stop"]["best_step"] == 10 and s["stop"]["best"] == {"time": 85, "temp": 175}
    path = pd.read_csv(tmp_path / "sa" / "tables" / "path.csv")
    assert list(path["temp"][:3]) == [157, 159, 161]


def test_blocked_quadratic_matches_one_block_and_absorbs_a_block_shift():
    data = pd.read_csv(DATA / "montgomery_ccd.csv")
    fs = [make_factor("time", {"low": 80, "high": 90}), make_factor("temp", {"low": 170, "high": 180})]
    x = np.column_stack([f.to_coded(data[f.name].to_numpy(float)) for f in fs])
    y = data["yield"].to_numpy(float)
    one = S.BlockedQuadratic(x, y, [1] * len(y), ["time", "temp"])
    ref = fit_rsm(data, fs, "yield", "quadratic").coded["coef"].to_numpy()
    np.testing.assert_allclose(one.table["coef"].to_numpy(), ref, atol=1e-9)
    # Montgomery's fitted surface: 79.94 + 0.995 x1 + 0.515 x2 - 1.376 x1^2 - 1.001 x2^2 + 0.25 x1 x2
    np.testing.assert_allclose(ref, [79.94, 0.995, 0.515, -1.376, -1.001, 0.25], atol=0.005)
    blocks = [1] * 9 + [2] * 4                     # factorial + centres, then the axial runs
    base = S.BlockedQuadratic(x, y, blocks, ["time", "temp"])
    shifted = S.BlockedQuadratic(x, y + 3.0 * (np.array(blocks) == 2), blocks, ["time", "temp"])
    a, b = base.table["coef"].to_numpy(), shifted.table["coef"].to_numpy()
    np.testing.assert_allclose(a[1:-1], b[1:-1], atol=1e-9)     # the surface does not move
    assert b[-1] - a[-1] == pytest.approx(-1.5)                # the block term takes the shift
    assert base.stationary()["kind"] == "maximum"


# -- optuna's samplers: a replay of the same tells asks for the same trials -----------------------
@pytest.mark.parametrize("sampler", ["tpe", "cmaes", "nsga2", "random"])
def test_optuna_search_replays_and_finds_the_minimum(sampler):
    reg = get_registry()
    design = reg.create("design", "optuna", {"sampler": sampler, "batch": 3, "startup": 4,
                                              "population": 6}, "design")
    fs = [make_factor("w", {"low": 0.01, "high": 1.0, "scale": "log"}),
          make_factor("n", {"low": 1, "high": 9})]
    fs[1].integer = True
    goals = {"error": {"goal": "minimize"}}
    if sampler == "nsga2":
        goals["size"] = {"goal": "maximize"}

    def play(seed):
        s = design.search(fs, goals, seed=seed)
        asked = []
        for _ in range(6):
            batch = s.ask()
            asked += [p.settings for p in batch]
            s.tell(batch, [{"error": (np.log10(p.settings["w"]) + 1) ** 2 + (p.settings["n"] - 4) ** 2,
                            "size": p.settings["n"] * p.settings["w"]} for p in batch])
        return s, asked

    s, a = play(5)
    assert play(5)[1] == a and play(6)[1] != a
    assert all(isinstance(p["n"], int) and 1 <= p["n"] <= 9 and 0.01 <= p["w"] <= 1 for p in a)
    res = s.result()
    best = min((np.log10(p["w"]) + 1) ** 2 + (p["n"] - 4) ** 2 for p in a)
    if sampler != "nsga2":
        assert res.optimum.predicted["error"] == pytest.approx(best)
    else:
        assert "pareto_front" in res.tables and len(res.tables["pareto_front"]) >= 1
    assert "importances" in res.tables and res.optimum.interval == {}


def test_optuna_refuses_what_its_sampler_cannot_do():
    reg = get_registry()
    fs = [make_factor("w", {"low": 0.0, "high": 1.0}), make_factor("c", {"levels": ["a", "b"]})]
    with pytest.raises(Exception, match="cmaes sampler needs numeric"):
        reg.create("design", "optuna", {"sampler": "cmaes"}, "d").search(fs, {"e": {"goal": "minimize"}})
    with pytest.raises(Exception, match="two or more responses"):
        reg.create("design", "optuna", {"sampler": "nsga2"}, "d").search(fs, {"e": {"goal": "minimize"}})


# -- adaptive studies -------------------------------------------------------------------------
# the small study's data and pipeline, one pair under one condition
HEAD = merged(SEGMENTS_MIX, dict(
    study={"name": "adaptive", "seed": 2},
    data={"dataset": {"width": 120, "height": 90, "max_disparity": 8, "seeds": [0]},
          "conditions": ["11-20"]},
    pipeline={"selector": {"plugin": "argmax"}}))
ERROR = {"error": {"metric": "bad-pixel", "threshold": 1.0, "goal": "minimize"}}
TUNED = {"name": "tuned", "design": {"plugin": "optuna", "sampler": "tpe", "batch": 2, "startup": 4},
         "factors": {"weight": {"path": "pipeline.fuser.weight", "low": 0.05, "high": 1.0, "scale": "log"},
                     "segments": {"path": "pipeline.segmenter.n_segments", "low": 40, "high": 120}},
         "responses": ERROR}


def adaptive_study(folder, name="study.toml", width=120, height=90, limit=None):
    budget = {"trials": 8, **({"time_limit": limit} if limit else {})}
    return write_study(folder, HEAD, {"data": {"dataset": {"width": width, "height": height}}},
                       filename=name, experiment=[dict(TUNED, budget=budget)])


def runs_of(out):
    df = pd.read_csv(out / "tables" / "runs.csv")
    return df[df["phase"] == "design"].drop(columns=["status", "error", "seconds"]).reset_index(drop=True)


def test_killed_adaptive_study_resumes_to_the_unbroken_one(tmp_path):
    clean = run_study(adaptive_study(tmp_path, "clean.toml", 240, 180), tmp_path / "clean", quiet=True)
    assert clean.failed == 0
    path = adaptive_study(tmp_path, width=240, height=180)
    out = tmp_path / "killed"
    partial = run_and_kill(path, out, after=3, timeout=180)   # inside the second batch or later
    assert 3 <= partial < 8
    s = run_study(path, out, quiet=True, executor="serial")
    assert s.computed == 8 - partial + (s.runs - 8)       # only the trials the kill left
    pd.testing.assert_frame_equal(runs_of(out), runs_of(tmp_path / "clean"))


def test_time_limit_ends_between_batches_and_a_rerun_goes_on(tmp_path):
    path = adaptive_study(tmp_path, limit=0.001)
    out = tmp_path / "out"
    counts = []
    for _ in range(4):
        run_study(path, out, quiet=True, report=False)
        counts.append(stored_runs(out))
    # one batch of two trials per invocation (plus the confirmation of the best so far,
    # a trial already run), until the budget of 8 is spent
    assert counts == [2, 4, 6, 8]
    clean = tmp_path / "clean"
    run_study(adaptive_study(tmp_path, "clean.toml"), clean, quiet=True)
    run_study(path, out, quiet=True)
    pd.testing.assert_frame_equal(runs_of(out), runs_of(clean))


SEQUENTIAL = [
    {"name": "sequential", "responses": ERROR, "budget": {"trials": 40},
     "design": {"plugin": "steepest", "center": 2, "max_steps": 4, "path_batch": 2},
     "factors": {"weight": {"path": "pipeline.fuser.weight", "low": 0.1, "high": 0.3},
                 "segments": {"path": "pipeline.segmenter.n_segments", "low": 40, "high": 60}},
     "analyses": [{"plugin": "rsm", "stage": "augmented", "scope": "pooled"}]},
    {"name": "taguchi", "responses": ERROR, "design": {"plugin": "taguchi", "array": "L9"},
     "factors": {"weight": {"path": "pipeline.fuser.weight", "levels": [0.2, 0.5, 0.8]},
                 "segments": {"path": "pipeline.segmenter.n_segments", "levels": [40, 60, 80]}},
     "analyses": ["taguchi-sn"]},
    {"name": "unconfirmed", "responses": ERROR, "confirm": False,
     "design": {"plugin": "ccd", "alpha": "face", "center": 1},
     "factors": {"weight": {"path": "pipeline.fuser.weight", "low": 0.2, "high": 0.8},
                 "segments": {"path": "pipeline.segmenter.n_segments", "low": 40, "high": 80}},
     "analyses": ["rsm"]},
]


def test_steepest_design_and_the_confirmation_of_every_optimum(tmp_path):
    out = tmp_path / "out"
    s = run_study(write_study(tmp_path, HEAD, experiment=SEQUENTIAL), out, quiet=True)
    assert s.failed == 0
    runs = pd.read_csv(out / "tables" / "runs.csv")
    seq = runs[(runs["experiment"] == "sequential") & (runs["phase"] == "design")]
    first = seq[seq["stage"] == "first-order"]
    assert len(first) == 4 + 2 and set(first["block"]) == {1}
    aug = seq[seq["stage"] == "augmented"]
    # a CCD around the best point in two blocks, or the first factorial augmented in place
    assert set(aug["block"]) in ({2, 3}, {2})
    assert (aug["kind"] == "axial").sum() == 4
    result = json.loads((out / "results.json").read_text())
    rows = result["summary_tables"]["summary_confirmation"]
    by = {(r["experiment"], r["analysis"]) for r in rows}
    assert ("sequential", "steepest") in by and ("sequential", "rsm") in by
    assert ("taguchi", "taguchi-sn") in by and not any(r["experiment"] == "unconfirmed" for r in rows)
    for r in rows:
        inside = r["pi_low"] is not None and r["pi_low"] <= r["observed"] <= r["pi_high"]
        assert r["confirmed"] in (True, False, None)
        if r["confirmed"] is True:
            assert inside
        if r["pi_low"] is not None and not inside:
            assert r["confirmed"] is False and "NOT CONFIRMED" in r["status"]
    tag = [r for r in rows if r["analysis"] == "taguchi-sn"]
    assert all(r["pi_low"] is not None for r in tag)     # L9 with 2 factors: 4 residual df
    assert "NOT CONFIRMED" in (out / "report.html").read_text() or all(r["confirmed"] is not False for r in rows)
    conf = runs[runs["phase"] == "confirmation"]
    assert set(conf["experiment"]) == {"sequential", "taguchi"}


def test_optuna_tries_the_enqueued_settings_first_and_checks_them():
    reg = get_registry()
    fs = [make_factor("w", {"low": 0.1, "high": 1.0}), make_factor("c", {"levels": ["a", "b"]})]
    d = reg.create("design", "optuna", {"enqueue": [{"w": 0.5, "c": "b"}]}, "design")
    assert d.search(fs, {"e": {"goal": "minimize"}}).ask()[0].settings == {"w": 0.5, "c": "b"}
    bad = reg.create("design", "optuna", {"enqueue": [{"w": 2.0, "c": "b"}]}, "design")
    with pytest.raises(Exception, match=r"enqueue\[0\].w = 2.0 is outside"):
        bad.search(fs, {"e": {"goal": "minimize"}})
    # an integer factor (the study marks one that binds an int parameter) takes integers only,
    # and true is no number
    r = dataclasses.replace(make_factor("r", {"low": 1, "high": 3}), integer=True)
    for point, message in [({"r": 1.5}, "expected an integer"), ({"r": True}, "is outside")]:
        d = reg.create("design", "optuna", {"enqueue": [point]}, "design")
        with pytest.raises(Exception, match=message):
            d.search([r], {"e": {"goal": "minimize"}})
    d = reg.create("design", "optuna", {"enqueue": [{"r": 2.0}]}, "design")
    assert d.search([r], {"e": {"goal": "minimize"}}).ask()[0].settings == {"r": 2.0}


def test_default_tuning_study_tunes_the_shipped_default(registry, shared_scenes, shift_pair):
    """studies/default-optuna-tuning.toml takes the default pipeline as it is, and its
    trial 1 sets every factor to the value the shipped default runs with: the same map."""
    from fusionstereo import fuzzy
    from fusionstereo.fuzzy.adjust import LETTERS
    from fusionstereo.matching.api import default_pipeline, make_matcher
    from fusionstereo.matching.pipeline import SUPPORT_PARAMS
    from fusionstereo.study.schema import read_study
    study = read_study(Path(__file__).resolve().parents[1] / "studies" / "default-optuna-tuning.toml",
                       registry)
    default = default_pipeline(registry)
    assert study.method["params"] == default
    (exp,) = study.experiments
    trial1 = exp.design.enqueue[0]
    described = registry.get("matcher", "fusion").describe(default, registry)
    params = default
    for name, b in exp.bindings.items():
        stage = b.keys[0]
        if stage == "support":
            shipped = default["support"].get(b.keys[1], SUPPORT_PARAMS[b.keys[1]].default)
        elif b.keys[1] == "mf":      # a number of the default fuser's rule base
            variable, term, letter = b.keys[2:]
            system = fuzzy.load(described[stage]["rulebase"], registry=registry)
            t = next(t for v in system.inputs + system.outputs if v.name == variable
                     for t in v.terms if t.name == term)
            shipped = t.params[LETTERS[t.kind].index(letter)]
        else:
            shipped = described[stage][b.keys[1]]
        assert trial1[name] == pytest.approx(shipped, abs=1e-12), name
        params = b.apply(params, trial1[name])
    assert params != default          # every factor set explicitly, ...
    got = make_matcher(overrides=params, registry=registry).match(shift_pair)
    want = make_matcher(registry=registry).match(shift_pair)
    np.testing.assert_array_equal(got.values, want.values)     # ... and the default's map


def test_optimisation_history_counts_trials_in_whole_numbers(tmp_path, monkeypatch):
    from fusionstereo.stats import plots
    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, path, crop=False: figures.append(fig) or path)
    history = pd.DataFrame({"trial": np.arange(1, 17), "error": np.linspace(18.0, 16.0, 16)})
    plots.optimisation_history(history, ["error"], ["minimize"], tmp_path / "h.png")
    ticks = figures[0].axes[0].get_xticks()
    assert len(ticks) >= 3 and np.array_equal(ticks, np.round(ticks))


def test_a_wrong_enqueued_setting_is_refused_before_anything_is_written(tmp_path, capsys):
    design = dict(TUNED["design"], enqueue=[{"weight": 0.5, "segments": 60.5}])
    path = write_study(tmp_path, HEAD, experiment=[dict(TUNED, design=design, budget={"trials": 2})])
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"fusionstereo: error: {path}: experiment 'tuned'.design: ")
    assert "enqueue[0].segments = 60.5" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
