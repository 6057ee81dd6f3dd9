"""Derringer-Suich desirability (J. Quality Technology 12, 1980) and its optimisation.

Individual desirabilities, for a response y with limits L (lower), T (target), U (upper):
  maximize: 0 below L, ((y - L) / (T - L))^s between, 1 above T   (T defaults to U)
  minimize: 1 below T, ((U - y) / (U - T))^s between, 0 above U   (T defaults to L)
  target:   ((y - L) / (T - L))^s below T, ((U - y) / (U - T))^t above T, 0 outside [L, U]
Composite D = prod d_i^(w_i / sum w): the weighted geometric mean; 0 when any d_i is 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..plugin.errors import InputError

GOALS = ("maximize", "minimize", "target")


@dataclass
class Goal:
    response: str
    goal: str
    lower: float
    upper: float
    target: float | None = None
    weight: float = 1.0          # importance in the geometric mean
    shape: float = 1.0           # s: exponent below the target (or for max/min)
    shape_upper: float = 1.0     # t: exponent above the target

    def __post_init__(self):
        where = f"desirability goal for {self.response!r}"
        if self.goal not in GOALS:
            raise InputError(f"{where}: goal {self.goal!r}; one of {', '.join(GOALS)}")
        if not self.lower < self.upper:
            raise InputError(f"{where}: lower {self.lower} must be below upper {self.upper}")
        if self.goal == "target":
            if self.target is None or not self.lower < self.target < self.upper:
                raise InputError(f"{where}: a target strictly between lower and upper is needed")
        if self.weight <= 0 or self.shape <= 0 or self.shape_upper <= 0:
            raise InputError(f"{where}: weight and shapes must be > 0")

    def d(self, y):
        y = np.asarray(y, float)
        L, U = self.lower, self.upper
        if self.goal == "maximize":
            T = U if self.target is None else self.target
            return np.clip((y - L) / (T - L), 0, 1) ** self.shape
        if self.goal == "minimize":
            T = L if self.target is None else self.target
            return np.clip((U - y) / (U - T), 0, 1) ** self.shape
        T = self.target
        lo = np.clip((y - L) / (T - L), 0, 1) ** self.shape
        hi = np.clip((U - y) / (U - T), 0, 1) ** self.shape_upper
        return np.where(y <= T, lo, hi)


def composite(ds: np.ndarray, weights) -> np.ndarray:
    """Weighted geometric mean over axis 0; exactly 0 where any d is 0."""
    ds = np.asarray(ds, float)
    w = np.asarray(weights, float) / np.sum(weights)
    with np.errstate(divide="ignore"):
        logd = np.log(np.clip(ds, 0, 1))
    out = np.exp(np.tensordot(w, logd, axes=1))
    return np.where((ds <= 0).any(axis=0), 0.0, out)


def optimise(predict, goals, bounds, seed: int = 0, starts: int = 30, predict_many=None):
    """Maximise D over the box ``bounds`` (coded units) from a seeded multi-start.

    ``predict(x) -> {response: value}`` for one coded point. Returns (x, D, d_i, y_i).
    Starts: the box's centre and corners' midpoints plus seeded uniform points; each is
    polished with L-BFGS-B on -D (Nelder-Mead where D is flat at 0).
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    k = len(bounds)

    def D(x):
        y = predict(np.clip(x, lo, hi))
        ds = np.array([g.d(y[g.response]) for g in goals])
        return float(composite(ds[:, None], [g.weight for g in goals])[0]), ds, y

    candidates = [0.5 * (lo + hi)] + list(lo + (hi - lo) * rng.random((starts, k)))
    if predict_many is not None:
        # screen many seeded points at once, polish only the best few (same optimum, far
        # fewer scalar evaluations)
        X = np.vstack([0.5 * (lo + hi), lo + (hi - lo) * rng.random((200 * starts, k))])
        ys = predict_many(X)
        ds = np.array([g.d(np.asarray(ys[g.response])) for g in goals])
        Dv = composite(ds, [g.weight for g in goals])
        candidates = list(X[np.argsort(-Dv, kind="stable")[:5]])
    best = None
    for x0 in candidates:
        for method in ("L-BFGS-B", "Nelder-Mead"):
            res = optimize.minimize(lambda x: -D(x)[0], x0, method=method,
                                    bounds=list(zip(lo, hi)))
            x = np.clip(res.x, lo, hi)
            val = D(x)[0]
            if best is None or val > best[1] + 1e-12:
                best = (x, val)
            if val > 0:
                break
    x = best[0]
    val, ds, y = D(x)
    return x, val, {g.response: float(d) for g, d in zip(goals, ds)}, {k_: float(v) for k_, v in y.items()}
