"""A design's runs in coded and natural units."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .factors import Factor


@dataclass
class DesignTable:
    """``coded`` is runs x factors; ``kinds`` says what each run is (factorial, axial,
    center, orthogonal, sample); ``natural`` gives the factor values to run."""

    design: str
    factors: list[Factor]
    coded: np.ndarray
    kinds: list[str]

    @property
    def natural(self) -> list[dict]:
        cols = [f.to_natural(self.coded[:, j]) for j, f in enumerate(self.factors)]
        return [{f.name: (c[i] if f.categorical else float(c[i])) for f, c in zip(self.factors, cols)}
                for i in range(len(self.coded))]

    def to_frame(self):
        import pandas as pd  # deferred: designs are built at plugin load, tables rarely
        rows = []
        for i, nat in enumerate(self.natural):
            row = {"run": i + 1, "kind": self.kinds[i]}
            row.update({f"{f.name}_coded": float(self.coded[i, j]) for j, f in enumerate(self.factors)})
            row.update(nat)
            rows.append(row)
        return pd.DataFrame(rows)

    def __len__(self):
        return len(self.coded)
