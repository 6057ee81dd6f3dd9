"""Base class for plugin classes: parameters become ``self.params`` and attributes."""
from __future__ import annotations

import json
from typing import Any, ClassVar

from .params import Param, resolve


class Plugin:
    """A named, parameterised plugin. Subclasses set ``name``, ``summary`` and ``parameters``."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    parameters: ClassVar[dict[str, Param]] = {}

    def __init__(self, **params: Any):
        # Direct construction (Python API) validates too; the registry passes resolved values.
        where = f"{self.kind_label()} {self.name!r}"
        self.params = resolve(self.parameters, params, where)
        self.validate_params(self.params, where, None)
        for key, value in self.params.items():
            setattr(self, key, value)

    @classmethod
    def validate_params(cls, params: dict[str, Any], where: str, registry) -> None:
        """Rules across parameters (a window's bit count, p2 >= p1 ...): raise ParameterError
        naming ``where``. ``params`` are checked one by one already, defaults filled in;
        ``registry`` is the one resolving the plugin (None on direct construction)."""

    @classmethod
    def kind_label(cls) -> str:
        return getattr(cls, "kind", "plugin")

    def cache_token(self) -> str:
        """Stable text identifying this plugin and its parameters (for stage-cache keys)."""
        return f"{type(self).__module__}.{type(self).__qualname__}:{self.name}:" + json.dumps(
            self.params, sort_keys=True, default=str)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{type(self).__name__}({args})"
