"""What every command group shares: values written in TOML syntax, KEY=VALUE lists, ranges."""
from __future__ import annotations

import tomllib

from ..plugin.errors import InputError, ParameterError


def parse_value(text: str):
    """A command-line value as TOML would read it (numbers, booleans, lists), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def key_values(items, what: str) -> dict:
    """``["a=1", "b.c={x=2}"]`` -> ``{"a": 1, "b.c": {"x": 2}}`` (values in TOML syntax)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError(f"{what} {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    return out


def disparity_range(text: str) -> tuple[int, int]:
    """``"MIN:MAX"`` -> (MIN, MAX)."""
    try:
        lo, hi = text.split(":")
        return int(lo), int(hi)
    except ValueError:
        raise InputError(f"--disparities {text!r}: expected MIN:MAX, two integers") from None
