"""Fuzzy inference systems (Mamdani and Sugeno) and their two evaluation paths."""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..matching.buffers import empty_volume
from ..plugin.errors import FusionStereoError
from . import grid as grid_table
from . import kernels, norms
from .membership import PIECEWISE_LINEAR, SUGENO, as_trapezoid, check_params, evaluate_mf

AND_METHODS = tuple(norms.TNORMS)          # MATLAB's min and prod, and Octave's T-norms
OR_METHODS = tuple(norms.SNORMS)           # max and probor, and Octave's S-norms
IMP_METHODS = tuple(norms.TNORMS)
AGG_METHODS = tuple(norms.AGGREGATIONS)
MAMDANI_DEFUZZ = ("centroid", "bisector", "mom", "som", "lom")
SUGENO_DEFUZZ = ("wtaver", "wtsum")
GRID_POINTS = 100001  # exact path for terms that are not piecewise linear
# the lookup table serves when its measured maximum error is within this share of the output
# range; the matcher's fuzzy selector accepts it (ratings are compared, not reported)
TABLE_TOLERANCE = 1e-3
TABLE_WORK = 3e10    # about a minute of numpy on one core: beyond it, no table is built
EXACT_LIMIT = 2_000_000   # values a volume may be rated on the exact path (some seconds)
AFFINE_CHUNK = 16384      # regions fired at once on the affine path: its arrays stay in cache
# nodes over a single confidence's range on the affine path, read linearly between them
AFFINE_NODES = 4097


def _abs_form(at, values):
    """(alpha, beta, gamma_1..m) with f(x) = alpha + beta x + sum_k gamma_k |x - at_k| for the
    continuous piecewise-linear f through (at, values); at[0] and at[-1] the ends, the
    interior points the knots."""
    slopes = np.diff(values) / np.diff(at)
    gamma = 0.5 * np.diff(slopes)
    beta = 0.5 * (slopes[0] + slopes[-1])
    knots = at[1:-1]
    alpha = values[0] - beta * at[0] - np.sum(gamma * np.abs(at[0] - knots))
    return np.array([alpha, beta, *gamma])


def _three(planes):
    """Score planes padded to the three the volume kernels take (the unused read nowhere)."""
    return list(planes) + [planes[0]] * (3 - len(planes))


class FuzzyError(FusionStereoError):
    """An invalid fuzzy system or rule-base file; the message names the file, line or rule."""


def read_source(path, text: str | None = None) -> str:
    """The text of a rule-base file (or ``text`` when given), as a one-line error if unreadable."""
    if text is not None:
        return text
    try:
        return open(path).read()
    except UnicodeDecodeError:
        raise FuzzyError(f"{path}: not a text file; a .fis or .toml rule base is expected") from None
    except OSError as exc:
        raise FuzzyError(f"{path}: cannot read ({exc.strerror or exc})") from None


@dataclass
class Term:
    name: str
    kind: str
    params: list[float]

    def degree(self, x):
        return evaluate_mf(self.kind, self.params, x)


@dataclass
class Variable:
    name: str
    range: tuple[float, float]
    terms: list[Term] = field(default_factory=list)

    def term_names(self) -> list[str]:
        return [t.name for t in self.terms]


HEDGE_WORDS = {0.5: "somewhat", 2.0: "very", 3.0: "extremely", 4.0: "very very"}


@dataclass
class Rule:
    """antecedent: one entry per input, 1-based term index, 0 = don't care, negative = NOT.
    consequent: one entry per output, likewise (0 = this output not concerned).

    hedges (Octave's fuzzy-logic-toolkit; MATLAB has none): one exponent per antecedent,
    then per consequent, empty when none. A hedged antecedent's degree is mu^h (``very``: h
    = 2, ``somewhat`` 0.5, ``extremely`` 3, ``very very`` 4), taken before NOT; a hedged
    Mamdani consequent's set is mu^h; a hedged Sugeno consequent's singleton has height
    strength^(1/h), as the toolkit computes them."""

    antecedent: list[int]
    consequent: list[int]
    weight: float = 1.0
    connection: str = "and"
    hedges: list[float] = field(default_factory=list)

    def __post_init__(self):
        if self.hedges and all(h == 1.0 for h in self.hedges):
            self.hedges = []

    def hedge(self, position: int) -> float:
        """The exponent at ``position`` (antecedents first, then consequents); 1 if none."""
        return self.hedges[position] if self.hedges else 1.0


@dataclass
class CompiledPath:
    """A lookup table over the inputs, multilinear between nodes, with its measured error."""

    outputs: list[np.ndarray]
    lo: np.ndarray
    step: np.ndarray
    max_error: float
    seconds: float
    nodes: tuple[int, ...]


def _planes_only(a: np.ndarray, region: tuple) -> bool:
    """Whether a (D x region) array's disparity planes are each contiguous while the whole
    is not (a strip's rows of a volume)."""
    if a.shape[0] == 1 or a.shape[1:] != region or a.flags.c_contiguous:
        return False
    return a[0].flags.c_contiguous


