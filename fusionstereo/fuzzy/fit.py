"""Whether a rule base fits the inputs a matcher gives it: scores and confidences in [0, 1].

A rule base written for other inputs (MATLAB's tipper, inputs on [0, 10]) runs without an
error and rates every disparity alike: SGM then keeps nothing (density 0 %). Checked before
any match, over a grid of the inputs' range:

- refused: an input whose range does not cover [0, 1] (inputs are clipped to their range),
  no rule that fires, a first output that is NaN everywhere or nearly constant (it spans less
  than ``FLAT`` of its range: no disparity would stand out);
- warned about (one line on stderr, once per rule base and process): rules that never fire,
  an input whose range is more than twice [0, 1].
"""
from __future__ import annotations

import sys

import numpy as np

from .errors import FuzzyError

FLAT = 0.02          # a first output spanning less than this share of its range is refused
NEVER = 1e-3         # a rule whose strength stays below this over the inputs' range never fires
_checked: dict[int, tuple] = {}


def _grid(n: int, lo: float, hi: float, seed: int = 0) -> list[np.ndarray]:
    """Flat arrays of points over [lo, hi]^n: a full grid up to 4 inputs, else corners and
    a seeded uniform sample."""
    if n <= 4:
        axis = np.linspace(lo, hi, {1: 201, 2: 41, 3: 17, 4: 9}[n])
        return [g.ravel() for g in np.meshgrid(*[axis] * n, indexing="ij")]
    rng = np.random.default_rng(seed)
    pts = rng.uniform(lo, hi, size=(4096, n))
    return [pts[:, i] for i in range(n)]


def _rule_peaks(system, lo: float, hi: float) -> list[np.ndarray]:
    """Per rule, the point where each input it reads is where its term (hedged, or its
    complement for NOT) is largest on a fine axis of [lo, hi], the other inputs at the middle:
    an AND rule is strongest there, which a uniform sample misses when a rule reads many
    narrow terms (the columns of one array per input, as ``_grid``'s)."""
    axis = np.linspace(lo, hi, 201)
    pts = np.full((len(system.rules), len(system.inputs)), (lo + hi) / 2)
    for r, rule in enumerate(system.rules):
        for i, t in enumerate(rule.antecedent):
            if t:
                d = np.asarray(system.inputs[i].terms[abs(t) - 1].degree(axis), float) ** rule.hedge(i)
                pts[r, i] = axis[np.argmax(1.0 - d if t < 0 else d)]
    return [pts[:, i] for i in range(len(system.inputs))]


def fit_problems(system, lo: float = 0.0, hi: float = 1.0) -> tuple[list[str], list[str]]:
    """(reasons to refuse, warnings) for ``system`` fed inputs in [lo, hi]."""
    refuse, warn = [], []
    for v in system.inputs:
        a, b = v.range
        if a > lo or b < hi:
            refuse.append(f"input {v.name!r} has the range [{a:g}, {b:g}], which does not cover "
                          f"[{lo:g}, {hi:g}] (inputs are clipped to it)")
        elif b - a > 2 * (hi - lo):
            warn.append(f"input {v.name!r} has the range [{a:g}, {b:g}], of which [{lo:g}, "
                        f"{hi:g}] is {100 * (hi - lo) / (b - a):.0f} %")
    if refuse:
        return refuse, warn
    grid = [np.concatenate(c) for c in zip(_grid(len(system.inputs), lo, hi),
                                           _rule_peaks(system, lo, hi))]
    peak = system.firing(grid).max(axis=1)
    dead = [str(r + 1) for r, p in enumerate(peak) if not p >= NEVER]
    if len(dead) == len(system.rules):
        return [f"no rule fires for inputs in [{lo:g}, {hi:g}]"], warn
    if dead:
        warn.append(f"rule{'s' * (len(dead) > 1)} {', '.join(dead)} of {len(system.rules)} never "
                    f"fire{'s' * (len(dead) == 1)} for inputs in [{lo:g}, {hi:g}]")
    out = system.evaluate_exact(*grid)
    y = np.asarray(out[0] if isinstance(out, tuple) else out, np.float64)
    o = system.outputs[0]
    if not np.isfinite(y).any():
        refuse.append(f"output {o.name!r} is NaN for every input in [{lo:g}, {hi:g}]")
        return refuse, warn
    spread = float(np.nanmax(y) - np.nanmin(y))
    span = o.range[1] - o.range[0]
    if spread <= FLAT * span or spread <= 1e-9 * max(1.0, float(np.nanmax(np.abs(y)))):
        refuse.append(f"output {o.name!r} spans only {spread:.3g} of its range [{o.range[0]:g}, "
                      f"{o.range[1]:g}] for inputs in [{lo:g}, {hi:g}] ({100 * spread / (span or 1):.1f} %): "
                      "every disparity would be rated alike")
    return refuse, warn


def check_fit(system, where: str = "rule base") -> None:
    """Refuse (FuzzyError, one line naming ``where`` and the rule base) a rule base that does
    not fit inputs in [0, 1]; say once on stderr what is only doubtful. Checked once per
    system and process."""
    key = id(system)
    if key not in _checked or _checked[key][0] is not system:
        _checked[key] = (system, *fit_problems(system), set())
    _, refuse, warn, said = _checked[key]
    label = f"rule base {system.name!r}" + (f" ({system.source})" if system.source else "")
    if refuse:
        more = f"; also {'; '.join(warn)}" if warn else ""
        raise FuzzyError(f"{where}: {label} does not fit its inputs, scores in [0, 1]: "
                         f"{'; '.join(refuse)}{more}")
    if warn and where not in said:
        said.add(where)
        print(f"fusionstereo: warning: {where}: {label}: {'; '.join(warn)}", file=sys.stderr, flush=True)
