import json
import re
import subprocess
import sys
from importlib import metadata

import pytest

import fusionstereo
from fusionstereo.plugin import registry as regmod
from fusionstereo.plugin.errors import ParameterError, PluginNotFound
from fusionstereo.kinds.cost import Cost
from fusionstereo.kinds.segmenter import Segmenter
from fusionstereo.plugin.registry import KINDS, Registry
from fusionstereo.testing import plugin_module

BUILTINS = {
    "cost": {"ncc", "zncc", "nmi", "gradient-sad", "sad", "ssd", "census", "rank", "bt"},
    "segmenter": {"slic", "felzenszwalb", "quickshift", "grid"},
    "fuser": {"mix", "weighted-sum"},
    "selector": {"argmax", "fuzzy", "sgm"},
    "rulebase": {"radiometric-36", "consensus-27"},
    "condition": {"exposure", "illumination", "relight", "vignetting", "noise", "response-curve",
                  "compose", "level"},
    "design": {"full-factorial", "taguchi", "ccd", "box-behnken", "lhs", "optuna", "steepest"},
    "analysis": {"taguchi-sn", "main-effects", "rsm", "desirability", "validation", "steepest-ascent"},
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


def test_a_parameter_of_two_shapes_names_both(registry):
    """The matcher's equaliser is a table or a list of tables: its type says so in the
    parameter table, and a value of neither shape is refused naming both."""
    p = registry.info("matcher", "fusion").parameters["equaliser"]
    assert p.describe()["type"] == "table or list"
    assert p.validate(({"plugin": "denoise"},), "m.equaliser") == [{"plugin": "denoise"}]
    assert p.validate({"plugin": "denoise"}, "m.equaliser") == {"plugin": "denoise"}
    with pytest.raises(ParameterError, match=r"m.equaliser: expected table or list, got str"):
        p.validate("denoise", "m.equaliser")


class _FakeDist:
    name = "broken-plugin"
    version = "9.9"


class _FakeEP:
    name = "broken"
    value = "broken_module_that_does_not_exist"
    dist = _FakeDist()

    def load(self):
        raise ImportError("No module named 'broken_module_that_does_not_exist'")


def test_broken_plugin_is_one_line_on_stderr_and_others_load(monkeypatch, capsys):
    real = metadata.entry_points

    def fake(group=None):
        return list(real(group=group)) + [_FakeEP()]

    monkeypatch.setattr(regmod.metadata, "entry_points", fake)
    monkeypatch.setattr(regmod, "_REPORTED", set())
    reg = Registry()
    assert "census" in reg.names("cost")
    Registry().names("cost")                      # a second registry: no second line
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    line = err[0]
    assert "broken = broken_module_that_does_not_exist" in line       # the entry point
    assert "broken-plugin 9.9" in line                                # distribution, version
    assert "ImportError: No module named" in line                     # the cause
    assert "registry.py" not in line
    (f,) = reg.failures()
    assert f.describe()["status"] == "error"


def _install(folder, dist_name, version, entry_point, module, source):
    """A distribution in ``folder`` as pip lays one out: its module, and a dist-info naming
    ``entry_point = module`` in the fusionstereo group."""
    (folder / f"{module}.py").write_text(source)
    dist = folder / f"{dist_name.replace('-', '_')}-{version}.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {dist_name}\nVersion: {version}\n")
    (dist / "entry_points.txt").write_text(f"[fusionstereo]\n{entry_point} = {module}\n")


def test_lookup_names_the_entry_point_that_failed_to_import(tmp_path, monkeypatch):
    """A distribution whose entry point raises on import: looking up its plugin says, on one
    line, which entry point of which distribution failed and with what error."""
    _install(tmp_path, "half-installed", "1.2", "mycost", "needs_missing",
             "import fusionstereo_missing_dependency  # not installed\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(regmod, "_REPORTED", set())
    reg = Registry()
    assert "census" in reg.names("cost")                  # the others loaded
    with pytest.raises(PluginNotFound) as e:
        reg.info("cost", "mycost")
    msg = str(e.value)
    assert "\n" not in msg
    assert "entry point mycost = needs_missing of half-installed 1.2" in msg
    assert "ModuleNotFoundError: No module named 'fusionstereo_missing_dependency'" in msg
    assert "installed?" not in msg                        # the cause is known: no guess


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


def test_duplicate_name_is_reported_and_keeps_first(capsys, monkeypatch):
    monkeypatch.setattr(regmod, "_REPORTED", set())
    first = type("C1", (Cost,), {"name": "dup", "summary": "first"})
    second = type("C2", (Cost,), {"name": "dup", "summary": "second"})
    reg = Registry(load_entry_points=False)
    reg.register_module(plugin_module("first", register_costs=[first]), distribution="a")
    reg.register_module(plugin_module("second", register_costs=[second]), distribution="b")
    assert reg.info("cost", "dup").summary == "first"
    (f,) = reg.failures()
    assert "already registered by a" in f.cause and f.distribution == "b" and f.name == "dup"
    assert capsys.readouterr().err.count("already registered") == 1


# -- isolation: each way a plugin breaks, registered as an entry point would be ----------------
class Good(Cost):
    name = "good"
    summary = "always 1"


class Other(Segmenter):
    name = "other-seg"
    summary = "one segment"


def _host(*modules):
    """A registry with the given plugin modules, and a good one beside them."""
    reg = Registry(load_entry_points=False)
    reg.register_module(plugin_module("good_plugin", register_costs=[Good],
                                      register_segmenters=[Other]), distribution="good-dist")
    for i, mod in enumerate(modules):
        reg.register_module(mod, distribution=f"bad-dist-{i}", version="2.1",
                            entry_point=f"bad = {mod.__name__}")
    return reg


def _still_works(reg):
    assert reg.names("cost") == ["good"]
    assert reg.names("segmenter") == ["other-seg"]
    assert reg.info("cost", "good").summary == "always 1"


def _one_line(capsys, *needles):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], (n, err[0])
    assert "bad-dist-0 2.1" in err[0] and "bad = " in err[0]
    return err[0]


