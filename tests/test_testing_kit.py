"""The plugin-author kit: every built-in passes it, and deliberately wrong plugins are caught."""

import pytest
from plugins_under_test import WrongDisparity, WrongGain, WrongRange  # noqa: E402

from fusionstereo.testing import check_cost, check_design, check_rulebase, check_segmenter


@pytest.mark.parametrize("name", ["ncc", "zncc", "nmi", "gradient-sad", "sad", "ssd", "census", "rank", "bt"])
def test_every_builtin_cost_passes_the_kit(registry, name):
    report = check_cost(registry.create("cost", name), examples=200)
    assert report.passed, str(report)
    checks = [r.check for r in report.results]
    for inv in registry.info("cost", name).obj.invariances:
        assert f"invariance: {inv}" in checks


def test_kit_catches_a_false_gain_invariance():
    rep = check_cost(WrongGain(), examples=200)
    fail = {r.check: r.message for r in rep.failures()}
    assert list(fail) == ["invariance: gain"]
    assert "declares 'gain' invariance, but gain x" in fail["invariance: gain"]


def test_kit_catches_scores_out_of_range():
    rep = check_cost(WrongRange(), examples=200)
    fail = {r.check: r.message for r in rep.failures()}
    assert "contract (shape, range, NaN, determinism)" in fail
    assert "outside [0, 1]" in fail["contract (shape, range, NaN, determinism)"]


def test_kit_catches_a_cost_that_prefers_a_wrong_disparity():
    rep = check_cost(WrongDisparity(), examples=200)
    fail = {r.check: r.message for r in rep.failures()}
    assert list(fail) == ["true disparity scores best"]
    assert "scores best at only" in fail["true disparity scores best"]
    with pytest.raises(AssertionError, match="cost 'wrong-disparity' fails: true disparity scores best"):
        rep.raise_if_failed()


def test_pytest_fixture_runs_the_checks(fusionstereo_check, registry):
    fusionstereo_check("cost", registry.create("cost", "zncc"), 20)
    with pytest.raises(AssertionError, match="invariance: gain"):
        fusionstereo_check("cost", WrongGain(), 50)


@pytest.mark.parametrize("name", ["slic", "grid", "felzenszwalb"])
def test_builtin_segmenters_pass(registry, name):
    assert check_segmenter(registry.create("segmenter", name, {"n_segments": 40}), examples=5).passed


@pytest.mark.parametrize("name", ["radiometric-36", "consensus-27"])
def test_builtin_rulebases_pass(registry, name):
    assert check_rulebase(registry.create("rulebase", name), examples=10).passed


@pytest.mark.parametrize("name", ["full-factorial", "taguchi", "ccd", "box-behnken", "lhs"])
def test_builtin_designs_pass(registry, name):
    params = {"array": "L9"} if name == "taguchi" else {}
    report = check_design(registry.create("design", name, params), examples=5)
    assert report.passed, str(report)


def test_plugins_check_cli_table():
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "fusionstereo.cli", "plugins", "--check", "--kind", "cost",
                          "--examples", "10"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = [l for l in out.stdout.splitlines() if l.startswith(("PASS", "FAIL"))]
    assert len(lines) >= 9 * 3 and all(l.startswith("PASS") for l in lines)
    assert any("census" in l and "invariance: monotonic" in l for l in lines)
