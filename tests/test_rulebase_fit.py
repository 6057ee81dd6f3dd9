"""A rule base that does not fit its inputs (scores and confidences in [0, 1]) is refused or
warned about before any match."""
from pathlib import Path

import numpy as np
import pytest

from fusionstereo import fuzzy
from fusionstereo.fuzzy import FuzzyError, read_fis
from fusionstereo.fuzzy.fit import FLAT, check_fit, fit_problems
from fusionstereo.matching.api import make_matcher

DATA = Path(__file__).parent / "data"


def test_every_shipped_rule_base_fits(registry):
    for name in registry.names("rulebase"):
        assert fit_problems(fuzzy.load(name, registry)) == ([], []), name


def test_tipper_as_the_fuser_is_refused_before_matching(registry):
    """MATLAB's tipper (inputs on [0, 10]) over scores in [0, 1]: its tip barely moves, which
    the refusal says; evaluated here on its own to show that it is so."""
    tipper = read_fis(DATA / "tipper.fis")
    x = np.linspace(0, 1, 51)
    tip = tipper.evaluate(*np.meshgrid(x, x), exact=True)
    assert np.ptp(tip) < FLAT * 30
    with pytest.raises(FuzzyError, match=r"rule base 'tipper'.*output 'tip' spans only"):
        make_matcher(overrides={"fuser": {"plugin": "fuzzy", "rulebase": str(DATA / "tipper.fis"),
                                          "inputs": ["census", "zncc"]}})
    refuse, warn = fit_problems(tipper)
    assert any("rule 3 of 3 never fires" in w for w in warn)     # excellent and delicious


def _one_input(rng_lo, terms, rules):
    text = ("[System]\nName='t'\nType='mamdani'\nImpMethod='prod'\nNumInputs=1\nNumOutputs=1\n"
            f"NumRules={len(rules)}\n[Input1]\nName='s'\nRange=[{rng_lo} 1]\nNumMFs={len(terms)}\n"
            + "".join(f"MF{k}='t{k}':'trimf',[{a} {b} {c}]\n" for k, (a, b, c) in enumerate(terms, 1))
            + "[Output1]\nName='o'\nRange=[0 1]\nNumMFs=2\nMF1='lo':'trimf',[-1 0 1]\n"
              "MF2='hi':'trimf',[0 1 2]\n[Rules]\n" + "".join(f"{i}, {o} (1) : 1\n" for i, o in rules))
    return fuzzy.read_fis(Path("t.fis"), text)


def test_ranges_dead_rules_and_flat_outputs():
    ok = _one_input(0, [(-1, 0, 1), (0, 1, 2)], [(1, 1), (2, 2)])
    assert fit_problems(ok) == ([], [])
    narrow = _one_input(0.3, [(-1, 0.3, 1), (0.3, 1, 2)], [(1, 1), (2, 2)])
    assert "does not cover [0, 1]" in fit_problems(narrow)[0][0]
    # a third term beyond 1: its rule never fires, which is said, the rest still rates
    dead = _one_input(0, [(-1, 0, 1), (0, 1, 2), (1.5, 2, 3)], [(1, 1), (2, 2), (3, 1)])
    assert fit_problems(dead) == ([], ["rule 3 of 3 never fires for inputs in [0, 1]"])
    # both rules propose the same term, scaled (product implication): one centroid everywhere
    flat = _one_input(0, [(-1, 0, 1), (0, 1, 2)], [(1, 1), (2, 1)])
    assert "spans only" in fit_problems(flat)[0][0]
    with pytest.raises(FuzzyError, match="rule base 't'"):
        check_fit(flat, "selector 'fuzzy'")


def test_a_doubt_is_said_once_on_stderr(capsys):
    dead = _one_input(0, [(-1, 0, 1), (0, 1, 2), (1.5, 2, 3)], [(1, 1), (2, 2), (3, 1)])
    check_fit(dead, "fuser 'fuzzy'")
    check_fit(dead, "fuser 'fuzzy'")
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("fusionstereo: warning: fuser 'fuzzy': rule base 't'")


def test_a_rule_of_narrow_terms_on_many_inputs_fires_at_its_peak():
    """Six inputs, a rule reading a term 0.1 wide on each (a uniform sample of the
    six-dimensional range lands in it once in a million): it fires where each term peaks,
    so it is not said to be dead; a term wholly beyond the range still is."""
    def system(last):
        inputs = "".join(
            f"[Input{k}]\nName='x{k}'\nRange=[0 1]\nNumMFs=2\nMF1='wide':'trimf',[-1 0 2]\n"
            f"MF2='narrow':'trimf',[{last if k == 6 else 0.85} {last + 0.05 if k == 6 else 0.9} "
            f"{last + 0.1 if k == 6 else 0.95}]\n" for k in range(1, 7))
        text = ("[System]\nName='n'\nType='sugeno'\nNumInputs=6\nNumOutputs=1\nNumRules=3\n"
                + inputs + "[Output1]\nName='o'\nRange=[0 1]\nNumMFs=2\nMF1='lo':'constant',[0]\n"
                "MF2='hi':'constant',[1]\n[Rules]\n1 1 1 1 1 1, 1 (1) : 1\n2 2 2 2 2 2, 2 (1) : 1\n"
                "2 0 0 0 0 0, 2 (1) : 1\n")
        return fuzzy.read_fis(Path("n.fis"), text)
    assert fit_problems(system(0.85)) == ([], [])
    assert fit_problems(system(1.5)) == ([], ["rule 2 of 3 never fires for inputs in [0, 1]"])