class FuzzySystem:
    """A fuzzy inference system.

    ``evaluate(*inputs, exact=False)``: arrays of any (common) shape, one per input, clipped
    to the inputs' ranges; NaN in any input gives NaN. ``exact=True`` uses the exact path;
    otherwise the compiled lookup table (built on first use, its maximum error against the
    exact path measured then: ``compiled.max_error``). ``points=N`` reproduces MATLAB's
    evaluation on N output samples (101 in evalfis).

    ``no_fire``: the output when no rule fires: ``"nan"``, ``"midpoint"`` of the output range
    (MATLAB's answer) or a number.
    """

    def __init__(self, name, inputs, outputs, rules, kind="mamdani", and_method="min",
                 or_method="max", imp_method="min", agg_method="max", defuzz="centroid",
                 no_fire="midpoint", source="<memory>"):
        self.name = name
        self.inputs: list[Variable] = list(inputs)
        self.outputs: list[Variable] = list(outputs)
        self.rules: list[Rule] = list(rules)
        self.kind = kind
        self.and_method, self.or_method = and_method, or_method
        self.imp_method, self.agg_method, self.defuzz = imp_method, agg_method, defuzz
        self.no_fire = no_fire
        self.source = source
        self._compiled: CompiledPath | None = None
        self._grids: dict = {}
        self._noted: set[str] = set()
        for rule in self.rules:  # the connection of a one-clause rule means nothing
            if sum(1 for t in rule.antecedent if t) == 1:
                rule.connection = "and"
        self.validate()

    # -- checks ------------------------------------------------------------------------
    def _err(self, where, what):
        return FuzzyError(f"{self.source}: {where}: {what}")

    def validate(self) -> None:
        def choose(value, options, what):
            if value not in options:
                raise self._err("[System]", f"{what} {value!r} is not one of {', '.join(options)}")

        choose(self.kind, ("mamdani", "sugeno"), "type")
        choose(self.and_method, AND_METHODS, "AndMethod")
        choose(self.or_method, OR_METHODS, "OrMethod")
        if self.kind == "mamdani":
            choose(self.imp_method, IMP_METHODS, "ImpMethod")
            choose(self.agg_method, AGG_METHODS, "AggMethod")
            choose(self.defuzz, MAMDANI_DEFUZZ, "DefuzzMethod")
        else:
            choose(self.defuzz, SUGENO_DEFUZZ, "DefuzzMethod")
        if not (self.no_fire in ("nan", "midpoint") or isinstance(self.no_fire, (int, float))):
            raise self._err("[System]", f"no_fire {self.no_fire!r}: 'nan', 'midpoint' or a number")
        if not self.inputs or not self.outputs:
            raise self._err("[System]", "at least one input and one output are needed")
        seen = set()
        for role, variables in (("input", self.inputs), ("output", self.outputs)):
            for i, v in enumerate(variables):
                where = f"{role} {i + 1} {v.name!r}"
                if v.name in seen:
                    raise self._err(where, f"duplicate variable name {v.name!r}")
                seen.add(v.name)
                lo, hi = v.range
                # a Sugeno output's range is only a label (MATLAB writes [0 0] for it)
                sugeno_output = role == "output" and self.kind == "sugeno"
                if not (np.isfinite(lo) and np.isfinite(hi) and (lo < hi or sugeno_output and lo <= hi)):
                    raise self._err(where, f"empty or invalid range [{lo} {hi}]; lo < hi expected")
                if not v.terms and role == "output":
                    raise self._err(where, "no terms")
                if not v.terms and any(r.antecedent[i] for r in self.rules
                                       if len(r.antecedent) == len(self.inputs)):
                    raise self._err(where, "no terms, yet a rule names one of them")
                names = set()
                for t in v.terms:
                    if t.name in names:
                        raise self._err(where, f"duplicate term name {t.name!r}")
                    names.add(t.name)
                    sugeno_out = role == "output" and self.kind == "sugeno"
                    if sugeno_out and t.kind not in SUGENO:
                        raise self._err(f"{where} term {t.name!r}",
                                        "Sugeno outputs are 'constant' or 'linear'")
                    if not sugeno_out and t.kind in SUGENO:
                        raise self._err(f"{where} term {t.name!r}",
                                        f"{t.kind!r} is only for Sugeno outputs")
                    problem = check_params(t.kind, t.params, len(self.inputs))
                    if problem:
                        raise self._err(f"{where} term {t.name!r}", problem)
        if not self.rules:
            raise self._err("[Rules]", "no rules")
        for r, rule in enumerate(self.rules):
            where = f"rule {r + 1}"
            if len(rule.antecedent) != len(self.inputs) or len(rule.consequent) != len(self.outputs):
                raise self._err(where, f"{len(rule.antecedent)} antecedents and "
                                f"{len(rule.consequent)} consequents; {len(self.inputs)} and "
                                f"{len(self.outputs)} expected")
            for variables, idx, role in ((self.inputs, rule.antecedent, "input"),
                                         (self.outputs, rule.consequent, "output")):
                for v, t in zip(variables, idx):
                    if abs(t) > len(v.terms):
                        raise self._err(where, f"{role} {v.name!r} has no term {t}; terms: "
                                        + ", ".join(f"{i + 1}={n}" for i, n in enumerate(v.term_names())))
            if all(t == 0 for t in rule.antecedent):
                raise self._err(where, "every antecedent is 'don't care'")
            if all(t == 0 for t in rule.consequent):
                raise self._err(where, "no consequent")
            if not (0.0 <= rule.weight <= 1.0):
                raise self._err(where, f"weight {rule.weight} outside [0, 1]")
            if rule.connection not in ("and", "or"):
                raise self._err(where, f"connection {rule.connection!r}: 'and' or 'or'")

    # -- inference ---------------------------------------------------------------------
    def firing(self, xs: list[np.ndarray]) -> np.ndarray:
        """Rule strengths (R x N) for flattened, clipped inputs (weights applied)."""
        # only the terms some rule reads: a rule base of confidences alone is fired once per
        # region with its score inputs left as placeholders
        used = {(i, abs(t) - 1) for rule in self.rules for i, t in enumerate(rule.antecedent) if t}
        degrees = [[v.terms[j].degree(x) if (i, j) in used else None for j in range(len(v.terms))]
                   for i, (v, x) in enumerate(zip(self.inputs, xs))]
        N = xs[0].shape[0]
        out = np.empty((len(self.rules), N))
        tnorm, snorm = norms.TNORMS[self.and_method], norms.SNORMS[self.or_method]
        for r, rule in enumerate(self.rules):
            parts = []
            for i, t in enumerate(rule.antecedent):
                if t == 0:
                    continue
                d = degrees[i][abs(t) - 1]
                h = rule.hedge(i)
                if h != 1.0:
                    d = d ** h
                parts.append(1.0 - d if t < 0 else d)
            op = tnorm if rule.connection == "and" else snorm
            acc = parts[0]
            for p in parts[1:]:
                acc = op(acc, p)
            out[r] = acc * rule.weight
        return out

    def _prepare(self, inputs):
        if len(inputs) != len(self.inputs):
            raise FuzzyError(f"{self.name}: {len(inputs)} inputs given, {len(self.inputs)} "
                             f"expected ({', '.join(v.name for v in self.inputs)})")
        arrays = np.broadcast_arrays(*[np.asarray(x, dtype=np.float64) for x in inputs])
        shape = arrays[0].shape
        flat = [a.ravel() for a in arrays]
        nan = np.zeros(flat[0].shape, bool)
        for a in flat:
            nan |= np.isnan(a)
        flat = [np.clip(np.nan_to_num(a, nan=v.range[0]), *v.range)
                for a, v in zip(flat, self.inputs)]
        return flat, shape, nan

    def _no_fire_value(self, out: Variable) -> float:
        if self.no_fire == "nan":
            return np.nan
        if self.no_fire == "midpoint":
            return 0.5 * (out.range[0] + out.range[1])
        return float(self.no_fire)

    def _implied_sets(self, o: int, strengths: np.ndarray):
        """(term index, complemented, hedge, levels N) for output o; the same set merged
        under max (implication by a T-norm is monotone in the level)."""
        sets: dict = {}
        listed = []
        for r, rule in enumerate(self.rules):
            c = rule.consequent[o]
            if c == 0:
                continue
            key = (abs(c) - 1, c < 0, rule.hedge(len(self.inputs) + o))
            if self.agg_method == "max":
                sets[key] = np.maximum(sets[key], strengths[r]) if key in sets else strengths[r]
            else:
                listed.append((key, strengths[r]))
        if self.agg_method == "max":
            listed = list(sets.items())
        return [(*k, lev) for k, lev in listed]

    def _polylines(self, out: Variable, sets):
        lo, hi = out.range
        K = len(sets)
        pxs = np.zeros((K, 6))
        pys = np.zeros((K, 6))
        pn = np.zeros(K, np.int64)
        for k, (t, neg, _, _) in enumerate(sets):
            term = out.terms[t]
            a, b, c, d = as_trapezoid(term.kind, term.params)
            pts = sorted({lo, hi, *[p for p in (a, b, c, d) if lo < p < hi]})
            ys = term.degree(np.array(pts))
            if neg:
                ys = 1.0 - ys
            pxs[k, :len(pts)] = pts
            pys[k, :len(pts)] = ys
            pn[k] = len(pts)
        return pxs, pys, pn

    def _mamdani_exact(self, o, strengths, points=None):
        out = self.outputs[o]
        sets = self._implied_sets(o, strengths)
        no_fire = self._no_fire_value(out)
        N = strengths.shape[1]
        if not sets:
            return np.full(N, no_fire)
        levels = np.ascontiguousarray(np.stack([s[3] for s in sets], axis=1))
        piecewise = all(out.terms[t].kind in PIECEWISE_LINEAR and h == 1.0 for t, _, h, _ in sets)
        if (points is None and piecewise and self.agg_method in ("max", "sum")
                and self.imp_method in ("min", "prod")):
            pxs, pys, pn = self._polylines(out, sets)
            return kernels.defuzz_exact_batch(
                pxs, pys, pn, levels, kernels.IMP_MIN if self.imp_method == "min" else kernels.IMP_PROD,
                kernels.AGG_MAX if self.agg_method == "max" else kernels.AGG_SUM,
                kernels.DEFUZZ_CODES[self.defuzz], out.range[0], out.range[1], no_fire)
        return self._mamdani_grid(out, sets, levels, points or GRID_POINTS, matlab=points is not None)

    def _mamdani_grid(self, out, sets, levels, n, matlab):
        """Aggregate on n samples of the output range (MATLAB's method when ``matlab``)."""
        x = np.linspace(out.range[0], out.range[1], n)
        mfs = []
        for t, neg, h, _ in sets:
            m = out.terms[t].degree(x) ** h
            mfs.append(1.0 - m if neg else m)
        mfs = np.array(mfs)                               # K x n
        imp_op, agg_op = norms.TNORMS[self.imp_method], norms.AGGREGATIONS[self.agg_method]
        N = levels.shape[0]
        res = np.empty(N)
        chunk = max(1, 4_000_000 // (n * len(sets)))
        no_fire = self._no_fire_value(out)
        for s in range(0, N, chunk):
            lev = levels[s:s + chunk, :, None]            # c x K x 1
            imp = imp_op(lev, mfs[None])
            agg = norms.fold(agg_op, imp, axis=1)
            res[s:s + chunk] = self._defuzz_grid(x, agg, matlab, no_fire)
        return res

    def _defuzz_grid(self, x, agg, matlab, no_fire):
        if matlab:
            area = agg.sum(axis=1)
        else:
            w = np.full(x.shape, x[1] - x[0])
            w[0] = w[-1] = 0.5 * (x[1] - x[0])
            area = agg @ w
        empty = area <= 0
        safe = np.where(empty, 1.0, area)
        m = self.defuzz
        if m == "centroid":
            val = (agg @ x if matlab else agg @ (w * x)) / safe
        elif m == "bisector":
            cum = np.cumsum(agg if matlab else agg * w, axis=1)
            idx = np.argmax(cum >= 0.5 * (area[:, None]), axis=1)
            val = x[idx]
        else:
            top = agg.max(axis=1, keepdims=True)
            at = agg >= top - 1e-12
            if m == "som":
                val = x[np.argmax(at, axis=1)]
            elif m == "lom":
                val = x[len(x) - 1 - np.argmax(at[:, ::-1], axis=1)]
            else:
                val = (at * x).sum(axis=1) / at.sum(axis=1)
        return np.where(empty, no_fire, val)

    def _sugeno_heights(self, o, strengths):
        """(term, height) of each rule deciding output o, and the sum of the heights."""
        heights, den = [], np.zeros(strengths.shape[1])
        for r, rule in enumerate(self.rules):
            c = rule.consequent[o]
            if c == 0:
                continue
            w = strengths[r]
            h = rule.hedge(len(self.inputs) + o)
            if h != 1.0:
                w = w ** (1.0 / h)
            if c < 0:    # NOT raises the height of a rule that fires, not of one that does not
                w = np.where(strengths[r] > 0, 1.0 - w, 0.0)
            heights.append((self.outputs[o].terms[abs(c) - 1], w))
            den += w
        return heights, den

    def _sugeno_divide(self, o, num, den):
        if self.defuzz == "wtsum":
            return num
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0, num / np.where(den > 0, den, 1.0),
                            self._no_fire_value(self.outputs[o]))

    def _sugeno(self, o, strengths, xs):
        heights, den = self._sugeno_heights(o, strengths)
        num = np.zeros(strengths.shape[1])
        for term, w in heights:
            if term.kind == "constant":
                num += w * term.params[0]
            else:
                num += w * (term.params[-1] + sum(p * x for p, x in zip(term.params[:-1], xs)))
        return self._sugeno_divide(o, num, den)

    def evaluate_exact(self, *inputs, points=None):
        flat, shape, nan = self._prepare(inputs)
        strengths = self.firing(flat)
        results = []
        for o in range(len(self.outputs)):
            if self.kind == "sugeno":
                y = self._sugeno(o, strengths, flat)
            else:
                y = self._mamdani_exact(o, strengths, points)
            y = np.where(nan, np.nan, y)
            results.append(y.reshape(shape))
        return results[0] if len(results) == 1 else tuple(results)

    def table(self, tolerance: float = TABLE_TOLERANCE) -> CompiledPath | None:
        """The compiled table when it can serve within ``tolerance`` (of each output's range
        span), else None, with the reason said once on stderr. Systems of more than 3 inputs,
        or whose table would take too long to build, are not tabulated."""
        try:
            comp = self.compile()
        except FuzzyError as exc:
            self._note(f"{exc}; the exact path serves")
            return None
        # a Sugeno output's range may be [0 0]: then the tolerance is absolute
        span = min((v.range[1] - v.range[0]) or 1.0 for v in self.outputs)
        if not comp.max_error <= tolerance * span:
            self._note(f"{self.name}: the lookup table's maximum error {comp.max_error:.3g} exceeds "
                       f"{tolerance:g} of the output range; the exact path serves")
            return None
        return comp

    def _note(self, line: str) -> None:
        if line not in self._noted:
            self._noted.add(line)
            print(f"fusionstereo: {line}", file=sys.stderr, flush=True)

    def evaluate(self, *inputs, exact=False, points=None, tolerance=TABLE_TOLERANCE):
        """Outputs for inputs of any common shape (one array per output; a tuple if several).

        The compiled table serves unless ``exact`` or ``points`` is given, or its measured
        maximum error exceeds ``tolerance`` times the output range (default 1e-3; `fis eval
        --compiled` asks for 1e-6): then the exact path, said once on stderr.
        """
        if exact or points is not None:
            return self.evaluate_exact(*inputs, points=points)
        comp = self.table(tolerance) if len(inputs) == len(self.inputs) else None
        if comp is None:
            return self.evaluate_exact(*inputs)
        return self._lookup(comp, inputs)

    def rate(self, *inputs, tolerance=TABLE_TOLERANCE, exact_limit=EXACT_LIMIT) -> np.ndarray:
        """The first output for score volumes: each input D x ... (one value per disparity and
        region) or 1 x ... (one per region, the same at every disparity: a confidence), float32
        D x ... out, NaN where any input is NaN. A system affine in its score inputs
        (``affine_inputs``: Sugeno rules on confidences alone) is rated exactly, at a
        weighted sum's cost; else the grid table or the compiled table serves (2 or 3
        inputs, within ``tolerance``); otherwise the exact path, on the broadcast inputs, up to
        ``exact_limit`` values: beyond, a FuzzyError says why the table cannot serve (the
        exact path on a full score volume takes minutes, which nobody asked for)."""
        arrays = [np.asarray(x, np.float32) for x in inputs]
        D = max(a.shape[0] for a in arrays)
        region = np.broadcast_shapes(*[a.shape[1:] for a in arrays])
        per_region = tuple(a.shape[0] == 1 and D > 1 for a in arrays)
        N = math.prod(region)
        out = empty_volume((D, N), np.float32)
        if D > 1 and any(_planes_only(a, region) for a in arrays):
            # a strip's rows of score volumes: each disparity's plane is one contiguous
            # block but the volume is not, and a copy of it would be as large as the volume
            def plane(a, d):
                if a.shape[1:] == region:
                    return a[d].reshape(1, N)
                return np.ascontiguousarray(np.broadcast_to(a[d], region)).reshape(1, N)
            # a per-region input is the same plane at every disparity: made once
            fixed = [plane(a, 0) if r else None for a, r in zip(arrays, per_region)]
            for d in range(D):
                flat = [f if r else plane(a, d) for a, f, r in zip(arrays, fixed, per_region)]
                self._rate_flat(flat, per_region, out[d:d + 1], tolerance, exact_limit // D)
            return out.reshape((D,) + region)
        flat = [np.ascontiguousarray(np.broadcast_to(a, (a.shape[0],) + region)).reshape(a.shape[0], -1)
                for a in arrays]
        self._rate_flat(flat, per_region, out, tolerance, exact_limit)
        return out.reshape((D,) + region)

    def _rate_flat(self, flat, per_region, out, tolerance, exact_limit):
        """rate's work on flat inputs (each D x N or 1 x N, C-contiguous rows) into out (D x N)."""
        if self.affine_inputs(per_region):
            self._affine_rate(flat, per_region, out, tolerance)
            return
        separable = self.separable_inputs(per_region)
        if separable is not None:
            self._separable_kernel(separable, [f for f, r in zip(flat, per_region) if not r], out)
            return
        grid = self.grid(per_region, tolerance)
        if grid is not None:
            grid.rate(flat, out)
            return
        table = self.table(tolerance) if len(flat) in (2, 3) and len(flat) == len(self.inputs) else None
        if table is None:
            if out.size > exact_limit:
                comp = self._compiled
                why = (f"its lookup table's maximum error {comp.max_error:.3g} exceeds {tolerance:g} "
                       "of the output range" if comp is not None and np.isfinite(comp.max_error)
                       else "it has no lookup table")
                raise FuzzyError(f"{self.name}: {why}, and the exact path over {out.size:,} values "
                                 "would take minutes; allow a larger tolerance, or use a "
                                 "defuzzifier whose output does not jump (centroid)")
            full = [np.broadcast_to(f, out.shape) for f in flat]
            y = self.evaluate_exact(*full)
            out[:] = y[0] if isinstance(y, tuple) else y
        elif len(flat) == 2:
            kernels.lut2_volume(table.outputs[0], table.lo[0], table.step[0], table.lo[1],
                                table.step[1], flat[0], flat[1], out)
        else:
            kernels.lut3_volume(table.outputs[0], table.lo, table.step, *flat, out)

    def affine_inputs(self, per_region: tuple[bool, ...]) -> bool:
        """Whether the first output is affine in the inputs not marked ``per_region`` once
        those are fixed: a Sugeno system whose output terms are constant or linear and whose
        rules deciding that output read per-region inputs alone (confidences). Such a
        system rates a score volume exactly at a weighted sum's cost (``rate``)."""
        if self.kind != "sugeno" or not any(per_region) or not 1 <= per_region.count(False) <= 3:
            return False
        for rule in self.rules:
            if rule.consequent[0] == 0:
                continue
            if any(t and not per_region[i] for i, t in enumerate(rule.antecedent)):
                return False
        return True

    def _affine_rate(self, flat, per_region, out, tolerance) -> None:
        """``rate`` for a system of ``affine_inputs``: the output's constant and its
        coefficient of each score input per region, then one multiply-add per score voxel
        and input (kernels.affine_volume). The rules are fired at every region, or, with a
        single confidence, read from ``_affine_nodes`` (a few reads per region instead of
        every rule's terms) when those are within ``tolerance``."""
        n = flat[0].shape[1]
        scores = [i for i, r in enumerate(per_region) if not r]
        nodes = self._affine_nodes(per_region, tolerance) if n > 4 * AFFINE_NODES else None
        if nodes is not None:
            c = per_region.index(True)
            lo, hi = self.inputs[c].range
            both = np.empty((len(scores) + 1, n), np.float32)
            kernels.along_nodes(nodes, lo, (AFFINE_NODES - 1) / (hi - lo), flat[c][0], both)
            const, coef = both[0], both[1:]
        else:
            const = np.empty(n, np.float32)
            coef = np.empty((len(scores), n), np.float32)
            for s in range(0, n, AFFINE_CHUNK):
                e = min(s + AFFINE_CHUNK, n)
                const[s:e], coef[:, s:e] = self._affine_coefficients(
                    [f[0, s:e] if r else None for f, r in zip(flat, per_region)], e - s)
        lo, hi = self._ranges(scores)
        kernels.affine_volume(const, coef, lo.astype(np.float32), hi.astype(np.float32),
                              *_three([flat[i] for i in scores]), out)

    def _ranges(self, indices):
        """(lo, hi) float64 of the given inputs' ranges."""
        return tuple(np.array([self.inputs[i].range[j] for i in indices], np.float64)
                     for j in (0, 1))

    def _affine_nodes(self, per_region, tolerance):
        """The constant and coefficients (1 + K rows) on AFFINE_NODES uniform nodes of the
        range of the only confidence, when linear reading between them stays within
        ``tolerance`` of the output range: twice its deviation at every cell's middle
        (where a smooth stretch strays most, and a term's corner inside the cell at least
        half as much as at the corner) is held to it; a term that jumps, as a linzmf whose
        corners meet, fails. Else None."""
        key = ("affine", per_region, float(tolerance))
        if key not in self._grids:
            table = None
            if per_region.count(True) == 1:
                c = per_region.index(True)
                lo, hi = self.inputs[c].range
                at = np.linspace(lo, hi, AFFINE_NODES)
                mid = 0.5 * (at[:-1] + at[1:])
                table = np.vstack(self._affine_coefficients(
                    [at if i == c else None for i in range(len(per_region))], AFFINE_NODES))
                exact = np.vstack(self._affine_coefficients(
                    [mid if i == c else None for i in range(len(per_region))], mid.size))
                read = 0.5 * (table[:, :-1] + table[:, 1:])
                dev = np.abs(exact - read)
                dev[np.isnan(exact) & np.isnan(read)] = 0.0
                reach = [1.0] + [max(abs(v) for v in self.inputs[i].range)
                                 for i, r in enumerate(per_region) if not r]
                span = (self.outputs[0].range[1] - self.outputs[0].range[0]) or 1.0
                worst = np.nan_to_num((dev * np.array(reach)[:, None]).sum(axis=0), nan=np.inf).max()
                # a corner of a piecewise-linear term inside a cell strays most at the corner,
                # and the middle sees at least half of that
                if not 2.0 * worst <= tolerance * span:
                    table = None
            self._grids[key] = table
        return self._grids[key]

    def _affine_coefficients(self, values, n):
        """(constant, coefficient of each score input) of the first output at n regions;
        ``values`` holds each per-region input's values, None for a score input."""
        zeros = np.zeros(n)     # the rules read no score: a placeholder of the right length
        xs, nan = [], np.zeros(n, bool)
        for v, x in zip(self.inputs, values):
            if x is None:
                xs.append(zeros)
                continue
            x = x.astype(np.float64)
            nan |= np.isnan(x)
            xs.append(np.clip(np.nan_to_num(x, nan=v.range[0]), *v.range))
        heights, den = self._sugeno_heights(0, self.firing(xs))
        region = [i for i, x in enumerate(values) if x is not None]
        scores = [i for i, x in enumerate(values) if x is None]
        num, nums = np.zeros(n), np.zeros((len(scores), n))
        for term, w in heights:
            p = term.params
            if term.kind == "constant":
                num += w * p[0]
                continue
            num += w * (p[-1] + sum(p[i] * xs[i] for i in region))
            for row, i in enumerate(scores):
                nums[row] += w * p[i]
        if self.defuzz != "wtsum":  # where no rule fires: the no-fire constant, no share of a score
            fired = den > 0
            inv = np.divide(1.0, den, out=np.zeros(n), where=fired)
            num = np.where(fired, num * inv, self._no_fire_value(self.outputs[0]))
            nums *= inv
        return np.where(nan, np.nan, num), nums

    def separable_inputs(self, per_region: tuple[bool, ...]):
        """The separable path's tables when the first output is a sum of functions of one
        score input each over a sum of such functions: a zero-order Sugeno system whose
        rules deciding it read one input each, a score (not ``per_region``), through a
        piecewise-linear term without a hedge (NOT before it is allowed), with no hedge or NOT
        on the consequent, at most three score inputs. Each such sum is then piecewise linear in
        its input, with knots at its terms' corners, and the output is rated exactly per
        voxel by kernels.separable_volume; checked against the exact path on seeded points
        when built. None when the system is not of this shape."""
        key = ("separable", per_region)
        if key not in self._grids:
            self._grids[key] = self._separable_tables(per_region)
        return self._grids[key]

    def _separable_tables(self, per_region):
        if self.kind != "sugeno":
            return None
        scores = [i for i, r in enumerate(per_region) if not r]
        if not 1 <= len(scores) <= 3:
            return None
        out = self.outputs[0]
        by_input = {i: [] for i in scores}
        n_out = len(self.inputs)
        for rule in self.rules:
            c = rule.consequent[0]
            if c == 0:
                continue
            read = [(i, t) for i, t in enumerate(rule.antecedent) if t]
            term = out.terms[abs(c) - 1]
            if (c < 0 or rule.hedge(n_out) != 1.0 or term.kind != "constant" or len(read) != 1
                    or per_region[read[0][0]] or rule.hedge(read[0][0]) != 1.0):
                return None
            i, t = read[0]
            mf = self.inputs[i].terms[abs(t) - 1]
            if mf.kind not in PIECEWISE_LINEAR:
                return None
            by_input[i].append((mf, t < 0, rule.weight, term.params[0]))
        lo, hi = self._ranges(scores)
        knots, parts, dmax = [], [], 0.0
        for row, i in enumerate(scores):
            ks = sorted({float(k) for mf, _, _, _ in by_input[i] for k in as_trapezoid(mf.kind, mf.params)
                         if lo[row] < k < hi[row]})
            knots.append(ks)
            at = np.array([lo[row], *ks, hi[row]])
            nv, dv = np.zeros(at.size), np.zeros(at.size)
            for mf, negated, weight, value in by_input[i]:
                mu = mf.degree(at)
                mu = 1.0 - mu if negated else mu
                nv += weight * value * mu
                dv += weight * mu
            parts.append([_abs_form(at, nv), _abs_form(at, dv)])
            dmax += float(np.max(np.abs(dv)))
        width = max(1, max(len(k) for k in knots))
        table_knots = np.zeros((len(scores), width))
        num = np.zeros((len(scores), 2 + width))
        den = np.zeros((len(scores), 2 + width))
        for row, ks in enumerate(knots):
            table_knots[row, :len(ks)] = ks
            num[row, :2 + len(ks)] = parts[row][0]
            den[row, :2 + len(ks)] = parts[row][1]
        # the sums of the abs form (float64) leave about 1e-15 of the largest denominator
        # where the exact one is 0 (no rule fires)
        floor = 1e-12 * max(dmax, 1e-30)
        tables = (lo, hi, table_knots, num, den, floor)
        # a term that jumps (corners that meet) is not continuous: the check finds it
        rng = np.random.default_rng(0)
        pts = [rng.uniform(a, b, 20_000).astype(np.float32) for a, b in zip(lo, hi)]
        full = [np.full(20_000, self.inputs[i].range[0]) for i in range(len(self.inputs))]
        for row, i in enumerate(scores):
            full[i] = pts[row]
        want = self.evaluate_exact(*full)
        want = want[0] if isinstance(want, tuple) else want
        got = np.empty((1, 20_000), np.float32)
        self._separable_kernel(tables, [p[None] for p in pts], got)
        span = (out.range[1] - out.range[0]) or 1.0
        # where the rules' total firing is within the floor of 0 the exact ratio is 0 / 0 in
        # the limit: the kernel gives the no-fire value there, as the exact path does at 0
        fired = self.firing(self._prepare(full)[0]).sum(axis=0) > 2.0 * floor
        same_nan = np.array_equal(np.isnan(want), np.isnan(got[0]))
        dev = np.abs(got[0] - want)[fired]
        if not same_nan or not np.nanmax(dev, initial=0.0) <= 1e-5 * span:
            return None
        return tables

    def _separable_kernel(self, tables, planes, out):
        lo, hi, knots, num, den, floor = tables
        constant = not np.any(den[:, 1:]) and float(den[:, 0].sum()) > floor
        if len(planes) == 2 and knots.shape[1] <= 4 and constant and self.defuzz == "wtaver":
            # float32 is enough here: with a constant denominator no ratio magnifies rounding
            k4 = np.zeros((2, 4), np.float32)
            n4 = np.zeros((2, 6), np.float32)
            k4[:, :knots.shape[1]] = knots
            n4[:, :num.shape[1]] = num
            kernels.separable2_volume(lo.astype(np.float32), hi.astype(np.float32), k4, n4,
                                      np.float32(1.0 / den[:, 0].sum()), *planes, out)
            return
        no_fire = self._no_fire_value(self.outputs[0])
        kernels.separable_volume(lo, hi, knots, num, den, self.defuzz == "wtsum",
                                 float(no_fire), floor, *_three(planes), out)

    def grid(self, per_region: tuple[bool, ...], tolerance: float = TABLE_TOLERANCE):
        """The grid table (see ``fuzzy.grid``) for score-volume inputs, of which ``per_region``
        marks those given once per region, when one serves within ``tolerance``; else None.
        Built once per shape of inputs and tolerance, and kept on disk between processes
        (``fuzzy.grid.cache_folder``)."""
        key = (per_region, float(tolerance))
        if key not in self._grids:
            self._grids[key] = grid_table.cached_build(self, per_region, tolerance)
        return self._grids[key]

    @staticmethod
    def _lookup(comp: CompiledPath, inputs):
        arrays = np.broadcast_arrays(*[np.asarray(x, dtype=np.float64) for x in inputs])
        shape = arrays[0].shape
        flat = [np.ascontiguousarray(a.ravel()) for a in arrays]
        results = []
        for table in comp.outputs:
            out = np.empty(flat[0].shape[0])
            if len(flat) == 1:
                out = np.interp(flat[0], comp.lo[0] + comp.step[0] * np.arange(table.shape[0]), table)
                out[np.isnan(flat[0])] = np.nan
            elif len(flat) == 2:
                kernels.lut2(table, comp.lo[0], comp.step[0], comp.lo[1], comp.step[1],
                             flat[0], flat[1], out)
            else:
                kernels.lut3(table, comp.lo, comp.step, np.ascontiguousarray(np.stack(flat, 1)), out)
            results.append(out.reshape(shape))
        return results[0] if len(results) == 1 else tuple(results)

    # -- compiled path -----------------------------------------------------------------
    def compile(self, nodes: int | None = None, check: int = 100000, seed: int = 0) -> CompiledPath:
        """Tabulate the exact path on a grid over the inputs; measure the error off the nodes.

        Default nodes per input: 4097 (1 input), 769 (2), 129 (3). The error is measured at
        ``check`` seeded random points plus the centres of a sub-grid of cells.
        """
        if self._compiled is not None and nodes is None:
            return self._compiled
        t0 = time.perf_counter()
        n_in = len(self.inputs)
        if n_in > 3:
            raise FuzzyError(f"{self.name}: not tabulated: the lookup table covers up to 3 inputs")
        n = nodes or self._aligned_nodes({1: 4097, 2: 769, 3: 129}[n_in])
        work = self._table_work(n ** n_in)
        if work > TABLE_WORK:
            raise FuzzyError(f"{self.name}: not tabulated: {n ** n_in} nodes x "
                             f"{work / n ** n_in:.3g} operations each would take minutes")
        axes = [np.linspace(v.range[0], v.range[1], n) for v in self.inputs]
        grids = np.meshgrid(*axes, indexing="ij")
        exact = self.evaluate_exact(*grids)
        tables = [np.ascontiguousarray(e) for e in (exact if isinstance(exact, tuple) else (exact,))]
        lo = np.array([v.range[0] for v in self.inputs], float)
        step = np.array([(v.range[1] - v.range[0]) / (n - 1) for v in self.inputs], float)
        comp = CompiledPath(tables, lo, step, np.nan, 0.0, (n,) * n_in)
        self._compiled = comp
        rng = np.random.default_rng(seed)
        pts = [rng.uniform(v.range[0], v.range[1], check) for v in self.inputs]
        centres = np.meshgrid(*[(a[:-1] + a[1:])[:: max(1, n // 64)] / 2 for a in axes], indexing="ij")
        pts = [np.concatenate([p, c.ravel()]) for p, c in zip(pts, centres)]
        ref = self.evaluate_exact(*pts)
        got = self._lookup(comp, pts)
        refs = ref if isinstance(ref, tuple) else (ref,)
        gots = got if isinstance(got, tuple) else (got,)
        err = max(float(np.nanmax(np.abs(r - g))) if np.isfinite(r).any() else 0.0
                  for r, g in zip(refs, gots))
        comp.max_error = err
        comp.seconds = time.perf_counter() - t0
        return comp

    def _table_work(self, nodes: int) -> float:
        """Rough count of the operations that building a table of ``nodes`` costs: outputs
        whose terms are not piecewise linear are sampled on GRID_POINTS points per node."""
        per = len(self.rules) * sum(len(v.terms) for v in self.inputs)
        for out in self.outputs:
            if self.kind == "sugeno":
                per += len(self.rules)
            elif (all(t.kind in PIECEWISE_LINEAR for t in out.terms) and not any(r.hedges for r in self.rules)
                  and self.agg_method in ("max", "sum") and self.imp_method in ("min", "prod")):
                per += 40 * len(out.terms)
            else:
                per += GRID_POINTS * len(out.terms)
        return float(nodes) * per

    def _aligned_nodes(self, target: int) -> int:
        """A node count near ``target`` that puts the inputs' term breakpoints on nodes.

        Interpolation is exact along kinks that lie on grid lines, so aligning them removes
        most of the table's error.
        """
        fractions = []
        for v in self.inputs:
            lo, hi = v.range
            for t in v.terms:
                for p in t.params:
                    if lo < p < hi:
                        fractions.append((p - lo) / (hi - lo))
        if not fractions:
            return target
        fr = np.array(fractions)
        best, best_miss = target, np.inf
        for n in range(int(target * 0.8), int(target * 1.2) + 1):
            steps = fr * (n - 1)
            miss = float(np.abs(steps - np.rint(steps)).max())
            if miss < best_miss - 1e-9:
                best, best_miss = n, miss
        return best

    # -- description -------------------------------------------------------------------
    def rule_text(self, rule: Rule) -> str:
        def side(variables, idx, first):
            parts = []
            for k, (v, t) in enumerate(zip(variables, idx)):
                if t:
                    h = rule.hedge(first + k)
                    word = "" if h == 1.0 else HEDGE_WORDS.get(h, f"hedge^{h:g}") + " "
                    parts.append(f"{v.name} is {'not ' if t < 0 else ''}{word}{v.terms[abs(t) - 1].name}")
            return parts

        conn = f" {rule.connection} "
        text = f"if {conn.join(side(self.inputs, rule.antecedent, 0))} then " + ", ".join(
            side(self.outputs, rule.consequent, len(self.inputs)))
        return text + (f" ({rule.weight:g})" if rule.weight != 1 else "")

    def describe(self) -> dict:
        """The system as plain data: operators, variables with their terms, rules as text."""
        def var(v):
            return {"name": v.name, "range": list(v.range),
                    "terms": [{"name": t.name, "mf": t.kind, "params": t.params} for t in v.terms]}

        return {"name": self.name, "type": self.kind, "and": self.and_method, "or": self.or_method,
                "implication": self.imp_method, "aggregation": self.agg_method,
                "defuzzifier": self.defuzz, "no_fire": self.no_fire,
                "inputs": [var(v) for v in self.inputs], "outputs": [var(v) for v in self.outputs],
                "rules": [self.rule_text(r) for r in self.rules]}

    def rule_table(self):
        """For two inputs and one output with one plain AND rule per pair of terms: (row
        variable, column variable, cells) with ``cells[i][j]`` the output term's name of row
        term i and column term j; else None."""
        if len(self.inputs) != 2 or len(self.outputs) != 1:
            return None
        a, b = self.inputs
        if len(self.rules) != len(a.terms) * len(b.terms) or any(r.hedges for r in self.rules):
            return None
        cell = {(r.antecedent[0], r.antecedent[1]): self.outputs[0].terms[abs(r.consequent[0]) - 1].name
                for r in self.rules if r.antecedent[0] > 0 and r.antecedent[1] > 0 and r.consequent[0] > 0}
        if len(cell) != len(self.rules):
            return None
        cells = [[cell[(i, j)] for j in range(1, len(b.terms) + 1)] for i in range(1, len(a.terms) + 1)]
        return a, b, cells

    def __eq__(self, other):
        if not isinstance(other, FuzzySystem):
            return NotImplemented
        keys = ("name", "kind", "and_method", "or_method", "imp_method", "agg_method", "defuzz",
                "no_fire", "inputs", "outputs", "rules")
        return all(getattr(self, k) == getattr(other, k) for k in keys)

    def __repr__(self):
        return (f"FuzzySystem({self.name!r}, {self.kind}, {len(self.inputs)} inputs, "
                f"{len(self.outputs)} outputs, {len(self.rules)} rules)")
