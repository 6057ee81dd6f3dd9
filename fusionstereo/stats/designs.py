"""Experimental designs in coded units, with the kind of every run.

Each builder returns (coded matrix runs x factors, kinds), kinds being "factorial",
"axial", "center", "orthogonal" (Taguchi rows) or "sample" (Latin hypercube).
"""
from __future__ import annotations

import itertools

import numpy as np

from ..plugin.errors import ParameterError

# Standard Taguchi arrays, levels 1-based as printed in the literature.
L18 = """
1 1 1 1 1 1 1 1
1 1 2 2 2 2 2 2
1 1 3 3 3 3 3 3
1 2 1 1 2 2 3 3
1 2 2 2 3 3 1 1
1 2 3 3 1 1 2 2
1 3 1 2 1 3 2 3
1 3 2 3 2 1 3 1
1 3 3 1 3 2 1 2
2 1 1 3 3 2 2 1
2 1 2 1 1 3 3 2
2 1 3 2 2 1 1 3
2 2 1 2 3 1 3 2
2 2 2 3 1 2 1 3
2 2 3 1 2 3 2 1
2 3 1 3 2 3 1 2
2 3 2 1 3 1 2 3
2 3 3 2 1 2 3 1
"""


def _l27() -> np.ndarray:
    """L27(3^13): the 13 columns are the GF(3) combinations a A + b B + c C (first nonzero
    coefficient 1) of three base columns, in Taguchi's order A, B, AB, AB^2, C, AC, AC^2,
    BC, ABC, AB^2C^2, BC^2, AB^2C, ABC^2."""
    base = np.array(list(itertools.product(range(3), repeat=3)))
    combos = [(1, 0, 0), (0, 1, 0), (1, 1, 0), (1, 2, 0), (0, 0, 1), (1, 0, 1), (1, 0, 2),
              (0, 1, 1), (1, 1, 1), (1, 2, 2), (0, 1, 2), (1, 2, 1), (1, 1, 2)]
    return np.stack([(base @ np.array(c)) % 3 for c in combos], axis=1)


def orthogonal_array(name: str) -> np.ndarray:
    """Taguchi array by name (L4, L8, L9, L12, L16, L18, L27), levels 0-based."""
    import pyDOE3  # deferred: pyDOE3 takes most of a second to import
    table = {"L4": "L4(2^3)", "L8": "L8(2^7)", "L9": "L9(3^4)", "L12": "L12(2^11)",
             "L16": "L16(2^15)"}
    if name in table:
        return np.asarray(pyDOE3.get_orthogonal_array(table[name]), int)
    if name == "L18":
        return np.array([[int(v) for v in row.split()] for row in L18.strip().splitlines()]) - 1
    if name == "L27":
        return _l27()
    raise ParameterError(f"design 'taguchi': unknown array {name!r}; arrays: L4, L8, L9, L12, L16, L18, L27")


def full_factorial(levels: list[int]):
    runs = np.array(list(itertools.product(*[range(n) for n in levels])), float)
    coded = np.stack([(runs[:, j] - (n - 1) / 2) / ((n - 1) / 2 if n > 1 else 1)
                      for j, n in enumerate(levels)], axis=1)
    return coded, ["factorial"] * len(coded)


def ccd_alpha(k: int, alpha, n_center: int) -> float:
    nf = 2 ** k
    if alpha == "rotatable":
        return nf ** 0.25
    if alpha == "face":
        return 1.0
    if alpha == "orthogonal":
        n = nf + 2 * k + n_center
        return float(np.sqrt((np.sqrt(nf * n) - nf) / 2))
    return float(alpha)


def central_composite(k: int, alpha, placement: str, n_center: int):
    """2^k factorial, 2k axial points at +-alpha, centre points. ``placement`` inscribed
    scales the design so the axial points sit at +-1 (the factor range); circumscribed
    keeps factorial points at +-1; face-centred is alpha = 1."""
    if k < 2:
        raise ParameterError("design 'ccd': at least 2 factors")
    a = ccd_alpha(k, alpha, n_center)
    fact = np.array(list(itertools.product([-1.0, 1.0], repeat=k)))
    axial = np.zeros((2 * k, k))
    for j in range(k):
        axial[2 * j, j], axial[2 * j + 1, j] = -a, a
    center = np.zeros((n_center, k))
    coded = np.vstack([fact, axial, center])
    if placement == "inscribed":
        coded = coded / a
    kinds = ["factorial"] * len(fact) + ["axial"] * len(axial) + ["center"] * n_center
    return coded, kinds


def box_behnken(k: int, n_center: int):
    import pyDOE3  # deferred: pyDOE3 takes most of a second to import
    if k < 3:
        raise ParameterError("design 'box-behnken': at least 3 factors")
    coded = np.asarray(pyDOE3.bbdesign(k, center=n_center), float)
    kinds = ["center" if not np.any(r) else "factorial" for r in coded]
    return coded, kinds


def latin_hypercube(k: int, samples: int, seed: int, criterion: str | None):
    import pyDOE3  # deferred: pyDOE3 takes most of a second to import
    u = pyDOE3.lhs(k, samples=samples, criterion=criterion, seed=seed)
    return 2.0 * np.asarray(u) - 1.0, ["sample"] * samples
