import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from fusionstereo.matching.cache import StageCache
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo.plugin.errors import ParameterError

from fixtures import paper_pipeline

PAPER = paper_pipeline()


def test_fuzzy_selector_rates_every_region_and_disparity(shift_pair):
    out = Pipeline(PAPER, cache=StageCache(enabled=False)).run(shift_pair)
    r = out.extras["ratings"]
    D = shift_pair.disparities[1] - shift_pair.disparities[0] + 1
    assert r.shape == (D, out.extras["n_segments"])
    assert np.nanmin(r) >= 0 and np.nanmax(r) <= 1
    # the chosen disparity of each segment is its best rating
    labels = out.extras["segmentation"].labels
    best = np.nanargmax(np.where(np.isnan(r), -1, r), axis=0)
    s = labels[40, 50]
    assert out.values[40, 50] == shift_pair.disparities[0] + best[s]
    assert out.extras["rating_max_error"] <= 1e-3


def test_fuzzy_selector_exact_equals_table_choice_mostly(shift_pair):
    a = Pipeline(PAPER, cache=StageCache()).run(shift_pair).values
    exact = dict(PAPER, selector=dict(PAPER["selector"], exact=True))
    b = Pipeline(exact, cache=StageCache()).run(shift_pair).values
    assert np.mean(a == b) > 0.97


def test_fuzzy_selector_input_count_mismatch(shift_pair):
    cfg = dict(PAPER, selector={"plugin": "fuzzy", "rulebase": "consensus-27"})
    with pytest.raises(ParameterError, match="takes 3 inputs .* the fuser gives 2"):
        Pipeline(cfg, cache=StageCache(enabled=False)).run(shift_pair)


def run(*args):
    return subprocess.run([sys.executable, "-m", "fusionstereo.cli", *args], capture_output=True, text=True)


def test_fis_show_eval_surface_convert(tmp_path):
    from pathlib import Path
    tipper = Path(__file__).parent / "data" / "tipper.fis"
    out = run("fis", "show", "radiometric-36")
    assert out.returncode == 0 and "DC1 \\ DC2" in out.stdout and "36  if DC1 is Very good" in out.stdout
    js = json.loads(run("fis", "show", str(tipper), "--json").stdout)
    assert js["rules"][0] == "if service is poor or food is rancid then tip is cheap"
    (tmp_path / "in.csv").write_text("service,food\n2,1\n4,5\n7,8\n")
    out = run("fis", "eval", str(tipper), "--input", str(tmp_path / "in.csv"), "--output",
              str(tmp_path / "out.csv"), "--exact")
    assert out.returncode == 0, out.stderr
    rows = list(csv.reader((tmp_path / "out.csv").read_text().splitlines()))
    assert rows[0] == ["tip"] and abs(float(rows[1][0]) - 7.0151) < 1e-3
    out = run("fis", "surface", "radiometric-36", "--png", str(tmp_path / "s.png"))
    assert out.returncode == 0 and (tmp_path / "s.png").stat().st_size > 10000
    out = run("fis", "convert", str(tipper), str(tmp_path / "t.toml"))
    assert out.returncode == 0
    out = run("fis", "convert", str(tmp_path / "t.toml"), str(tmp_path / "t.fis"))
    from fusionstereo.fuzzy import read_fis
    assert read_fis(tmp_path / "t.fis") == read_fis(tipper)


@pytest.mark.parametrize("args,msg", [
    (["fis", "show", "radiometric36"], "unknown rulebase 'radiometric36'.*did you mean 'radiometric-36'"),
    (["fis", "eval", "radiometric-36", "--input", "{d}/bad.csv", "--output", "{d}/o.csv"], "row 1 has 3 columns"),
    (["fis", "eval", "radiometric-36", "--input", "{d}/nan.csv", "--output", "{d}/o.csv"], "non-numeric"),
    (["fis", "show", "{d}/broken.fis"], "broken.fis:2: KEY=VALUE expected"),
    (["fis", "convert", "radiometric-36", "{d}/x.txt"], "must end in .fis or .toml"),
])
def test_fis_cli_errors(tmp_path, args, msg):
    import re
    (tmp_path / "bad.csv").write_text("0.1,0.2,0.3\n")
    (tmp_path / "nan.csv").write_text("a,b\n0.1,zz\n")
    (tmp_path / "broken.fis").write_text("[System]\nName\n")
    out = run(*[a.format(d=tmp_path) for a in args])
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert re.search(msg, out.stderr), out.stderr
    assert not (tmp_path / "o.csv").exists()


