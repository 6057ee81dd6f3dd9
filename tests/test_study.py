"""The study runner on a small synthetic study: results, resume, determinism, executors,
failures, malformed files, the report."""
import json
import os
import sqlite3
import sys
from pathlib import Path

import pandas as pd
import pytest

from fusionstereo.cli import main
from fusionstereo.study import read_study, run_study
from fusionstereo.study.expand import all_design_runs

from fixtures import DROP, SEGMENTS_MIX, merged, run_and_kill, study_toml, write_study

ROOT = Path(__file__).resolve().parents[1]

# a face-centred CCD over the mix's weight and the grid's segment count, two pairs, two conditions
SMALL = merged(SEGMENTS_MIX, dict(
    study={"name": "small", "seed": 3},
    data={"dataset": {"width": 120, "height": 90, "max_disparity": 8, "seeds": [0, 1]},
          "conditions": ["11-11", "11-20"]},
    pipeline={"selector": {"plugin": "argmax"}},
    experiment={
        "name": "surface",
        "design": {"plugin": "ccd", "alpha": "face", "center": 3},
        "factors": {"radius": DROP,
                    "weight": {"path": "pipeline.fuser.weight", "low": 0.2, "high": 1.0},
                    "segments": {"path": "pipeline.segmenter.n_segments", "low": 40, "high": 120}},
        "analyses": ["rsm", {"plugin": "desirability"},
                     {"plugin": "validation",
                      "at": ["optimum", {"weight": 0.6, "segments": 80, "label": "middle"}]}],
    },
))
SMALL_TEXT = study_toml(SMALL)
ONE_PAIR = {"data": {"dataset": {"seeds": [0]}, "conditions": ["11-11"]}}
# a full factorial over the weight's two ends and the main effects, with a stand-in for segments
TWO_LEVELS = {"experiment": {"design": {"plugin": "full-factorial"},
                             "factors": {"weight": {"low": DROP, "high": DROP, "levels": [0.2, 1.0]}},
                             "analyses": ["main-effects"]}}


def write(folder, *layers, name="study.toml", **overrides):
    return write_study(folder, SMALL, *layers, filename=name, **overrides)


def write_text(folder, text, name="study.toml"):
    p = Path(folder) / name
    p.write_text(text)
    return p


def tables(out):
    """Every CSV table of a study folder (run ids and results, not timings)."""
    got = {}
    for p in sorted((Path(out) / "tables").glob("*.csv")):
        if p.name == "timings.csv":
            continue
        df = pd.read_csv(p)
        got[p.name] = df.drop(columns=[c for c in df.columns if c in ("seconds",)])
    return got


def assert_same_tables(a, b):
    ta, tb = tables(a), tables(b)
    assert ta.keys() == tb.keys()
    for name in ta:
        pd.testing.assert_frame_equal(ta[name], tb[name], check_exact=False, rtol=1e-9, obj=name)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("small")
    path = write(tmp)
    summary = run_study(path, tmp / "out", quiet=True)
    return path, tmp / "out", summary


