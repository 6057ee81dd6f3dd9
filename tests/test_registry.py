import json
import re
import subprocess
import sys
from importlib import metadata

import pytest

import fusionstereo
from fusionstereo.plugin import registry as regmod
from fusionstereo.plugin.errors import ParameterError, PluginNotFound
from fusionstereo.plugin.registry import KINDS, Registry

BUILTINS = {
    "cost": {"ncc", "zncc", "nmi", "gradient-sad", "sad", "ssd", "census", "rank", "bt"},
    "segmenter": {"slic", "felzenszwalb", "quickshift", "grid"},
    "fuser": {"mix", "weighted-sum"},
    "selector": {"argmax", "fuzzy", "sgm"},
    "rulebase": {"radiometric-36", "consensus-27"},
    "condition": {"exposure", "illumination", "relight", "vignetting", "noise", "response-curve",
                  "compose", "level"},
    "design": {"full-factorial", "taguchi", "ccd", "box-behnken", "lhs"},
    "analysis": {"taguchi-sn", "main-effects", "rsm", "desirability", "validation"},
    "refiner": {"lr-check", "median", "hole-fill", "weighted-median", "plane-fit"},
    "matcher": {"fusion", "opencv-sgbm", "opencv-bm"},
    "dataset": {"motorcycle", "middlebury", "synthetic"},
}


def test_every_builtin_comes_through_entry_points(registry):
    eps = {ep.value for ep in metadata.entry_points(group="fusionstereo")}
    assert all(v.startswith("fusionstereo_plugins.") for v in eps)
    for kind, names in BUILTINS.items():
        infos = {i.name: i for i in registry.all(kind)}
        assert names <= set(infos), (kind, names - set(infos))
        for name in names:
            assert infos[name].distribution == "fusionstereo"
            assert infos[name].module.startswith("fusionstereo_plugins")


def test_core_never_imports_plugins():
    import pathlib
    core = pathlib.Path(fusionstereo.__file__).parent
    for path in core.rglob("*.py"):
        assert "fusionstereo_plugins" not in path.read_text(), path


def test_one_hookspec_per_kind_documented():
    from fusionstereo.plugin import hookspecs
    for kind, hook in KINDS.items():
        fn = getattr(hookspecs, hook)
        assert fn.__doc__ and fn.__doc__.strip(), hook


def test_unknown_name_lists_known_and_suggests(registry):
    with pytest.raises(PluginNotFound) as e:
        registry.info("cost", "censsus")
    msg = str(e.value)
    assert "cost" in msg and "'census'" in msg and "did you mean" in msg
    assert "ncc" in msg and "installed" in msg


def test_unknown_kind(registry):
    with pytest.raises(PluginNotFound, match="kinds:"):
        registry.names("costs")


def test_unknown_and_mistyped_parameters(registry):
    with pytest.raises(ParameterError, match=r"unknown parameter 'bin'.*did you mean 'bins'.*valid parameters: binning, bins"):
        registry.create("cost", "nmi", {"bin": 16})
    with pytest.raises(ParameterError, match=r"nmi.*bins: expected int, got str"):
        registry.create("cost", "nmi", {"bins": "many"})
    with pytest.raises(ParameterError, match="below the minimum"):
        registry.create("segmenter", "slic", {"n_segments": 0})


class _FakeDist:
    name = "broken-plugin"
    version = "9.9"


class _FakeEP:
    name = "broken"
    value = "broken_module_that_does_not_exist"
    dist = _FakeDist()

    def load(self):
        raise ImportError("No module named 'broken_module_that_does_not_exist'")


def test_broken_plugin_warns_and_others_load(monkeypatch):
    real = metadata.entry_points

    def fake(group=None):
        return list(real(group=group)) + [_FakeEP()]

    monkeypatch.setattr(regmod.metadata, "entry_points", fake)
    with pytest.warns(RuntimeWarning, match=r"broken-plugin 9\.9 failed to load: ImportError"):
        reg = Registry()
    assert "census" in reg.names("cost")


def test_environment_restricts_distributions(monkeypatch):
    monkeypatch.setenv("FUSIONSTEREO_PLUGINS", "some-other-dist")
    reg = Registry()
    assert reg.names("cost") == []
    monkeypatch.setenv("FUSIONSTEREO_PLUGINS", "fusionstereo")
    assert "ncc" in Registry().names("cost")


def test_trace_goes_to_stderr():
    code = "from fusionstereo.plugin.registry import Registry; Registry().names('cost')"
    env = dict(__import__("os").environ, FUSIONSTEREO_TRACE="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0
    assert "register_costs" in out.stderr


def test_local_module_registers_like_an_entry_point():
    import types

    from fusionstereo.kinds.cost import Cost
    mod = types.ModuleType("my_plugin")

    class Zero(Cost):
        name = "zero"
        summary = "always zero"

    @fusionstereo.hookimpl
    def register_costs(register):
        register(Zero)

    mod.register_costs = register_costs
    reg = Registry(load_entry_points=False)
    reg.register_module(mod, distribution="my-dist", version="1.0")
    info = reg.info("cost", "zero")
    assert (info.distribution, info.version, info.summary) == ("my-dist", "1.0", "always zero")


def test_duplicate_name_warns_and_keeps_first():
    import types

    from fusionstereo.kinds.cost import Cost

    def make(label):
        mod = types.ModuleType(label)

        class C(Cost):
            name = "dup"
            summary = label

        @fusionstereo.hookimpl
        def register_costs(register):
            register(C)

        mod.register_costs = register_costs
        return mod

    reg = Registry(load_entry_points=False)
    reg.register_module(make("first"))
    reg.register_module(make("second"))
    with pytest.warns(RuntimeWarning, match="already registered"):
        assert reg.info("cost", "dup").summary == "first"


def test_describe_has_parameters_and_invariances(registry):
    d = registry.info("cost", "zncc").describe()
    assert d["invariances"] == ["bias", "gain"]
    d = registry.info("cost", "nmi").describe()
    assert d["parameters"]["bins"] == {"type": "int", "default": 32, "doc": d["parameters"]["bins"]["doc"],
                                       "min": 2, "max": 256}
    json.dumps(registry.info("matcher", "fusion").describe(), default=str)


def test_core_names_no_method_specific_cost():
    """The paper's method is a plugin set: no code (outside docstrings/comments) in the core
    names its costs."""
    import ast
    import pathlib
    core = pathlib.Path(fusionstereo.__file__).parent
    for path in core.rglob("*.py"):
        tree = ast.parse(path.read_text())
        docstrings = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)):
                if node.body and isinstance(node.body[0], ast.Expr) and isinstance(
                        getattr(node.body[0], "value", None), ast.Constant):
                    docstrings.add(id(node.body[0].value))
        for node in ast.walk(tree):
            text = None
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
                text = node.value
            elif isinstance(node, ast.Name):
                text = node.id
            elif isinstance(node, ast.Attribute):
                text = node.attr
            # as a word, so that e.g. np.nanmin does not count
            if text and re.search(r"(?<![a-z])(z?ncc|nmi)(?![a-z])", text.lower()):
                raise AssertionError((path, text))
