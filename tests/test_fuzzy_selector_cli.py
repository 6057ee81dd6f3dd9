import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from fusionstereo.matching.cache import StageCache
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo.plugin.errors import ParameterError

PAPER = {
    "segmenter": {"plugin": "slic", "n_segments": 200},
    "costs": {"ncc": {}, "nmi": {"bins": 16}, "gsad": {"plugin": "gradient-sad"}},
    "fuser": {"plugin": "mix", "inputs": {"dc1": ["ncc"], "dc2": ["nmi", "gsad"]}, "weight": 0.5},
    "selector": {"plugin": "fuzzy", "rulebase": "radiometric-36"},
}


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