def test_a_study_runs_analyses_and_reports(finished):
    path, out, s = finished
    # face-centred CCD, 2 factors, 3 centre points: 11 rows, the 3 centre rows one run;
    # 2 conditions x 2 pairs; validation at the optimum and at the centre (a design run)
    assert s.failed == 0
    # new settings: the desirability optimum (validated and confirmed, 2 conditions x 2 pairs)
    # and each condition's rsm optimum (confirmed, 2 pairs), unless one is a design point
    new_at_optima = s.runs - 9 * 4
    assert 0 <= new_at_optima <= 4 + 2 * 2 and new_at_optima % 2 == 0
    # centre rows, validation settings and the confirmation of the validated optimum shared
    assert s.reused == (11 + 2) * 4 + 4 + 2 * 2 - s.runs
    opt = s.optimum["surface (all)"]["settings"]
    assert 0.2 <= opt["weight"] <= 1.0 and 40 <= opt["segments"] <= 120
    html = (out / "report.html").read_text()
    for section in ("Views and disparity maps", "rsm", "Analysis of variance", "desirability", "validation",
                    "Failures", "Timings"):
        assert section in html
    assert html.count("data:image/png;base64,") >= 8      # figures embedded, not linked
    res = json.loads((out / "results.json").read_text())
    names = {(a["analysis"], a["key"]) for a in res["experiments"]["surface"]["analyses"]}
    assert ("desirability", "all") in names and ("rsm", "11-20") in names
    # the pipeline that ran: every stage, its parameters' defaults filled in
    ran = res["study"]["pipeline"]
    assert ran["segmenter"] == {"plugin": "grid", "n_segments": 60} and ran["refiners"] == []
    assert ran["fuser"]["plugin"] == "mix" and ran["support"]["min_overlap"] == 0.5
    assert "pipeline (every stage" in html
    val = pd.read_csv(out / "tables" / "surface__11-11__validation__error__validation.csv")
    assert list(val["setting"]) == ["optimum", "middle"]
    assert (val["segments"] == val["segments"].round()).all()   # an int parameter runs as one
    # every stored run is the design's or validation's, once
    with sqlite3.connect(out / "store.sqlite") as c:
        ids = [r[0] for r in c.execute("SELECT id FROM runs")]
    assert len(ids) == len(set(ids)) == s.runs


def test_pure_error_of_identical_centre_runs_is_stated(finished, tmp_path):
    _, out, _ = finished
    # two pairs: the centre runs differ between pairs, so lack of fit is tested
    res = json.loads((out / "results.json").read_text())
    rsm = [a for a in res["experiments"]["surface"]["analyses"] if a["analysis"] == "rsm"][0]
    anova = pd.DataFrame(rsm["tables"]["anova"])
    anova = anova.set_index(anova["Source"].str.strip())
    assert anova.loc["Pure Error", "DF"] > 0 and anova.loc["Pure Error", "Adj SS"] > 0
    assert 0 <= anova.loc["Lack-of-Fit", "P"] <= 1
    # one pair, one condition: a deterministic matcher repeats its centre run exactly
    s = run_study(write(tmp_path, ONE_PAIR), tmp_path / "one", quiet=True)
    assert s.failed == 0
    res = json.loads((tmp_path / "one" / "results.json").read_text())
    rsm = [a for a in res["experiments"]["surface"]["analyses"] if a["analysis"] == "rsm"][0]
    notes = " ".join(rsm["summary"]["error"]["notes"])
    assert "pure error is zero" in notes and "lack" in notes


def test_resume_computes_nothing_and_tables_are_identical(finished, tmp_path):
    path, out, first = finished
    s = run_study(path, out, quiet=True)
    assert s.computed == 0 and s.reused == first.runs + first.reused
    # a second study folder from scratch gives the same tables (determinism)
    s2 = run_study(path, tmp_path / "again", quiet=True)
    assert s2.computed == first.runs
    assert_same_tables(out, tmp_path / "again")


def test_report_is_rebuilt_from_the_store(finished, tmp_path):
    _, out, _ = finished
    import shutil
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "report.html").unlink()
    shutil.rmtree(copy / "tables")
    assert main(["report", str(copy)]) == 0
    assert (copy / "report.html").is_file()
    assert_same_tables(out, copy)


def test_processes_and_dask_give_the_serial_numbers(finished, tmp_path):
    path, out, _ = finished
    serial = pd.read_csv(out / "tables" / "runs.csv").set_index("run_id").sort_index()
    for name in ("processes", "dask"):
        s = run_study(path, tmp_path / name, quiet=True, executor=name, workers=2)
        assert s.failed == 0
        other = pd.read_csv(tmp_path / name / "tables" / "runs.csv").set_index("run_id").sort_index()
        pd.testing.assert_series_equal(serial["bad1"], other["bad1"])


