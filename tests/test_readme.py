"""README and the docs hold: every figure they cite from benchmarks/results/ is the file's,
README's test command is CI's, README stays short."""
import json
import re
from pathlib import Path

import pytest

from fixtures import benchmark_module

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "benchmarks" / "README.md"]
RESULTS = ROOT / "benchmarks" / "results"
NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
# a figure cited from a results file: `FIGURE` in [name](PATH/results/NAME.json), PATH relative
# to the doc (README: benchmarks/, docs/: ../benchmarks/, benchmarks/README.md: none)
SOURCE = re.compile(r"`([^`]+)` in \[[^\]]+\]\(((?:[^()\s]*/)?results/[^()/\s]+\.json)\)")
COMMIT = re.compile(r"[0-9a-f]{7,40}(\+dirty)?")


def table_rows(text):
    """(header cells, row cells) of every row of every markdown table in ``text``."""
    header = None
    for line in text.splitlines():
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if header is None:
            header = [c.lower() for c in cells]
        elif not all(set(c) <= set("-: ") for c in cells):
            yield header, cells


def performance_rows():
    """(figure cell, target cell, latest cell, source cell) of each row of README's table."""
    section = README.split("\n## Performance\n", 1)[1].split("\n## ", 1)[0]
    return [cells for _, cells in table_rows(section)]


def shown(number: str, value: float) -> bool:
    """Whether ``number`` is ``value`` rounded to as many decimals as it shows (a number in
    scientific notation: to as many significant digits)."""
    mantissa = number.lower().split("e")[0]
    if mantissa != number.lower():
        digits = len(mantissa.lstrip("-").replace(".", ""))
        return float(number) == float(f"{value:.{digits - 1}e}")
    decimals = len(number.split(".")[1]) if "." in number else 0
    return float(number) == round(value, decimals)


def cited(doc: Path, path: str, key: str) -> dict:
    """The figure ``key`` of the results file ``path`` (relative to ``doc``), which must exist."""
    target = (doc.parent / path).resolve()
    where = f"{doc.relative_to(ROOT)} cites {path}"
    assert target.is_file(), f"{where}, which does not exist"
    assert target.parent == RESULTS, f"{where}, outside benchmarks/results/"
    figures = json.loads(target.read_text())["figures"]
    assert key in figures, f"{where}: it has no figure {key!r} (it has {sorted(figures)})"
    return figures[key]


def check_row(where, key, fig, latest, target=None):
    """A table row's latest cell (the value, then the spread as [lo-hi]) and target cell
    against the file's figure."""
    numbers = NUMBER.findall(latest)
    assert numbers and shown(numbers[0], fig["value"]), (
        f"{where} shows {latest!r} for {key!r}; the file holds {fig['value']}")
    if "spread" in fig:
        spread = re.search(r"\[(\S+?) ?- ?(\S+)\]", latest)
        assert spread, f"{where}: {key!r} lacks the spread [lo-hi] that the file holds"
        assert shown(spread[1], fig["spread"][0]) and shown(spread[2], fig["spread"][1]), (
            f"{where}: the spread of {key!r} is {spread[0]}; the file holds {fig['spread']}")
    if target is not None and "target" in fig:
        t = NUMBER.findall(target)
        assert t and float(t[0]) == fig["target"], (
            f"{where}: the target of {key!r} is {target!r}; the file holds {fig['target']}")


def test_readme_performance_figures_are_the_benchmarks_latest_results():
    rows = performance_rows()
    assert len(rows) >= 4, "README's performance table has too few rows"
    for _, target, latest, source in rows:
        m = SOURCE.search(source)
        assert m, f"README performance row cites no `FIGURE` in [file](benchmarks/results/...): {source!r}"
        key, path = m.groups()
        fig = cited(ROOT / "README.md", path, key)
        check_row("README", key, fig, latest, target)
        # a newcomer reads the table for what holds: a missed target says so in its row
        if fig.get("met") is not None:
            assert ("MISSED" in latest) == (fig["met"] is False), (
                f"README: {key!r} is {'missed' if fig['met'] is False else 'met'} in its file; "
                f"its latest cell {latest!r} must say MISSED exactly when it is")


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_figure_a_doc_cites_is_the_results_files(doc):
    """Every citation names a figure the file holds; in a table with a ``latest`` column, the
    row shows the file's value, spread and target."""
    text = doc.read_text()
    for key, path in SOURCE.findall(text):
        cited(doc, path, " ".join(key.split()))      # a key may wrap over two lines
    for header, cells in table_rows(text):
        found = [SOURCE.search(c) for c in cells]
        found = [m for m in found if m]
        if not found or "latest" not in header:
            continue
        assert len(found) == 1, f"{doc.name}: a row cites {len(found)} figures: {cells}"
        key, path = found[0].groups()
        target = cells[header.index("target")] if "target" in header else None
        check_row(doc.relative_to(ROOT), key, cited(doc, path, key), cells[header.index("latest")], target)


def test_a_row_that_is_not_the_files_figure_is_caught():
    fig = {"value": 4.7428, "spread": [4.6959, 5.105], "target": 10}
    check_row("doc", "k", fig, "4.74 x SGBM [4.70-5.11]", "at most 10 x")
    check_row("doc", "k", {"value": 12345678.0}, "1.23e7 evaluations/s")
    for latest, target in (("4.75 x [4.70-5.11]", "at most 10"), ("4.74 x [4.69-5.11]", "at most 10"),
                           ("4.74 x", "at most 10"), ("4.74 x [4.70-5.11]", "at most 5"),
                           ("4.7428 x [4.6959-5.105]", "none")):
        with pytest.raises(AssertionError):
            check_row("doc", "k", fig, latest, target)


def test_every_benchmark_result_file_names_its_date_commit_machine_and_command():
    files = sorted(RESULTS.glob("*.json"))
    assert files
    for path in files:
        doc = json.loads(path.read_text())
        assert {"date", "commit", "machine", "command", "figures"} <= set(doc), f"{path.name}: missing fields"
        assert doc["date"] and doc["machine"] and doc["command"].startswith("python benchmarks/"), path.name
        assert doc["commit"] is None or COMMIT.fullmatch(doc["commit"]), f"{path.name}: commit {doc['commit']!r}"
        for name, fig in doc["figures"].items():
            assert isinstance(fig["value"], (int, float)) and fig["unit"], f"{path.name}: {name}"
            if "spread" in fig:
                lo, hi = fig["spread"]
                assert lo <= fig["value"] <= hi, f"{path.name}: {name} outside its own spread"
            if "target" in fig:
                at_least = fig.get("target_is") == "at least"
                assert fig["met"] == (fig["value"] >= fig["target"] if at_least
                                      else fig["value"] <= fig["target"]), f"{path.name}: {name}"


def test_readme_test_command_is_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    commands = [line.strip() for line in README.splitlines() if line.startswith("    python3 -m venv")]
    assert len(commands) == 2, "README has exactly two set-up commands"
    assert ci in commands, f"README's test command differs from .ci/run's: {ci}"


def test_readme_is_short_and_tells_no_history():
    assert len(README.splitlines()) < 200
    for diary in ("on a quiet day", "runs since", "Last runs here", "in this session"):
        assert diary not in README, diary


def test_results_name_the_commit_measured_and_none_outside_a_checkout(tmp_path, monkeypatch):
    import shutil
    import subprocess
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    record = benchmark_module("record")
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()
    got = record.commit()
    assert COMMIT.fullmatch(got) and got.split("+")[0] == head
    monkeypatch.setattr(record, "RESULTS", tmp_path / "benchmarks" / "results")
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))   # no repository above it
    assert record.commit() is None
