"""Plugin manager: entry-point discovery, lookup by (kind, name), instantiation with checks.

Discovery is lazy and cached: the first lookup loads every module registered in the
``fusionstereo`` entry-point group. A module that fails to import is reported as a warning
naming its distribution, and the others still load.

Environment:
  FUSIONSTEREO_PLUGINS  comma-separated distribution names; only these load (unset: all).
  FUSIONSTEREO_TRACE    when set to a non-empty value other than 0, hook calls go to stderr.
"""
from __future__ import annotations

import os
import sys
import warnings
from dataclasses import dataclass
from importlib import metadata
from types import ModuleType
from typing import Any

import pluggy

from . import hookspecs
from .errors import ParameterError, PluginNotFound
from .params import Param, did_you_mean, resolve

GROUP = "fusionstereo"

# kind -> hook name; the order is the order `fusionstereo plugins` lists them in.
KINDS = {
    "cost": "register_costs",
    "segmenter": "register_segmenters",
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


class Registry:
    """All plugins known to one plugin manager."""

    def __init__(self, load_entry_points: bool = True):
        self.pm = pluggy.PluginManager(GROUP)
        self.pm.add_hookspecs(hookspecs)
        self._dist_of: dict[str, tuple[str, str]] = {}
        self._plugins: dict[str, dict[str, PluginInfo]] | None = None
        self._tracing = os.environ.get("FUSIONSTEREO_TRACE", "0") not in ("", "0")
        if self._tracing:
            self.pm.trace.root.setwriter(sys.stderr.write)
            self.pm.enable_tracing()
        if load_entry_points:
            self._load_entry_points()

    def _load_entry_points(self) -> None:
        only = os.environ.get("FUSIONSTEREO_PLUGINS")
        allowed = {s.strip() for s in only.split(",") if s.strip()} if only else None
        for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: e.name):
            dist = ep.dist.name if ep.dist is not None else "unknown"
            version = ep.dist.version if ep.dist is not None else "?"
            if allowed is not None and dist not in allowed:
                continue
            try:
                module = ep.load()
            except Exception as exc:  # a broken plugin must not take the others down
                warnings.warn(
                    f"fusionstereo plugin {ep.name!r} ({ep.value}) from distribution "
                    f"{dist} {version} failed to load: {type(exc).__name__}: {exc}",
                    RuntimeWarning, stacklevel=2)
                continue
            self.register_module(module, name=f"{dist}:{ep.name}",
                                 distribution=dist, version=version)

    def register_module(self, module: ModuleType | object, name: str | None = None,
                        distribution: str = "local", version: str = "0") -> None:
        """Register a module (or object) implementing hooks, as an entry point would."""
        name = name or getattr(module, "__name__", repr(module))
        if self.pm.get_plugin(name) is not None:
            return
        self.pm.register(module, name=name)
        self._dist_of[name] = (distribution, version)
        self._plugins = None

    def _collect(self) -> dict[str, dict[str, PluginInfo]]:
        if self._plugins is not None:
            return self._plugins
        found: dict[str, dict[str, PluginInfo]] = {k: {} for k in KINDS}
        for kind, hook_name in KINDS.items():
            caller = getattr(self.pm.hook, hook_name)
            # Call implementations one by one (oldest first) so each registration is
            # attributed to its distribution.
            for impl in caller.get_hookimpls():
                dist, version = self._dist_of.get(impl.plugin_name, ("local", "0"))
                module = getattr(impl.plugin, "__name__", impl.plugin_name)

                def register(obj, _kind=kind, _dist=dist, _ver=version, _mod=module):
                    pname = getattr(obj, "name", None)
                    if not isinstance(pname, str) or not pname:
                        raise TypeError(f"a {_kind} plugin from {_mod} has no `name`")
                    if pname in found[_kind]:
                        prev = found[_kind][pname]
                        warnings.warn(
                            f"{_kind} {pname!r} from {_dist} ({_mod}) is already registered "
                            f"by {prev.distribution} ({prev.module}); keeping the first",
                            RuntimeWarning, stacklevel=2)
                        return
                    found[_kind][pname] = PluginInfo(_kind, pname, obj, _dist, _ver, _mod)

                if self._tracing:
                    sys.stderr.write(f"fusionstereo: {hook_name}(register) in {impl.plugin_name}\n")
                impl.function(register=register)
        self._plugins = found
        return found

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
                f"unknown {kind} {name!r}{did_you_mean(name, list(plugins))}; known {kind}s:"
                f" {known}; is the plugin that provides it installed?")
        return plugins[name]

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