def test_a_new_installation_is_told_that_its_first_runs_compile_the_kernels(tmp_path, monkeypatch):
    from fusionstereo.study.runner import kernels_compiled
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)    # the package folders' own cache
    a, b = tmp_path / "a", tmp_path / "b"
    (b / "cost" / "__pycache__").mkdir(parents=True)
    a.mkdir()
    assert kernels_compiled([a, b]) is False
    (b / "cost" / "__pycache__" / "kernels.census-12.py311.pyc").write_bytes(b"")
    assert kernels_compiled([a, b]) is False         # bytecode is not a compiled kernel
    (b / "cost" / "__pycache__" / "kernels.census-12.py311.nbi").write_bytes(b"")
    assert kernels_compiled([a, b]) is True
    assert kernels_compiled([]) is None
    # the registered plugins' packages: this checkout's, writable here
    assert kernels_compiled() in (True, False)


def test_the_compile_check_reads_numba_cache_dir_where_it_is_set(tmp_path, monkeypatch):
    """With NUMBA_CACHE_DIR numba keeps a package folder's kernels in a folder of that
    directory named after the package folder: a new one is a new installation too."""
    import hashlib

    from fusionstereo.study.runner import kernels_compiled
    pkg = tmp_path / "pkg" / "cost"
    pkg.mkdir(parents=True)
    (pkg / "kernels.py").write_text("")
    cache = tmp_path / "numba-cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    assert kernels_compiled([tmp_path / "pkg"]) is False
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "kernels.census-12.py311.nbi").write_bytes(b"")
    assert kernels_compiled([tmp_path / "pkg"]) is False     # numba reads the other folder
    # numba's name for it: the folder's name and the SHA-1 of its absolute path
    mirror = cache / f"cost_{hashlib.sha1(str(pkg).encode()).hexdigest()}"
    mirror.mkdir(parents=True)
    (mirror / "kernels.census-12.py311.nbi").write_bytes(b"")
    assert kernels_compiled([tmp_path / "pkg"]) is True


