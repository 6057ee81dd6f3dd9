"""benchmarks/robustness.py reads every figure of a run from one table of the cells, built once."""
import pandas as pd

from fixtures import benchmark_module

robustness = benchmark_module("robustness")


class _Scenes:
    def pairs(self):
        return ["a", "b"]


def test_held_out_figures_come_from_one_table_of_cells(monkeypatch, tmp_path):
    """Two scenes x two conditions, the default, SGBM and two single-cost pipelines: the
    pivot is built once, and the figures are the cells' own counts."""
    methods = ["single-census.toml", "single-zncc.toml"]
    bad1 = {"fusion": [5.0, 6.0, 7.0, 8.0], "opencv-sgbm": [9.0, 5.0, 9.0, 9.0],
            "single-census.toml": [5.2, 6.1, 6.0, 9.0], "single-zncc.toml": [6.0, 7.0, 8.0, 7.9],
            robustness.REALTIME: [6.0] * 4}
    rows = [{"pair": p, "condition": c, "method": m, "bad1": v[k]}
            for m, v in bad1.items() for k, (p, c) in enumerate([("a", "x"), ("a", "y"),
                                                                 ("b", "x"), ("b", "y")])]
    df = pd.DataFrame(rows)
    monkeypatch.setattr(robustness, "held_out_dataset", lambda reg, scenes: _Scenes())
    monkeypatch.setattr(robustness, "run_compare", lambda *a, **k: (df, None, None))
    written = {}
    monkeypatch.setattr(robustness, "write", lambda name, figures, **k: written.update(figures))
    built = []
    pivot = pd.DataFrame.pivot_table
    monkeypatch.setattr(pd.DataFrame, "pivot_table",
                        lambda self, *a, **k: built.append(1) or pivot(self, *a, **k))
    assert robustness.held_out(None, tmp_path, methods, conditions="degraded") == 0
    assert len(built) == 1
    # best single per cell 5.2, 6.1, 6.0, 7.9: fusion over it by more than 0.5 in one cell
    # (b, x: 7.0 against 6.0), not below SGBM in one (a, y: 6.0 against 5.0)
    assert written["cells fusion over its best single cost + 0.5"]["value"] == 1
    assert written["cells fusion not below opencv-sgbm"]["value"] == 1
    census = written["mean bad1 single-census"]
    assert census["better_than_default"] == 1 and census["worse_than_default"] == 3
