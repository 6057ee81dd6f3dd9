"""Plugins made inside a test: a module that implements hooks, ready for
``Registry.register_module`` (as an entry point would register it)."""
from __future__ import annotations

import types

from .. import hookimpl


def plugin_module(name: str, **hooks) -> types.ModuleType:
    """A module named ``name`` whose hooks register the given classes.

    ``plugin_module("my_plugin", register_costs=[ZeroMeanSAD])`` returns a module with a
    ``register_costs(register)`` hookimpl that registers ``ZeroMeanSAD``. A value that is a
    function is used as the hookimpl itself (to test a hook that misbehaves).
    """
    mod = types.ModuleType(name)
    for hook, value in hooks.items():
        if callable(value) and not isinstance(value, type):
            impl = value
        else:
            classes = list(value)

            def impl(register, _classes=classes):
                for cls in _classes:
                    register(cls)
            impl.__name__ = hook
        setattr(mod, hook, hookimpl(impl))
    return mod
