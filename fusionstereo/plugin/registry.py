"""Plugin manager: entry-point discovery, lookup by (kind, name), instantiation with checks.

Discovery is lazy and cached: the first lookup loads every module registered in the
``fusionstereo`` entry-point group. Each plugin module is registered on its own, and each of
its hooks is called on its own: a module that fails to import, a hook with a wrong argument
name or an unknown hook name, a hook that raises, and a class with no name or with a name
already taken are each reported as one line on stderr (once per process) naming the
distribution, its version, the entry point and the cause; everything else keeps working.
``Registry.failures()`` lists them (``fusionstereo plugins --json`` shows them with status
"error", ``plugins --check`` exits non-zero), and a lookup that finds nothing names them.

Environment:
  FUSIONSTEREO_PLUGINS  comma-separated distribution names; only these load (unset: all).
  FUSIONSTEREO_TRACE    when set to a non-empty value other than 0, hook calls go to stderr.
"""
from __future__ import annotations

import inspect
import os
import sys
from dataclasses import dataclass
from importlib import metadata
from types import ModuleType
from typing import Any

import pluggy

from . import hookspecs
from .errors import ParameterError, PluginNotFound, one_line
from .params import Param, did_you_mean, resolve

GROUP = "fusionstereo"

# kind -> hook name; the order is the order `fusionstereo plugins` lists them in.
KINDS = {
    "cost": "register_costs",
    "segmenter": "register_segmenters",
    "equaliser": "register_equalisers",
    "rulebase": "register_rulebases",
    "fuser": "register_fusers",
    "selector": "register_selectors",
    "refiner": "register_refiners",
    "matcher": "register_matchers",
    "dataset": "register_datasets",
    "condition": "register_conditions",
    "design": "register_designs",
    "analysis": "register_analyses",
    "executor": "register_executors",
}