@pytest.fixture
def fresh_reports(monkeypatch):
    monkeypatch.setattr(regmod, "_REPORTED", set())


def test_hook_with_wrong_argument_name(capsys, fresh_reports):
    def register_costs(reg):
        reg(Good)
    mod = plugin_module("wrong_arg", register_costs=register_costs)
    reg = _host(mod)
    _still_works(reg)
    _one_line(capsys, "register_costs(reg)", "'register'")
    assert len(reg.failures()) == 1


def test_misspelt_hook_is_reported_not_silent(capsys, fresh_reports):
    mod = plugin_module("misspelt", register_cost=[type("X", (Cost,), {"name": "x"})])
    reg = _host(mod)
    _still_works(reg)
    _one_line(capsys, "unknown hook 'register_cost'", "did you mean 'register_costs'")
    assert reg.failures()[0].cause.startswith("unknown hook")


def test_hook_that_raises_loses_only_its_own(capsys, fresh_reports):
    def register_segmenters(register):
        register(type("Half", (Segmenter,), {"name": "half"}))
        raise KeyError("oops")
    mod = plugin_module("raising", register_segmenters=register_segmenters)
    reg = _host(mod)
    _still_works(reg)                 # 'half' went with the hook that raised
    _one_line(capsys, "register_segmenters raised KeyError")
    (f,) = reg.failures()
    assert f.kind == "segmenter"


def test_class_without_a_name(capsys, fresh_reports):
    nameless = type("Nameless", (Cost,), {"summary": "no name"})
    named = type("Named", (Cost,), {"name": "named"})
    reg = _host(plugin_module("nameless", register_costs=[nameless, named]))
    assert reg.names("cost") == ["good", "named"]      # the hook's other class still came in
    assert reg.names("segmenter") == ["other-seg"]
    _one_line(capsys, "Nameless, which has no `name`")


def test_failures_are_printed_once_per_process(capsys, fresh_reports):
    def register_costs(register):
        raise RuntimeError("always")
    mod = plugin_module("twice", register_costs=register_costs)
    reg = _host(mod)
    reg.names("cost")
    reg._plugins = None              # collected again, as after another registration
    reg.names("cost")
    _one_line(capsys, "raised RuntimeError: always")


def test_plugins_command_shows_failures(tmp_path, monkeypatch):
    """An installed broken plugin: ``plugins --json`` lists it with its error, ``--check``
    exits non-zero, and the line reaches stderr once."""
    _install(tmp_path, "broken-dist", "0.3", "broken", "broken_hooks",
             "import fusionstereo\n@fusionstereo.hookimpl\ndef register_costs(reg):\n    pass\n")
    env = dict(__import__("os").environ, PYTHONPATH=str(tmp_path))
    cli = [sys.executable, "-m", "fusionstereo"]
    out = subprocess.run([*cli, "plugins", "--json", "--kind", "cost"], env=env,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    bad = [r for r in rows if r["status"] == "error"]
    assert len(bad) == 1 and bad[0]["distribution"] == "broken-dist" and bad[0]["version"] == "0.3"
    assert "register_costs(reg)" in bad[0]["error"]
    assert {r["name"] for r in rows if r["status"] == "ok"} >= {"census", "ncc"}
    assert out.stderr.count("broken-dist 0.3") == 1
    chk = subprocess.run([*cli, "plugins", "--check", "sad", "--examples", "3"], env=env,
                         capture_output=True, text=True)
    assert chk.returncode == 1, chk.stdout
    assert "broken-dist" in chk.stdout and "failed to load" in chk.stdout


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
