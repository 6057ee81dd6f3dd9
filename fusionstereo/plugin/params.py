"""Declared plugin parameters: types, defaults, ranges, rules, and validation of user values."""
from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any, Callable

from .errors import ParameterError

_TYPE_NAMES = {int: "int", float: "float", str: "str", bool: "bool", list: "list", dict: "table"}


@dataclass(frozen=True)
class Check:
    """A rule a parameter's value must follow beyond its type and range.

    ``test(value) -> bool`` decides; ``rule`` says it in words (``"odd"``), for the error
    (``window_height: 8 is not odd``) and for ``fusionstereo plugins``.
    """

    rule: str
    test: Callable[[Any], bool]

    def __call__(self, value) -> bool:
        return bool(self.test(value))


odd = Check("odd", lambda v: v % 2 == 1)


@dataclass(frozen=True)
class Param:
    """One parameter of a plugin.

    Parameters
    ----------
    type : type or tuple of types
        int, float, str, bool, list or dict (a TOML table), or a tuple of them where either
        shape is valid (``(dict, list)``: a table or a list of tables). An int parameter
        accepts a float with an integer value; a float parameter accepts an int.
    default : object
        The value when none is given. ``None`` with ``required=True`` means the user must give
        it; with ``nullable=True``, None is a valid value.
    doc : str
        One line for ``fusionstereo plugins`` and the docs; give units.
    choices : tuple, optional
        The allowed values (strings); a wrong one is answered with a "did you mean".
    min, max : float, optional
        Inclusive bounds for numbers.
    check : Check or callable, optional
        A further rule, e.g. :data:`odd`. A plain callable returning a bool is allowed; its
        docstring's first line (or its name) is the rule shown.
    required, nullable : bool
    """

    type: type | tuple
    default: Any = None
    doc: str = ""
    choices: tuple | None = None
    min: float | None = None
    max: float | None = None
    required: bool = False
    nullable: bool = False
    check: Callable[[Any], bool] | None = None

    @property
    def type_name(self) -> str:
        types = self.type if isinstance(self.type, tuple) else (self.type,)
        return " or ".join(_TYPE_NAMES.get(t, t.__name__) for t in types)

    @property
    def rule(self) -> str | None:
        """The words of ``check``, or None."""
        if self.check is None:
            return None
        if isinstance(self.check, Check):
            return self.check.rule
        doc = (getattr(self.check, "__doc__", None) or "").strip()
        return doc.splitlines()[0] if doc else getattr(self.check, "__name__", "a rule")

    def describe(self) -> dict:
        out = {"type": self.type_name, "default": self.default, "doc": self.doc}
        if self.choices:
            out["choices"] = list(self.choices)
        if self.min is not None:
            out["min"] = self.min
        if self.max is not None:
            out["max"] = self.max
        if self.check is not None:
            out["check"] = self.rule
        return out

    def validate(self, value: Any, where: str) -> Any:
        """Return ``value`` converted to this type, or raise ParameterError naming ``where``."""
        if value is None and self.nullable:
            return None
        t = self.type
        ok = False
        if t is float:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            value = float(value) if ok else value
        elif t is int:
            ok = isinstance(value, int) and not isinstance(value, bool)
            if not ok and isinstance(value, float) and value.is_integer():
                value, ok = int(value), True
        elif t is bool:
            ok = isinstance(value, bool)
        elif t is list:
            ok = isinstance(value, (list, tuple))
            value = list(value) if ok else value
        else:
            ok = isinstance(value, t)
            if not ok and isinstance(t, tuple) and list in t and isinstance(value, tuple):
                value, ok = list(value), True
        if not ok:
            raise ParameterError(
                f"{where}: expected {self.type_name}, got {type(value).__name__} {value!r}")
        if self.choices is not None and value not in self.choices:
            hint = did_you_mean(str(value), [str(c) for c in self.choices])
            raise ParameterError(
                f"{where}: {value!r} is not one of {', '.join(map(str, self.choices))}{hint}")
        if self.min is not None and value < self.min:
            raise ParameterError(f"{where}: {value!r} is below the minimum {self.min}")
        if self.max is not None and value > self.max:
            raise ParameterError(f"{where}: {value!r} is above the maximum {self.max}")
        if self.check is not None and not self.check(value):
            raise ParameterError(f"{where}: {value!r} is not {self.rule}")
        return value


def did_you_mean(name: str, known: list[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``known``, or an empty string."""
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def resolve(parameters: dict[str, Param], given: dict[str, Any], where: str) -> dict[str, Any]:
    """Validate ``given`` against ``parameters`` and fill in defaults.

    Raises ParameterError for an unknown name (listing the valid ones), a wrong type, a value
    out of range or breaking its rule, or a required parameter left out.
    """
    out = {}
    for key, value in given.items():
        if key not in parameters:
            valid = ", ".join(sorted(parameters)) or "none"
            raise ParameterError(
                f"{where}: unknown parameter {key!r}{did_you_mean(key, list(parameters))};"
                f" valid parameters: {valid}")
        out[key] = parameters[key].validate(value, f"{where}.{key}")
    for key, p in parameters.items():
        if key not in out:
            if p.required:
                raise ParameterError(f"{where}: parameter {key!r} ({p.type_name}) is required")
            out[key] = p.default
    return out
