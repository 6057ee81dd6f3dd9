"""Every hook is documented and exercised: a new hook without both fails here."""
import inspect
import re
from pathlib import Path

from fusionstereo.plugin import hookspecs
from fusionstereo.plugin.registry import KINDS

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
