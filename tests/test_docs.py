"""The docs hold: every hook documented and exercised, every python block run, included files shown as they are."""
import inspect
import re
from pathlib import Path

import pytest

from fusionstereo.plugin import hookspecs
from fusionstereo.plugin.registry import KINDS

from fixtures import synthetic_pair

ROOT = Path(__file__).resolve().parents[1]


def hooks():
    return [n for n, f in inspect.getmembers(hookspecs, inspect.isfunction) if n.startswith("register_")]


def test_every_hook_has_a_section_with_its_signature_and_an_example():
    text = (ROOT / "docs" / "hooks.md").read_text()
    for name in hooks():
        m = re.search(rf"^### {name}\(register\)$(.*?)(?=^### |\Z)", text, re.M | re.S)
        assert m, f"docs/hooks.md has no section '### {name}(register)'"
        assert f"def {name}(register):" in m.group(1), f"the {name} section has no example"


def test_every_hook_is_called_by_the_registry_and_tested(registry):
    """Each hook's plugins reach the tests: some test uses one of them by name."""
    assert sorted(KINDS.values()) == sorted(hooks())
    tests = "\n".join(p.read_text() for p in (ROOT / "tests").glob("test_*.py"))
    for kind, hook in KINDS.items():
        names = registry.names(kind)
        assert names, f"{hook}: no plugin registers through it"
        assert any(f'"{n}"' in tests for n in names), f"no test uses a {kind} plugin: {hook} is untested"


# -- the code blocks of README.md and docs/*.md ----------------------------------------------
BLOCK = re.compile(r"^```python([^\n]*)\n(.*?)^```$", re.M | re.S)
INCLUDE = re.compile(r"^<!-- file: (\S+) -->\n```python\n(.*?)^```$", re.M | re.S)


def doc_files():
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def blocks(path):
    """(tag, code, line) of each ```python block; tag 'fragment' marks a part, not a program."""
    text = path.read_text()
    return [(m.group(1).strip(), m.group(2), text.count("\n", 0, m.start()) + 1)
            for m in BLOCK.finditer(text)]


@pytest.mark.parametrize("path", [p for p in doc_files() if blocks(p)], ids=lambda p: p.name)
def test_every_python_block_of_the_docs_runs(path, tmp_path, monkeypatch):
    """Blocks run in order in one namespace per file, from a folder that sees the repository's
    data and configs as a reader's checkout does, so outputs land in tmp_path."""
    found = blocks(path)
    for name in ("tests", "configs", "studies", "docs"):
        (tmp_path / name).symlink_to(ROOT / name)
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": f"doc_{path.stem}"}
    for tag, code, line in found:
        assert tag in ("", "fragment"), f"{path.name}:{line}: unknown block tag {tag!r}"
        compiled = compile(code, f"{path.name}:{line}", "exec")
        if tag == "":
            exec(compiled, namespace)


def test_included_files_are_shown_as_they_are():
    """A block after <!-- file: PATH --> is that file, character for character."""
    shown = 0
    for path in doc_files():
        for m in INCLUDE.finditer(path.read_text()):
            assert m.group(2) == (ROOT / m.group(1)).read_text(), (
                f"{path.name}: the block of {m.group(1)} differs from the file")
            shown += 1
    assert shown >= 1


def test_the_zero_mean_sad_example_registers_passes_the_kit_and_matches():
    import importlib.util

    import numpy as np

    from fusionstereo.plugin.registry import Registry
    from fusionstereo.testing import check_cost
    registry = Registry()       # its own: the session's registry stays as installed
    spec = importlib.util.spec_from_file_location("zsad_example", ROOT / "docs/examples/zsad.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert registry.register_module(module, name="zsad-example")
    assert "zsad" in registry.names("cost")
    report = check_cost(registry.create("cost", "zsad", {"scale": 0.1}), examples=60)
    assert report.passed, str(report)
    assert "invariance: bias" in [r.check for r in report.results]
    # bias-invariant where plain SAD is not: one view brightened by 0.2
    from fusionstereo import Segmentation, Support
    pair = synthetic_pair(48, 32, 5, seed=3)
    sup = Support("segments", segmentation=Segmentation.from_labels(
        (np.arange(32)[:, None] // 8) * 6 + np.arange(48)[None, :] // 8))
    assert pair.right.max() <= 0.85
    brighter = (pair.right + 0.15).astype(np.float32)
    for name, changed in (("zsad", False), ("sad", True)):
        cost = registry.create("cost", name)
        a = cost.score(pair.left, pair.right, (0, 5), sup).values
        b = cost.score(pair.left, brighter, (0, 5), sup).values
        assert (np.nanmax(np.abs(a - b)) > 0.05) == changed, name


# -- docs/index.md: one path through every doc ------------------------------------------------
LINK = re.compile(r"\]\(([^)#\s]+)(#[^)\s]*)?\)")


def test_every_doc_is_linked_from_the_index_and_every_link_resolves():
    index = ROOT / "docs" / "index.md"
    links = LINK.findall(index.read_text())
    targets = {(index.parent / path).resolve() for path, _ in links}
    for path, _ in links:
        assert (index.parent / path).exists(), f"docs/index.md links {path}, which does not exist"
    for doc in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]:
        if doc != index:
            assert doc.resolve() in targets, f"docs/index.md does not link {doc.relative_to(ROOT)}"


def test_the_index_is_one_numbered_path_naming_each_doc_once():
    """Each entry 1, 2, 3 ... in order opens with the link to its doc; no doc opens two."""
    entries = re.findall(r"^(\d+)\. \[[^\]]+\]\(([^)#\s]+)\)", (ROOT / "docs" / "index.md").read_text(),
                         re.M)
    assert [int(n) for n, _ in entries] == list(range(1, len(entries) + 1)), "the entries skip a number"
    docs = [(ROOT / "docs" / path).resolve() for _, path in entries]
    twice = {d.name for d in docs if docs.count(d) > 1}
    assert not twice, f"docs/index.md has more than one entry for {sorted(twice)}"
    for doc in [ROOT / "README.md", ROOT / "CONTRIBUTING.md", ROOT / "benchmarks" / "README.md",
                *(ROOT / "docs").glob("*.md")]:
        if doc.name != "index.md" or doc.parent.name != "docs":
            assert doc.resolve() in docs, f"docs/index.md has no entry for {doc.relative_to(ROOT)}"


def test_the_index_links_each_kind_contract_in_the_hooks_doc():
    text = (ROOT / "docs" / "index.md").read_text()
    for name in hooks():
        assert f"(hooks.md#{name}register)" in text, f"docs/index.md does not link the {name} section"