@dataclass
class PluginInfo:
    kind: str
    name: str
    obj: Any
    distribution: str
    version: str
    module: str

    @property
    def summary(self) -> str:
        doc = getattr(self.obj, "summary", None) or (self.obj.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else ""

    @property
    def parameters(self) -> dict[str, Param]:
        return dict(getattr(self.obj, "parameters", {}) or {})

    def describe(self) -> dict:
        out = {
            "kind": self.kind,
            "name": self.name,
            "summary": self.summary,
            "parameters": {k: p.describe() for k, p in self.parameters.items()},
            "distribution": self.distribution,
            "version": self.version,
            "module": self.module,
        }
        inv = getattr(self.obj, "invariances", None)
        if inv is not None:
            out["invariances"] = sorted(inv)
        return out


@dataclass(frozen=True)
class PluginFailure:
    """A plugin module, hook or class that could not be registered, and why."""

    distribution: str
    version: str
    entry_point: str       # "name = module" for an entry point, the module's name otherwise
    cause: str
    kind: str | None = None   # the kind whose hook failed, when it was a hook
    name: str | None = None   # the plugin's name, when one was given

    def line(self) -> str:
        return (f"fusionstereo: plugin {self.entry_point} from {self.distribution} "
                f"{self.version}: {self.cause}; skipped")

    def describe(self) -> dict:
        return {"status": "error", "error": self.cause, "kind": self.kind, "name": self.name,
                "distribution": self.distribution, "version": self.version,
                "entry_point": self.entry_point}


_REPORTED: set[str] = set()        # lines already printed by this process


def _report(failure: PluginFailure) -> None:
    line = failure.line()
    if line in _REPORTED:
        return
    _REPORTED.add(line)
    sys.stdout.flush()      # so that the line does not land inside buffered output
    print(line, file=sys.stderr, flush=True)


HOOKS = {hook: kind for kind, hook in KINDS.items()}


class Registry:
    """All plugins known to one plugin manager."""

    def __init__(self, load_entry_points: bool = True):
        self.pm = pluggy.PluginManager(GROUP)
        self.pm.add_hookspecs(hookspecs)
        self._origin: dict[str, tuple[str, str, str]] = {}   # plugin name -> dist, version, ep
        self._plugins: dict[str, dict[str, PluginInfo]] | None = None
        self._load_failures: list[PluginFailure] = []
        self._hook_failures: list[PluginFailure] = []
        self._tracing = os.environ.get("FUSIONSTEREO_TRACE", "0") not in ("", "0")
        if self._tracing:
            self.pm.trace.root.setwriter(sys.stderr.write)
            self.pm.enable_tracing()
        if load_entry_points:
            self._load_entry_points()

    def _load_entry_points(self) -> None:
        only = os.environ.get("FUSIONSTEREO_PLUGINS")
        allowed = {s.strip() for s in only.split(",") if s.strip()} if only else None
        # a distribution's name and version parse its whole METADATA file on every read
        # (two parses per entry point, most of the registry's start-up): once a distribution
        origins: dict[int, tuple[str, str]] = {}
        for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: e.name):
            if ep.dist is None:
                dist, version = "unknown", "?"
            else:
                if id(ep.dist) not in origins:
                    origins[id(ep.dist)] = (ep.dist.name, ep.dist.version)
                dist, version = origins[id(ep.dist)]
            if allowed is not None and dist not in allowed:
                continue
            label = f"{ep.name} = {ep.value}"
            try:
                module = ep.load()
            except Exception as exc:  # a broken plugin must not take the others down
                self._fail(PluginFailure(dist, version, label, one_line(
                    f"failed to import: {type(exc).__name__}: {exc}")))
                continue
            self.register_module(module, name=f"{dist}:{ep.name}", distribution=dist,
                                 version=version, entry_point=label)

    def _fail(self, failure: PluginFailure, during_collect: bool = False) -> None:
        (self._hook_failures if during_collect else self._load_failures).append(failure)
        _report(failure)

    def register_module(self, module: ModuleType | object, name: str | None = None,
                        distribution: str = "local", version: str = "0",
                        entry_point: str | None = None) -> bool:
        """Register a module (or object) implementing hooks, as an entry point would.

        Returns False (after reporting why, see :meth:`failures`) when it is refused: a hook
        whose arguments are not the hookspec's. Hooks with unknown names are reported and
        left out; the module's other hooks register.
        """
        name = name or getattr(module, "__name__", repr(module))
        label = entry_point or name
        if self.pm.get_plugin(name) is not None:
            return True
        for attr in dir(module):
            if self.pm.parse_hookimpl_opts(module, attr) is None or attr in HOOKS:
                continue
            self._fail(PluginFailure(
                distribution, version, label,
                f"unknown hook {attr!r}{did_you_mean(attr, list(HOOKS))}; hooks: "
                f"{', '.join(HOOKS)}"))
        for hook in HOOKS:
            fn = getattr(module, hook, None)
            if fn is None or self.pm.parse_hookimpl_opts(module, hook) is None:
                continue
            try:
                params = inspect.signature(fn).parameters.values()
            except (TypeError, ValueError):
                continue
            # as pluggy reads a hookimpl: its arguments without defaults must be the spec's
            args = [q.name for q in params if q.default is q.empty
                    and q.kind in (q.POSITIONAL_ONLY, q.POSITIONAL_OR_KEYWORD)]
            if set(args) - {"register"}:
                self._fail(PluginFailure(
                    distribution, version, label,
                    f"hook {hook}({', '.join(args)}) must take exactly one argument named "
                    f"'register'", kind=HOOKS[hook]))
                return False
        try:
            self.pm.register(module, name=name)
        except Exception as exc:  # pluggy's own validation, worded as ours
            if self.pm.get_plugin(name) is not None:
                self.pm.unregister(name=name)
            self._fail(PluginFailure(distribution, version, label,
                                     one_line(f"{type(exc).__name__}: {exc}")))
            return False
        self._origin[name] = (distribution, version, label)
        self._plugins = None
        return True

    def failures(self) -> list[PluginFailure]:
        """Every plugin module, hook or class that could not be registered, in order."""
        self._collect()
        return [*self._load_failures, *self._hook_failures]

    def _collect(self) -> dict[str, dict[str, PluginInfo]]:
        if self._plugins is not None:
            return self._plugins
        found: dict[str, dict[str, PluginInfo]] = {k: {} for k in KINDS}
        self._hook_failures = []
        for kind, hook_name in KINDS.items():
            caller = getattr(self.pm.hook, hook_name)
            # Implementations are called one by one (oldest first), so that each registration
            # is attributed to its distribution and a hook that raises loses only its own.
            for impl in caller.get_hookimpls():
                self._call_hook(kind, hook_name, impl, found)
        self._plugins = found
        return found

    def _call_hook(self, kind, hook_name, impl, found) -> None:
        dist, version, label = self._origin.get(impl.plugin_name, ("local", "0", impl.plugin_name))
        module = getattr(impl.plugin, "__name__", impl.plugin_name)
        mine: dict[str, PluginInfo] = {}

        def fail(cause, pname=None):
            self._fail(PluginFailure(dist, version, label, cause, kind, pname), during_collect=True)

        def register(obj):
            pname = getattr(obj, "name", None)
            if not isinstance(pname, str) or not pname:
                what = getattr(obj, "__qualname__", type(obj).__name__)
                fail(f"{hook_name} registered {what}, which has no `name` (a non-empty str)")
                return
            prev = found[kind].get(pname) or mine.get(pname)
            if prev is not None:
                fail(f"{kind} {pname!r} is already registered by {prev.distribution} "
                     f"({prev.module}); keeping the first", pname)
                return
            mine[pname] = PluginInfo(kind, pname, obj, dist, version, module)

        if self._tracing:
            sys.stderr.write(f"fusionstereo: {hook_name}(register) in {impl.plugin_name}\n")
        try:
            impl.function(register=register)
        except Exception as exc:  # a hook that raises loses its own registrations only
            fail(f"{hook_name} raised {type(exc).__name__}: {exc}")
            return
        found[kind].update(mine)

    # -- lookup ------------------------------------------------------------------------
    def kinds(self) -> list[str]:
        return list(KINDS)

    def names(self, kind: str) -> list[str]:
        return sorted(self._collect()[self._check_kind(kind)])

    def all(self, kind: str | None = None) -> list[PluginInfo]:
        plugins = self._collect()
        kinds = [self._check_kind(kind)] if kind else list(KINDS)
        return [plugins[k][n] for k in kinds for n in sorted(plugins[k])]

    def _check_kind(self, kind: str) -> str:
        if kind not in KINDS:
            raise PluginNotFound(
                f"unknown plugin kind {kind!r}{did_you_mean(kind, list(KINDS))};"
                f" kinds: {', '.join(KINDS)}")
        return kind

    def info(self, kind: str, name: str) -> PluginInfo:
        plugins = self._collect()[self._check_kind(kind)]
        if name not in plugins:
            known = ", ".join(sorted(plugins)) or "none"
            raise PluginNotFound(
                f"unknown {kind} {name!r}{did_you_mean(name, list(plugins))}; known {plural(kind)}:"
                f" {known}; {self._why_missing(kind)}")
        return plugins[name]

    def _why_missing(self, kind: str) -> str:
        """The end of a lookup error: the entry points that failed to import (any of them may
        have been the one), and this kind's failed hooks; else the question of installing."""
        broken = [f for f in self.failures() if f.kind in (None, kind)]
        if not broken:
            return "is the plugin that provides it installed?"
        return "; ".join(f"entry point {f.entry_point} of {f.distribution} {f.version} {f.cause}"
                         if f.cause.startswith("failed to import") else
                         f"{f.entry_point} of {f.distribution} {f.version}: {f.cause}"
                         for f in broken)

    def get(self, kind: str, name: str) -> Any:
        return self.info(kind, name).obj

    def resolve(self, kind: str, name: str, params: dict | None = None,
                where: str | None = None) -> tuple[PluginInfo, dict]:
        """Validate ``params`` for plugin (kind, name) without instantiating it.

        Returns the plugin's info and its parameter values with defaults filled in. Checks
        each declared parameter, then the plugin's own rules across parameters
        (``validate_params``). Raises PluginNotFound or ParameterError naming ``where``.
        """
        try:
            info = self.info(kind, name)
        except PluginNotFound as exc:
            if where is None:
                raise
            raise PluginNotFound(f"{where}: {exc}") from None
        where = where or f"{kind} {name!r}"
        if not isinstance(params or {}, dict):
            raise ParameterError(f"{where}: parameters must be a table, got {params!r}")
        values = resolve(info.parameters, dict(params or {}), where)
        rules = getattr(info.obj, "validate_params", None)
        if rules is not None:
            rules(values, where, self)
        return info, values

    def create(self, kind: str, name: str, params: dict | None = None, where: str | None = None):
        """Instantiate plugin (kind, name) with validated ``params`` (defaults filled in)."""
        info, values = self.resolve(kind, name, params, where)
        obj = info.obj
        return obj(**values) if isinstance(obj, type) else obj

    def create_from_table(self, kind: str, table, where: str):
        """Instantiate the plugin a stage table names: ``"name"`` or ``{plugin = "name", ...}``."""
        name, params = split_table(table, where)
        return self.create(kind, name, params, where)


def plural(kind: str) -> str:
    """'analysis' -> 'analyses', 'cost' -> 'costs'."""
    return kind[:-2] + "es" if kind.endswith("is") else kind + "s"


def split_table(table, where: str) -> tuple[str, dict]:
    """A stage table (``"name"`` or ``{plugin = "name", parameter = value, ...}``) -> (name,
    parameters)."""
    if isinstance(table, str):
        return table, {}
    if not isinstance(table, dict):
        raise ParameterError(f"{where}: expected a table with 'plugin', got {table!r}")
    params = dict(table)
    name = params.pop("plugin", None)
    if not isinstance(name, str):
        raise ParameterError(f"{where}: missing 'plugin' (the plugin's name)")
    return name, params


_registry: Registry | None = None


def get_registry() -> Registry:
    """The process-wide registry, built on first use."""
    global _registry
    if _registry is None:
        _registry = Registry()
    return _registry


def reset_registry() -> None:
    """Forget the process-wide registry (tests, or after installing a plugin)."""
    global _registry
    _registry = None
