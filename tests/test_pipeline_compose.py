"""One rule for every partial pipeline (a study's [pipeline], --config, --set, make_matcher):
start from the default stage by stage; and the pipeline that ran is written out."""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from fusionstereo.cli import main
from fusionstereo.matching.api import make_matcher
from fusionstereo.matching.pipeline import KEYS, compose
from fusionstereo.plugin.errors import ParameterError
from fusionstereo.study import read_study
from fusionstereo.study.expand import all_design_runs

ROOT = Path(__file__).resolve().parents[1]

STUDY = """
[study]
name = "partial"
[data]
dataset = { plugin = "synthetic", width = 64, height = 48, max_disparity = 6, seeds = [0] }
[pipeline]
%s
[[experiment]]
name = "e"
design = { plugin = "full-factorial" }
factors.r = { path = "pipeline.support.radius", levels = [1, 2] }
responses.error = { metric = "bad-pixel" }
"""


@pytest.fixture(scope="module")
def default(registry):
    return registry.get("matcher", "fusion").default_pipeline()


def test_a_named_stage_replaces_the_default_s_whole_and_the_others_stay(default):
    fuser = {"plugin": "mix", "inputs": {"s": ["census", "zncc"]}}
    out = compose({"fuser": fuser, "refiners": []}, default)
    assert out["fuser"] == fuser                      # not merged with the default's keys
    assert out["refiners"] == []                      # none, not the default's five
    for key in ("support", "segmenter", "costs", "selector"):
        assert out[key] == default[key]
    assert set(out) == set(KEYS)


def test_replace_starts_from_nothing(default):
    out = compose({"replace": True, "costs": {"sad": {}}}, default)
    assert out == {**{k: None for k in KEYS}, "costs": {"sad": {}}}
    with pytest.raises(ParameterError, match="replace: expected true or false"):
        compose({"replace": "yes"}, default)


def test_study_config_file_set_and_make_matcher_resolve_alike(registry, tmp_path):
    """The issue's case: only support and costs, once as a study, once as a --config file,
    once as overrides; all three are the default pipeline with those two stages."""
    support = {"mode": "pixels", "radius": 2, "bounded": True}
    table = 'support = { mode = "pixels", radius = 2, bounded = true }\ncosts = { census = {}, zncc = {} }'
    (tmp_path / "s.toml").write_text(STUDY % table)
    (tmp_path / "c.toml").write_text("[pipeline]\n" + table + "\n")
    fusion = registry.get("matcher", "fusion")
    from_study = read_study(tmp_path / "s.toml", registry).method["params"]
    from_file = make_matcher(config=tmp_path / "c.toml").params
    from_set = make_matcher(overrides={"support": support,
                                       "costs": {"census": {}, "zncc": {}}}).params
    described = [fusion.describe(p, registry) for p in (from_study, from_file, from_set)]
    assert described[0] == described[1] == described[2]
    ran = described[0]
    assert ran["selector"]["plugin"] == "sgm" and len(ran["refiners"]) == 5
    assert ran["segmenter"]["plugin"] == "slic" and ran["fuser"]["rulebase"] == "fusion-learned"
    # only costs: the default's segmenter stays (it failed with "needs a segmenter")
    (tmp_path / "c2.toml").write_text("[pipeline]\ncosts = { census = {} }\n")
    assert make_matcher(config=tmp_path / "c2.toml").params["segmenter"]["plugin"] == "slic"


def test_paper_study_keeps_its_pipeline_and_its_runs(registry, shift_pair):
    """studies/paper-radiometric.toml says replace = true: its pipeline is its own stages
    alone, as it was read before the default was laid under partial tables, so every run id
    (and with them the stored results and the optimum found from them) is unchanged."""
    path = ROOT / "studies" / "paper-radiometric.toml"
    study = read_study(path, registry)
    import tomllib
    table = tomllib.loads(path.read_text())["pipeline"]
    assert table.pop("replace") is True
    alone = {**{k: None for k in KEYS}, **table}
    assert study.method["params"] == alone
    before = dataclasses.replace(study, method={**study.method, "params": alone})
    ids = {e: [r.id for r in rs] for e, rs in all_design_runs(study, registry).items()}
    assert ids == {e: [r.id for r in rs] for e, rs in all_design_runs(before, registry).items()}
    ran = registry.get("matcher", "fusion").describe(study.method["params"], registry)
    assert ran["refiners"] == [] and ran["selector"]["rulebase"] == "radiometric-36"
    assert ran["fuser"]["plugin"] == "mix" and ran["segmenter"]["n_segments"] == 700
    # one short run of the paper's config file: the same map as the preset it mirrors
    matcher = make_matcher(config=ROOT / "configs" / "paper-fuzzy.toml")
    got = matcher.match(shift_pair)
    want = make_matcher("fusion:paper-fuzzy").match(shift_pair)
    np.testing.assert_array_equal(got.values, want.values)
    assert got.extras["pipeline"]["refiners"] == [] and got.extras["pipeline"]["selector"]["plugin"] == "fuzzy"


def test_match_json_names_every_stage_and_the_rule_base(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[pipeline]\nreplace = true\nsupport = { mode = "pixels", radius = 1, bounded = false }\n'
                   'costs = { census = {}, zncc = {} }\n'
                   'fuser = { plugin = "fuzzy", rulebase = "fusion-rated", inputs = ["census", "zncc"] }\n')
    assert main(["match", "--dataset", "synthetic", "--dataset-param", "width=64",
                 "--dataset-param", "height=48", "--config", str(cfg), "--json"]) == 0
    ran = json.loads(capsys.readouterr().out)["pipeline"]
    assert ran["fuser"]["rulebase"] == "fusion-rated" and ran["fuser"]["tolerance"] == 0.02
    assert ran["segmenter"] is None and ran["selector"]["plugin"] == "argmax" and ran["refiners"] == []


def test_study_files_doc_lists_each_stage_s_default(default):
    rows = {line.split("|")[1].strip(" `"): line for line in
            (ROOT / "docs" / "study-files.md").read_text().splitlines() if line.startswith("| `")}
    for key in KEYS:
        stage = default[key]
        names = ([t["plugin"] for t in stage] if isinstance(stage, list) else list(stage) if key == "costs"
                 else [v if isinstance(v, str) else json.dumps(v) for v in stage.values()])
        for name in names:
            assert f"{name}" in rows[key], (key, name)
