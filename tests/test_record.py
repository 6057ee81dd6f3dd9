"""benchmarks/record.py: the results files are strict JSON, a figure that is not finite written
null and shown as "none" in the docs' tables."""
import json
import math

import pytest

from fixtures import benchmark_module


@pytest.fixture
def record(tmp_path, monkeypatch):
    record = benchmark_module("record")
    monkeypatch.setattr(record, "RESULTS", tmp_path)
    return record


def strict(text: str):
    """``json.loads`` that refuses NaN and Infinity, as strict JSON parsers do."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def test_figures_that_are_not_finite_are_written_null(record):
    figures = {"nan": record.figure(float("nan"), "%", spread=(1.0, float("inf")), target=2),
               "inf": record.figure(math.inf, "s", target=1, at_least=True),
               "finite": record.figure(1.23456, "s", spread=(1.0, 2.0), target=2)}
    path = record.write("strict", figures, repeats=3)
    doc = strict(path.read_text())
    nan, inf, finite = (doc["figures"][k] for k in ("nan", "inf", "finite"))
    assert nan["value"] is None and nan["spread"] == [1.0, None] and nan["met"] is None
    assert inf["value"] is None and inf["met"] is None and inf["target_is"] == "at least"
    assert finite == {"value": 1.2346, "unit": "s", "spread": [1.0, 2.0], "target": 2,
                      "met": True}
    assert not path.with_suffix(".json.tmp").exists()
    table = record.table("strict").splitlines()
    assert table[2].endswith("| at most 2 % | none [1-none] |")
    assert table[4].endswith("| at most 2 s | 1.23 s [1-2] |")


def test_runs_of_other_methods_merge_by_name_each_figure_naming_its_run(record, capsys):
    scope = {"conditions": "paper-six", "pairs": ["synthetic/seed-101"]}
    first = record.write("merge", {"mean bad1 opencv-sgbm": record.figure(22.2, "% bad1"),
                                   "mean bad1 a": record.figure(3.5, "% bad1")},
                         scope=scope, merge=True)
    run1 = strict(first.read_text())
    assert run1["scope"] == scope and run1["notes"] == ""
    assert run1["figures"]["mean bad1 a"]["run"]["date"] == run1["date"]
    second = strict(record.write("merge", {"mean bad1 opencv-sgbm": record.figure(22.3, "% bad1"),
                                           "mean bad1 b": record.figure(4.0, "% bad1")},
                                 notes="b only", scope=scope, merge=True).read_text())
    figs = second["figures"]
    assert list(figs) == ["mean bad1 opencv-sgbm", "mean bad1 a", "mean bad1 b"]
    assert figs["mean bad1 opencv-sgbm"]["value"] == 22.3          # this run's replaces
    assert figs["mean bad1 a"] == run1["figures"]["mean bad1 a"]   # kept, naming its run
    assert figs["mean bad1 b"]["run"]["command"] == second["command"]
    assert second["notes"].startswith("b only 1 figure(s) kept from earlier runs (mean bad1 a)")

    other = {"conditions": "paper-six", "pairs": ["synthetic/seed-101", "synthetic/seed-102"]}
    third = strict(record.write("merge", {"mean bad1 b": record.figure(4.1, "% bad1")},
                                scope=other, merge=True).read_text())
    assert list(third["figures"]) == ["mean bad1 b"] and third["scope"] == other
    assert "not merged: its figures are over" in capsys.readouterr().out


def test_a_file_written_before_scopes_is_replaced_not_merged(record, tmp_path):
    old = record.write("legacy", {"mean bad1 a": record.figure(3.5, "% bad1")})
    assert "scope" not in strict(old.read_text())
    new = strict(record.write("legacy", {"mean bad1 b": record.figure(4.0, "% bad1")},
                              scope={"conditions": "paper-six"}, merge=True).read_text())
    assert list(new["figures"]) == ["mean bad1 b"]