def test_the_compile_note_asks_the_registry_the_study_runs_with(tmp_path, monkeypatch):
    """A study run with a registry of its own is told about that registry's plugins' kernels,
    not the installed ones'."""
    import importlib
    import sys
    import textwrap

    from fusionstereo.plugin.registry import Registry
    from fusionstereo.study.runner import kernels_compiled
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    pkg = tmp_path / "fresh_costs"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent("""
        import fusionstereo as fs

        class Flat(fs.Cost):
            name = "flat-fresh"
            def score(self, left, right, disparities, support):
                raise NotImplementedError

        @fs.hookimpl
        def register_costs(register):
            register(Flat)
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = Registry(load_entry_points=False)
    reg.register_module(importlib.import_module("fresh_costs"))
    assert kernels_compiled(reg=reg) is False             # nothing of it compiled yet
    (pkg / "__pycache__").mkdir(exist_ok=True)
    (pkg / "__pycache__" / "fresh_costs.k-3.py311.nbi").write_bytes(b"")
    assert kernels_compiled(reg=reg) is True
    sys.modules.pop("fresh_costs", None)


def test_compile_parts_are_one_pipeline_per_distinct_cost(registry):
    """A new installation's workers share out the study's costs: one part per (support,
    segmenter, cost plugin), whatever the design varies (alpha, the segment count)."""
    from fusionstereo.matching.pipeline import validate_pipeline
    from fusionstereo.study.runner import load_state
    from fusionstereo.study.worker import compile_parts

    study = read_study(ROOT / "studies" / "paper-radiometric.toml", registry)
    runs = [r for rs in load_state(study, registry).design.values() for r in rs]
    assert len({json.dumps(r.method, sort_keys=True) for r in runs}) > 3
    parts = compile_parts([r.method for r in runs], registry)
    assert [p["name"] for p in parts] == ["ncc", "nmi", "gradient-sad", "mix, fuzzy"]
    for p in parts[:3]:
        spec = validate_pipeline(p["pipeline"], registry)
        assert len(spec["costs"]) == 1
        assert spec["support"]["mode"] == "segments" and spec["segmenter"][0] == "slic"
        assert spec["fuser"] is None and spec["refiners"] == []
    # the stages after the scores: the study's pipeline, its costs played by one it ran
    rest = parts[3]
    assert validate_pipeline(rest["pipeline"], registry)["selector"][0] == "fuzzy"
    assert [t["plugin"] for t in rest["stand_ins"]] == ["ncc", "nmi", "gradient-sad"]
    baseline = {"plugin": "opencv-sgbm", "params": {}}      # no pipeline: nothing to compile
    assert compile_parts([baseline], registry) == []
    # parameters that make no pipeline: no parts, and no error before the runs report it
    odd = {"plugin": "fusion", "params": {"costs": {"ncc": "not a table"}}}
    assert compile_parts([odd], registry) == []


def test_a_compile_part_runs_on_a_corner_of_the_pair_and_never_raises(registry, tmp_path):
    from fusionstereo.study.worker import compile_group

    study = read_study(write(tmp_path), registry)
    task = {"dataset": study.dataset, "pair": "seed-0", "condition": "11-20", "seed": 3,
            "condition_spec": None, "threads": 1,
            # more segments than the corner's pixels: the part asks for fewer
            "pipeline": {"support": {"mode": "segments"},
                         "segmenter": {"plugin": "grid", "n_segments": 5000},
                         "costs": {"census": {}}}}
    assert compile_group(task) == []
    bad = dict(task["pipeline"], costs={"no-such-cost": {}})
    [failed] = compile_group(dict(task, pipeline=bad))
    assert "no-such-cost" in failed["error"]
    # the later stages' part: its costs played by one this worker ran (census), not by the
    # first stand-in (whose plugin does not exist: it would fail)
    later = dict(task, pipeline=dict(task["pipeline"], costs={"a": {}, "b": {}},
                                     fuser={"plugin": "weighted-sum"}),
                 stand_ins=[{"plugin": "no-such-cost"}, {"plugin": "census"}])
    assert compile_group(later) == []
    [failed] = compile_group(dict(later, stand_ins=later["stand_ins"][:1]))
    assert "no-such-cost" in failed["error"]


def test_a_new_installation_compiles_its_costs_on_all_workers_and_gets_the_same_numbers(
        finished, tmp_path, monkeypatch, capsys):
    from fusionstereo.plugin.registry import get_registry
    from fusionstereo.study import runner

    path, out, _ = finished
    asked = []

    def new_installation(roots=None, reg=None):
        asked.append(reg)
        return False

    monkeypatch.setattr(runner, "kernels_compiled", new_installation)
    reg = get_registry()
    s = run_study(path, tmp_path / "new", reg=reg, executor="processes", workers=2)
    err = capsys.readouterr().err
    assert s.failed == 0
    assert asked and all(r is reg for r in asked)        # the study's registry is the one asked
    assert "compile its numba kernels" in err and "runs, compiling: 3/3" in err
    serial = pd.read_csv(out / "tables" / "runs.csv").set_index("run_id").sort_index()
    other = pd.read_csv(tmp_path / "new" / "tables" / "runs.csv").set_index("run_id").sort_index()
    pd.testing.assert_series_equal(serial["bad1"], other["bad1"])


def test_processes_executor_keeps_its_workers_between_calls_until_closed():
    """The design runs and then the validation runs of a study go to the same workers (a new
    one spends seconds loading kernels); a worker that dies breaks only its own call, and
    close() lets the workers go."""
    from fusionstereo import get_registry

    ex = get_registry().create("executor", "processes", {"workers": 2})
    try:
        assert sorted(r for _, r in ex.submit_all(abs, [-1, -2, -3])) == [1, 2, 3]
        pool = ex._pool
        pids = set(pool._processes)
        assert sorted(r for _, r in ex.submit_all(abs, [-4])) == [4]
        assert ex._pool is pool and set(pool._processes) == pids
        # os._exit kills the worker that takes the task: the call reports the loss for its
        # tasks, and the next call starts new workers
        lost = list(ex.submit_all(os._exit, [3]))
        assert len(lost) == 1 and isinstance(lost[0][1], BaseException)
        assert ex._pool is None
        assert [r for _, r in ex.submit_all(abs, [-5])] == [5]
    finally:
        ex.close()
    assert ex._pool is None


def test_stage_cache_scores_once_for_runs_that_differ_downstream(tmp_path):
    from fusionstereo.study import worker
    path = write(tmp_path, ONE_PAIR, experiment={
        "design": {"plugin": "full-factorial", "levels": 4}, "factors": {"segments": DROP},
        "analyses": ["rsm", {"plugin": "desirability"},
                     {"plugin": "validation", "at": ["optimum", {"weight": 0.6, "label": "middle"}]}]})
    worker._caches.clear()
    s = run_study(path, tmp_path / "out", quiet=True)
    assert s.failed == 0 and s.runs >= 4
    cache = next(iter(worker._caches.values()))
    # one segmentation and two score volumes computed; every other run reused them
    assert cache.misses == 3
    assert cache.hits >= 3 * (s.runs - 1)
    s_off = run_study(path, tmp_path / "off", quiet=True, cache=False)
    assert_same_tables(tmp_path / "out", tmp_path / "off")
    assert s_off.failed == 0


# -- a plugin that raises on one run --------------------------------------------------------
class Fragile:
    """Median refiner that raises at one level of its parameter (tests only)."""
    name = "fragile"
    summary = "raises at level 2"

    def __init__(self, level=1):
        self.level = level
        self.params = {"level": level}

    def cache_token(self):
        return f"fragile:{self.level}"

    def refine(self, disp, ctx):
        if self.level == 2:
            raise RuntimeError("fragile refiner: level 2 is broken")
        return disp


def _fragile_module():
    from fusionstereo.plugin.params import Param
    from fusionstereo.testing import plugin_module
    Fragile.parameters = {"level": Param(int, 1, "which level", min=1, max=3)}
    return plugin_module("fragile_plugin", register_refiners=[Fragile])


def test_a_failing_run_is_recorded_and_the_study_completes(tmp_path, registry, capsys):
    registry.register_module(_fragile_module(), name="fragile_plugin")
    path = write(tmp_path, TWO_LEVELS, pipeline={"refiners": [{"plugin": "fragile"}]}, experiment={
        "factors": {"segments": DROP,
                    "level": {"path": "pipeline.refiners.0.level", "levels": [1, 2, 3]}}})
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 1
    err = capsys.readouterr().out
    assert "fragile refiner: level 2 is broken" in err
    s = json.loads((tmp_path / "out" / "results.json").read_text())
    failures = s["failures"]
    # level 2 fails for both weights, 2 conditions, 2 pairs; the other 16 runs are there
    assert len(failures) == 2 * 2 * 2
    assert all(f["factors"]["level"] == 2 for f in failures)
    runs = pd.read_csv(tmp_path / "out" / "tables" / "runs.csv")
    assert (runs["status"] == "ok").sum() == 16
    html = (tmp_path / "out" / "report.html").read_text()
    assert "level 2 is broken" in html
    me = [a for a in s["experiments"]["surface"]["analyses"] if a["analysis"] == "main-effects"]
    assert me and "excluded" in " ".join(me[0]["notes"])


# -- kill and resume --------------------------------------------------------------------------
def test_killed_study_resumes_to_the_uninterrupted_result(tmp_path, finished):
    path, reference, first = finished
    # more work per run so that the kill lands in the middle
    path = write(tmp_path, data={"dataset": {"width": 240, "height": 180}})
    out = tmp_path / "killed"
    partial = run_and_kill(path, out, after=6)
    clean = run_study(path, tmp_path / "clean", quiet=True)
    total = clean.computed
    assert 6 <= partial < total
    s = run_study(path, out, quiet=True)
    assert s.failed == 0
    assert s.computed == total - partial            # nothing finished before the kill is redone
    assert_same_tables(out, tmp_path / "clean")
    with sqlite3.connect(out / "store.sqlite") as c:
        assert c.execute("SELECT COUNT(*), COUNT(DISTINCT id) FROM runs").fetchone() == (total, total)


# -- changed study files ----------------------------------------------------------------------
def test_a_change_that_alters_finished_runs_needs_force(finished, tmp_path, capsys):
    import shutil
    path, out, _ = finished
    folder = tmp_path / "f"
    shutil.copytree(out, folder)
    # analysis options only: finished runs stay valid, the study resumes
    write(tmp_path, name="b.toml", experiment={"analyses": [
        {"plugin": "rsm", "model": "quadratic"}, *SMALL["experiment"]["analyses"][1:]]})
    assert main(["run", str(tmp_path / "b.toml"), "--out", str(folder), "--quiet"]) == 0
    # another cost parameter changes every run
    changed = write(tmp_path, name="c.toml", pipeline={"costs": {"sad": {"scale": 0.2}}})
    before = sorted(p.name for p in folder.iterdir())
    assert main(["run", str(changed), "--out", str(folder), "--quiet"]) == 2
    assert "--force" in capsys.readouterr().err
    assert sorted(p.name for p in folder.iterdir()) == before
    assert main(["run", str(changed), "--out", str(folder), "--quiet", "--force"]) == 0
    kept = list(folder.glob("store-*.sqlite"))
    assert len(kept) == 1
    with sqlite3.connect(kept[0]) as c:
        assert c.execute("SELECT COUNT(*) FROM runs").fetchone()[0] > 0


def test_out_folder_with_other_files_is_refused(tmp_path, capsys):
    path = write(tmp_path)
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["run", str(path), "--out", str(out)]) == 2
    assert "no store.sqlite" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


# -- malformed study files: one line naming the file and the key, nothing written ---------------
def _bad(*layers, **overrides):
    return study_toml(SMALL, *layers, **overrides)


def _factor(**weight):
    return {"experiment": {"factors": {"weight": weight}}}


def _analyses(*first):
    return {"experiment": {"analyses": [*first, *SMALL["experiment"]["analyses"][1:]]}}


MALFORMED = [
    ("syntax", SMALL_TEXT.replace("[study]", "[study"), "invalid TOML"),
    ("unknown top key", _bad(extra={"a": 1}), "unknown key"),
    ("unknown study key", _bad(study={"sed": 4}), "study.sed"),
    ("missing study", _bad(study=DROP), "missing key 'study'"),
    ("seed type", _bad(study={"seed": "three"}), "study.seed"),
    ("unknown dataset", _bad(data={"dataset": {"plugin": "synthetc"}}), "did you mean 'synthetic'"),
    ("dataset parameter", _bad(data={"dataset": {"width": DROP, "widht": 120}}), "did you mean 'width'"),
    ("unknown pair", _bad(data={"pairs": ["seed-9"], "conditions": ["11-11"]}), "no pair 'seed-9'"),
    ("bad condition", _bad(data={"conditions": ["11-11", "11-30"]}), "'11-30' is not a condition"),
    ("both pipeline and matcher", _bad(matcher={"plugin": "opencv-bm"}), "exactly one of"),
    ("unknown pipeline key", _bad(pipeline={"selector": DROP, "selektor": {"plugin": "argmax"}}),
     "did you mean 'selector'"),
    ("unknown cost", _bad(pipeline={"costs": {"census": DROP, "censsus": {}}}), "did you mean 'census'"),
    ("cost parameter type", _bad(pipeline={"costs": {"census": {"window_width": "wide"}}}), "expected int"),
    ("unknown executor", _bad(executor={"plugin": "cluster"}), "unknown executor"),
    ("unknown experiment key", _bad(experiment={"desing": 1}), "did you mean 'design'"),
    ("unknown design", _bad(experiment={"design": {"plugin": "cdd"}}), "did you mean 'ccd'"),
    ("design parameter", _bad(experiment={"design": {"alpha": "sideways"}}), "alpha 'sideways'"),
    ("path binds nothing", _bad(_factor(path="pipeline.fuser.wieght")), "did you mean 'weight'"),
    ("path to an absent stage", _bad(_factor(path="pipeline.refiners.0.radius")),
     "the pipeline has no 'refiners' table"),
    ("path outside the method", _bad(_factor(path="fuser.weight")), "paths start with 'pipeline'"),
    ("factor key", _bad(_factor(low=DROP, lo=0.2)), "factors.weight.lo: unknown key (did you mean 'low'?)"),
    ("empty factors", _bad(experiment={"factors": {"weight": DROP, "segments": DROP}}),
     "expected one or more factors"),
    ("level out of range", _bad(_factor(high=1.4)), "above the maximum 1.0"),
    ("unknown metric", _bad(experiment={"responses": {"error": {"metric": "bad-pixels"}}}),
     "did you mean 'bad-pixel'"),
    ("unknown goal", _bad(experiment={"responses": {"error": {"goal": "minimise"}}}), "did you mean 'minimize'"),
    ("unknown analysis", _bad(_analyses("rms")), "did you mean 'rsm'"),
    ("analysis parameter", _bad(_analyses({"plugin": "rsm", "model": "cubic"})), "not one of"),
    ("unknown response in analysis",
     _bad(experiment={"analyses": ["rsm", {"plugin": "desirability", "responses": ["eror"]},
                                   SMALL["experiment"]["analyses"][2]]}), "did you mean 'error'"),
    ("validation setting",
     _bad(experiment={"analyses": [*SMALL["experiment"]["analyses"][:2], {"plugin": "validation", "at": [
         "optimum", {"weight": 0.6, "segs": 80, "label": "middle"}]}]}), "missing factor 'segments'"),
    ("optimum without an analysis that yields one",
     _bad(experiment={"analyses": ["main-effects", SMALL["experiment"]["analyses"][2]]}),
     "an analysis that yields an optimum"),
    ("replicates", _bad(experiment={"replicates": {"seeds": 0}}), "replicates.seeds"),
    ("no experiment", _bad(experiment=DROP), "missing key 'experiment'"),
]


@pytest.mark.parametrize("label,text,expected", MALFORMED, ids=[m[0] for m in MALFORMED])
def test_malformed_study_is_one_line_and_writes_nothing(tmp_path, capsys, label, text, expected):
    path = write_text(tmp_path, text)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert str(path) in err and expected in err, err
    assert not out.exists()


def test_out_of_range_design_point_is_refused_with_the_offending_run(tmp_path, capsys):
    # circumscribed: the axial points of alpha 0.1..0.9 fall at 0.5 -+ 0.566, below 0
    text = (ROOT / "studies" / "paper-radiometric.toml").read_text().replace(
        'placement = "inscribed"', 'placement = "circumscribed"')
    path = write_text(tmp_path, text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "experiment 'rsm' run" in err and "alpha=-0.0656854" in err and "below the minimum 0.0" in err


def test_shipped_studies_load_and_expand(registry, request):
    paper = read_study(ROOT / "studies" / "paper-radiometric.toml", registry)
    runs = all_design_runs(paper, registry)
    assert len(paper.conditions) == 6 and paper.conditions[0] == "11-10"
    assert len({r.row for r in runs["taguchi"]}) == 9 and len({r.row for r in runs["rsm"]}) == 13
    alphas = [r.factors["alpha"] for r in runs["rsm"]]
    assert min(alphas) == 0.1 and max(alphas) == 0.9          # inscribed: axial at the range ends
    assert all(isinstance(r.factors["segments"], int) for r in runs["rsm"])
    # the Taguchi array and the CCD share their centre and axial settings: one run each
    ids = {r.id for rs in runs.values() for r in rs}
    assert len(ids) == 6 * (9 + 4)
    for path in sorted((ROOT / "studies").glob("*.toml")):
        if "middlebury" in path.read_text():
            request.getfixturevalue("shared_scenes")    # beside the clone, as CI lays it out
        st = read_study(path, registry)
        assert st.experiments and all_design_runs(st, registry), path.name


def test_dask_scheduler_by_address(finished, tmp_path):
    """The study file names a running scheduler; its workers compute the runs."""
    from distributed import LocalCluster
    _, out, _ = finished
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        path = write(tmp_path, executor={"plugin": "dask", "address": cluster.scheduler_address})
        s = run_study(path, tmp_path / "out", quiet=True)
        assert s.failed == 0 and s.computed == s.runs
    a = pd.read_csv(out / "tables" / "runs.csv").set_index("run_id").sort_index()
    b = pd.read_csv(tmp_path / "out" / "tables" / "runs.csv").set_index("run_id").sort_index()
    pd.testing.assert_series_equal(a["bad1"], b["bad1"])


def test_an_analysis_that_cannot_run_is_reported_and_the_exit_code_says_so(tmp_path, capsys):
    # 4 runs cannot fit the 6 terms of a quadratic surface; the runs themselves are fine
    path = write(tmp_path, data={"conditions": ["11-11"]}, experiment={
        "design": {"plugin": "full-factorial", "levels": 2}, "analyses": ["rsm"]})
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "analysis failed: surface rsm (11-11)" in out and "terms" in out
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    assert res["failures"] == [] and res["analysis_errors"][0]["analysis"] == "rsm"
    assert "Analyses that failed" in (tmp_path / "out" / "report.html").read_text()


def test_missing_study_file_and_a_folder_that_is_no_study(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "out")]) == 2
    assert "nope.toml: no such study file" in capsys.readouterr().err
    assert main(["report", str(tmp_path)]) == 2
    assert "no store.sqlite" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_segmenter_as_a_categorical_factor_is_checked_per_level(tmp_path, registry):
    categorical = {"experiment": {"factors": {
        "segments": DROP,
        "segmenter": {"path": "pipeline.segmenter.plugin", "levels": ["grid", "slic"]}}}}
    study = read_study(write(tmp_path, TWO_LEVELS, categorical), registry)
    runs = all_design_runs(study, registry)["surface"]
    assert {r.method["params"]["segmenter"]["plugin"] for r in runs} == {"grid", "slic"}
    # a parameter that one level lacks is refused at load time, naming the run
    bad = write(tmp_path, TWO_LEVELS, categorical, name="bad.toml",
                pipeline={"segmenter": {"compactness": 5.0}})
    with pytest.raises(Exception, match="compactness"):
        all_design_runs(read_study(bad, registry), registry)


def test_seed_replicates_under_a_noisy_condition_give_pure_error(tmp_path):
    noisy = {"name": "noisy", "right": [{"plugin": "noise", "sigma": 12.0}]}
    # small pixel windows: the noise moves individual pixels
    path = write(tmp_path, data={"dataset": {"seeds": [0]}, "conditions": [noisy]},
                 pipeline={"support": {"mode": "pixels", "radius": 1, "bounded": False}},
                 experiment={"replicates": {"seeds": 2}, "analyses": ["rsm"]})
    s = run_study(path, tmp_path / "out", quiet=True)
    assert s.failed == 0
    runs = pd.read_csv(tmp_path / "out" / "tables" / "runs.csv")
    assert set(runs["seed"]) == {3, 4}
    by_seed = runs[(runs["row"] == 1) & (runs["phase"] == "design")].set_index("seed")["bad1"]
    assert by_seed[3] != by_seed[4]                 # the noise differs between replicates
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    anova = pd.DataFrame(res["experiments"]["surface"]["analyses"][0]["tables"]["anova"])
    pe = anova[anova["Source"].str.strip() == "Pure Error"].iloc[0]
    assert pe["DF"] == 11 + 2 and pe["Adj SS"] > 0   # 11 rows x 2 seeds, 3 centre rows
