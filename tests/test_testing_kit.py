"""The plugin-author kit: every built-in passes it, and deliberately wrong plugins are caught."""

import pytest
import numpy as np
from plugins_under_test import InPlace, UnguardedZNCC, WrongDisparity, WrongGain, WrongRange

from fusionstereo import Equaliser
from fusionstereo.testing import (check_cost, check_design, check_equaliser, check_rulebase,
                                  check_segmenter)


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


CONTRACT = "contract (shape, range, NaN, inputs kept, determinism)"


def test_kit_catches_scores_out_of_range_even_when_only_finish_is_written():
    rep = check_cost(WrongRange(), examples=200)
    fail = {r.check: r.message for r in rep.failures()}
    assert CONTRACT in fail
    assert "outside [0, 1]" in fail[CONTRACT]
    assert "finish() is not clipped" in fail[CONTRACT]


def test_kit_catches_a_zncc_without_a_guard_for_flat_content():
    rep = check_cost(UnguardedZNCC(), examples=200)
    fail = {r.check: r.message for r in rep.failures()}
    assert CONTRACT in fail, str(rep)
    msg = fail[CONTRACT]
    assert "NaN at disparity" in msg and "inside the right image" in msg
    # the message says what the region holds, so the author knows what to guard against
    assert any(f"on {kind}" in msg for kind in ("flat", "black", "saturated", "nearly-flat")), msg


def test_kit_catches_a_cost_that_modifies_its_inputs():
    rep = check_cost(InPlace(), examples=50)
    fail = {r.check: r.message for r in rep.failures()}
    assert "modified its left input in place" in fail[CONTRACT]


def test_the_builtin_zncc_is_defined_on_flat_black_and_saturated_content(registry):
    from fusionstereo.matching.types import Segmentation, Support
    cost = registry.create("cost", "zncc")
    blocks = Segmentation.from_labels((np.arange(12)[:, None] // 4) * 4 + np.arange(16)[None, :] // 4)
    for level in (0.0, 0.4, 1.0):
        flat = np.full((12, 16), level, np.float32)
        for sup in (Support("pixels", radius=2), Support("segments", segmentation=blocks)):
            v = np.asarray(cost.score(flat, flat, (0, 3), sup).values)
            assert np.isfinite(v[0]).all() and np.allclose(v[0], 0.5)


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


@pytest.mark.parametrize("name", ["radiometric-36", "consensus-27", "fusion-texture", "fusion-confidence"])
def test_builtin_rulebases_pass(registry, name):
    assert check_rulebase(registry.create("rulebase", name), examples=10).passed


@pytest.mark.parametrize("name", ["full-factorial", "taguchi", "ccd", "box-behnken", "lhs"])
def test_builtin_designs_pass(registry, name):
    params = {"array": "L9"} if name == "taguchi" else {}
    report = check_design(registry.create("design", name, params), examples=5)
    assert report.passed, str(report)


def test_the_builtin_equaliser_passes(registry):
    report = check_equaliser(registry.create("equaliser", "defocus"), examples=10)
    assert report.passed, str(report)


class OverwritingEqualiser(Equaliser):
    """Equalises by writing over its inputs: what the check catches."""
    name = "overwriting"

    def equalise(self, left, right):
        right[...] = left
        return left, right


class DoublesEqualiser(Equaliser):
    """Returns float64 views: the costs expect float32."""
    name = "doubles"

    def equalise(self, left, right):
        return left.astype(np.float64), right.astype(np.float64)


def test_kit_catches_an_equaliser_that_breaks_its_contract():
    fail = {r.check: r.message for r in check_equaliser(OverwritingEqualiser(), examples=3).failures()}
    assert "changed its input views" in fail["contract (shapes, range, inputs kept, the same twice)"]
    fail = {r.check: r.message for r in check_equaliser(DoublesEqualiser(), examples=3).failures()}
    assert "dtype float64" in fail["contract (shapes, range, inputs kept, the same twice)"]


def test_plugins_check_says_when_a_kind_has_no_check():
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "fusionstereo.cli", "plugins", "--check", "sgm"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "no contract check for kind selector"


def test_plugins_check_cli_table(tmp_path):
    """The checks' table; and nothing written in the working directory (hypothesis keeps
    its .hypothesis/ folder elsewhere for the run)."""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-m", "fusionstereo.cli", "plugins", "--check", "--kind", "cost",
                          "--examples", "10"], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = [l for l in out.stdout.splitlines() if l.startswith(("PASS", "FAIL"))]
    assert len(lines) >= 9 * 3 and all(l.startswith("PASS") for l in lines)
    assert any("census" in l and "invariance: monotonic" in l for l in lines)
    assert list(tmp_path.iterdir()) == []


def test_every_name_the_docs_give_the_kit_is_exported():
    """docs/testing.md's tables and every `from fusionstereo.testing import` of the docs name
    only what the package exports."""
    import re
    from pathlib import Path

    import fusionstereo.testing as kit
    root = Path(__file__).resolve().parents[1]
    page = (root / "docs" / "testing.md").read_text()
    named = set(re.findall(r"^\| `(\w+)", page, re.M))
    named |= {n for m in re.findall(r"`(\w+)\(", page) for n in [m] if m.startswith(("check_", "plugin_"))}
    for doc in [root / "README.md", *(root / "docs").glob("*.md")]:
        for names in re.findall(r"from fusionstereo\.testing import ([\w, ]+)", doc.read_text()):
            named |= {n.strip() for n in names.split(",") if n.strip()}
    assert {"stereo_pairs", "stereo_pairs_with_patches", "radiometric_transforms", "supports",
            "textured_images", "PATCHES", "check_cost"} <= named
    missing = sorted(n for n in named if n not in kit.__all__ or not hasattr(kit, n))
    assert not missing, f"the docs name what fusionstereo.testing does not export: {missing}"


def test_supports_draw_every_mode_for_the_shape():
    from hypothesis import given, settings

    from fusionstereo.testing import supports
    seen = set()

    @settings(max_examples=40, deadline=None, derandomize=True, database=None)
    @given(supports((20, 30)))
    def draw(sup):
        if sup.segmentation is not None:
            assert sup.segmentation.labels.shape == (20, 30)
        seen.add((sup.mode, sup.segmentation is not None))

    draw()
    assert seen == {("segments", True), ("pixels", False), ("pixels", True)}
