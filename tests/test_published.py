"""Published examples reproduced: a Taguchi L9 and a two-response desirability optimum.

Sources and the published figures: tests/data/README.md.
"""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fusionstereo.stats import desirability as DS
from fusionstereo.stats.factors import make_factor

DATA = Path(__file__).parent / "data"


def test_taguchi_l9_of_yang_and_el_haik(registry):
    book = pd.read_csv(DATA / "yang_elhaik_l9.csv")
    factors = [make_factor(n, {"levels": [1, 2, 3]}) for n in "ABC"]
    design = registry.create("design", "taguchi", {"array": "L9", "columns": [1, 2, 4]}).build(factors)
    table = design.to_frame()
    # our L9 with A, B, C in columns 1, 2, 4 is the book's layout, run by run
    assert (table[["A", "B", "C"]].astype(int).to_numpy() == book[["A", "B", "C"]].to_numpy()).all()
    table["y"] = book["y"]
    res = registry.create("analysis", "taguchi-sn", {"kind": "larger", "terms": ["A", "C"]}).run(
        table, factors, ["y"])
    anova = res.tables["anova_means"].set_index("Source")
    assert anova.loc[["A", "B", "C", "Residual Error", "Total"], "SS"].round(3).tolist() == \
        [158.000, 2.667, 18.667, 0.667, 180.000]
    assert anova.loc[["A", "B", "C", "Residual Error"], "DF"].tolist() == [2, 2, 2, 2]
    assert anova.loc[["A", "C", "B"], "Contribution %"].round(2).tolist() == [87.78, 10.37, 1.48]
    means = res.tables["response_means"]
    assert means.loc["Level 3", "A"] == pytest.approx(19.667, abs=1e-3)
    assert means.loc["Level 2", "C"] == pytest.approx(16.0)
    assert means.loc["Rank"].tolist() == [1, 3, 2]
    opt = res.summary["optimum"]
    assert opt["levels"]["A"] == 3 and opt["levels"]["C"] == 2
    assert opt["predicted_mean"] == pytest.approx(21.667, abs=1e-3)     # 19.67 + 16 - 14


def conversion(x):
    x1, x2, x3 = np.atleast_2d(x).T
    return (81.09 + 1.0284 * x1 + 4.043 * x2 + 6.2037 * x3 - 1.8366 * x1 ** 2 + 2.9382 * x2 ** 2
            - 5.1915 * x3 ** 2 + 2.215 * x1 * x2 + 11.375 * x1 * x3 - 3.875 * x2 * x3)


def activity(x):
    x1, x2, x3 = np.atleast_2d(x).T
    return (59.85 + 3.583 * x1 + 0.2546 * x2 + 2.2298 * x3 + 0.83479 * x1 ** 2 + 0.07484 * x2 ** 2
            + 0.05716 * x3 ** 2 - 0.3875 * x1 * x2 - 0.375 * x1 * x3 + 0.3125 * x2 * x3)


GOALS = [DS.Goal("conversion", "maximize", 80.0, 97.0), DS.Goal("activity", "target", 55.0, 60.0, target=57.5)]


def test_desirability_at_the_centre_as_published():
    y = {"conversion": conversion([0, 0, 0])[0], "activity": activity([0, 0, 0])[0]}
    d = np.array([[g.d(y[g.response])] for g in GOALS])
    assert d[:, 0] == pytest.approx([0.06411765, 0.06], abs=1e-8)
    assert DS.composite(d, [1, 1])[0] == pytest.approx(0.06202466, abs=1e-8)


def test_desirability_optimum_of_myers_and_montgomery():
    def predict(x):
        return {"conversion": float(conversion(x)[0]), "activity": float(activity(x)[0])}

    def predict_many(X):
        return {"conversion": conversion(X), "activity": activity(X)}

    x, D, d, y = DS.optimise(predict, GOALS, [(-1.682, 1.682)] * 3, seed=0, predict_many=predict_many)
    assert D == pytest.approx(0.9425, abs=5e-4)
    assert x == pytest.approx([-0.5117, 1.682, -0.5864], abs=0.02)
    assert y["conversion"] == pytest.approx(95.1, abs=0.05)
    assert y["activity"] == pytest.approx(57.5, abs=0.01)
    # without the screening step the multi-start finds the same optimum
    x2, D2, _, _ = DS.optimise(predict, GOALS, [(-1.682, 1.682)] * 3, seed=0)
    assert D2 == pytest.approx(D, abs=1e-4)


def test_analyze_command_reproduces_the_published_desirability_optimum(tmp_path, capsys):
    """The worksheet route: a quadratic fit of the published models on the example's CCD,
    then the optimum over the design's cube (|x| <= 1.682), from the command line."""
    import json

    from fusionstereo.cli import main
    code = main(["analyze", str(DATA / "myers_montgomery_fitted.csv"), "--analysis", "desirability",
                 "--factors", "time,temperature,catalyst",
                 "--ranges", "time=-1:1,temperature=-1:1,catalyst=-1:1",
                 "--set", 'goals={conversion={goal="maximize",lower=80,upper=97},'
                          'activity={goal="target",lower=55,target=57.5,upper=60}}',
                 "--out", str(tmp_path), "--json"])
    assert code == 0
    res = json.loads(capsys.readouterr().out)
    s = res["summary"]
    assert s["D"] == pytest.approx(0.9425094, abs=1e-5)
    assert [s["optimum"][k] for k in ("time", "temperature", "catalyst")] == \
        pytest.approx([-0.5117132, 1.682, -0.5863863], abs=2e-3)
    assert s["predicted"]["conversion"] == pytest.approx(95.1, abs=0.01)
    assert (tmp_path / "desirability.png").is_file() and (tmp_path / "desirability_profiles.png").is_file()