def test_fis_eval_is_matlabs_evalfis_by_default_and_reads_and_writes_dashes(tmp_path):
    from pathlib import Path
    tipper = Path(__file__).parent / "data" / "tipper.fis"
    out = subprocess.run([sys.executable, "-m", "fusionstereo.cli", "fis", "eval", str(tipper),
                          "--input", "-", "--output", "-"], input="service,food\n2,1\n4,5\n7,8\n",
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    rows = out.stdout.splitlines()
    assert rows[0] == "tip" and [round(float(v), 4) for v in rows[1:]] == [7.0169, 14.4585, 20.3414]
    (tmp_path / "in.csv").write_text("2,1\n")
    js = json.loads(run("fis", "eval", str(tipper), "--input", str(tmp_path / "in.csv"), "--json",
                        "--points", "50").stdout)
    assert js["method"] == "50 output samples, as evalfis" and len(js["outputs"]["tip"]) == 1
    # rows as MATLAB writes matrices: blanks or tabs between the values (they were read as
    # one column of a header, and the answer was no outputs at all)
    (tmp_path / "blank.txt").write_text("2 1\n4\t5\n  7   8\n")
    js = json.loads(run("fis", "eval", str(tipper), "--input", str(tmp_path / "blank.txt"),
                        "--json").stdout)
    assert [round(v, 4) for v in js["outputs"]["tip"]] == [7.0169, 14.4585, 20.3414]


def test_fis_eval_of_four_inputs_with_compiled_falls_back_and_writes_once(tmp_path):
    from fusionstereo.fuzzy import FuzzySystem, Rule, Term, Variable
    from fusionstereo.fuzzy.fis import write_fis
    ins = [Variable(f"x{i}", (0, 1), [Term("lo", "trimf", [0, 0, 1]), Term("hi", "trimf", [0, 1, 1])])
           for i in range(4)]
    out_var = Variable("y", (0, 1), [Term("lo", "trimf", [0, 0, 1]), Term("hi", "trimf", [0, 1, 1])])
    s = FuzzySystem("four", ins, [out_var], [Rule([1, 1, 0, 0], [1]), Rule([2, 0, 2, 2], [2])])
    write_fis(s, tmp_path / "four.fis")
    (tmp_path / "in.csv").write_text("0.2,0.3,0.4,0.5\n0.9,0.1,0.8,0.7\n")
    out = run("fis", "eval", str(tmp_path / "four.fis"), "--input", str(tmp_path / "in.csv"),
              "--output", str(tmp_path / "o.csv"), "--compiled")
    assert out.returncode == 0, out.stderr
    assert "not tabulated: the lookup table covers up to 3 inputs" in out.stderr
    got = [float(r) for r in (tmp_path / "o.csv").read_text().splitlines()[1:]]
    want = s.evaluate([0.2, 0.9], [0.3, 0.1], [0.4, 0.8], [0.5, 0.7], points=101)
    assert np.allclose(got, want)


def test_fis_eval_refuses_a_binary_csv_in_one_line(tmp_path):
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00\x01" * 10)
    out = run("fis", "eval", "radiometric-36", "--input", str(tmp_path / "bin.csv"), "--output",
              str(tmp_path / "o.csv"))
    assert out.returncode == 2 and "not a text (CSV) file" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "o.csv").exists()


def test_fis_show_keeps_long_term_names_apart(tmp_path):
    from fusionstereo.fuzzy import FuzzySystem, Rule, Term, Variable
    from fusionstereo.fuzzy.fis import write_fis
    names = ["extraordinarily low", "middling", "astonishingly high"]
    tri = [[0, 0, 0.5], [0, 0.5, 1], [0.5, 1, 1]]
    mk = lambda n: Variable(n, (0, 1), [Term(t, "trimf", p) for t, p in zip(names, tri)])  # noqa: E731
    rules = [Rule([i + 1, j + 1], [max(i, j) + 1]) for i in range(3) for j in range(3)]
    write_fis(FuzzySystem("long", [mk("a"), mk("b")], [mk("c")], rules), tmp_path / "long.fis")
    out = run("fis", "show", str(tmp_path / "long.fis"))
    assert out.returncode == 0, out.stderr
    table = out.stdout.split("a \\ b")[1].splitlines()[1:4]
    for row in table:
        cells = [c for c in row.split("  ") if c.strip()]
        assert [c.strip() for c in cells][1:] and all(c.strip() in names for c in cells), row


@pytest.mark.parametrize("rulebase", ["fusion-rated", "fusion-confidence"])
def test_fis_surface_draws_a_sugeno_output_as_its_singletons(rulebase, monkeypatch, tmp_path):
    """A Sugeno output's panel shows each term as a singleton at its value (a linear term's
    with the inputs at their midpoints), not an empty panel."""
    from fusionstereo import fuzzy
    from fusionstereo.fuzzy import plots
    drawn = {}
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: drawn.setdefault("fig", fig))
    system = fuzzy.load(rulebase)
    plots.surface_figure(system, tmp_path / "s.png")
    out = system.outputs[0]
    panel = next(ax for ax in drawn["fig"].axes if ax.get_title() == f"output {out.name}")
    mids = [0.5 * (v.range[0] + v.range[1]) for v in system.inputs]
    want = sorted(t.params[0] if t.kind == "constant"
                  else t.params[-1] + sum(c * m for c, m in zip(t.params, mids)) for t in out.terms)
    got = sorted(float(line.get_xdata()[0]) for line in panel.get_lines())
    assert got == pytest.approx(want) and len(got) == len(out.terms)
    assert [t.get_text().split(" (")[0] for t in panel.get_legend().get_texts()] == [t.name for t in out.terms]
    import matplotlib.pyplot as plt
    plt.close(drawn["fig"])
