"""Fuzzy inference systems (Mamdani and Sugeno): the model, its checks, rule firing, the exact
path and a description; the compiled table is in ``compiled``, score volumes in ``volume``."""
from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from . import compiled, kernels, norms, volume
from .compiled import TABLE_TOLERANCE, CompiledPath
from .errors import FuzzyError
from .membership import PIECEWISE_LINEAR, SUGENO, as_trapezoid, check_params, evaluate_mf
from .volume import EXACT_LIMIT

AND_METHODS = tuple(norms.TNORMS)          # MATLAB's min and prod, and Octave's T-norms
OR_METHODS = tuple(norms.SNORMS)           # max and probor, and Octave's S-norms
IMP_METHODS = tuple(norms.TNORMS)
AGG_METHODS = tuple(norms.AGGREGATIONS)
MAMDANI_DEFUZZ = ("centroid", "bisector", "mom", "som", "lom")
SUGENO_DEFUZZ = ("wtaver", "wtsum")
GRID_POINTS = 100001  # exact path for terms that are not piecewise linear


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
        # tables built from the system (compiled, grid, affine, separable), by kind and arguments
        self.derived: dict = {}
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

    def prepare(self, inputs):
        """Flattened inputs clipped to their ranges (NaN as the low end), the shape, the NaN mask."""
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

    def no_fire_value(self, out: Variable) -> float:
        """The output's value where no rule fires."""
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
        no_fire = self.no_fire_value(out)
        N = strengths.shape[1]
        if not sets:
            return np.full(N, no_fire)
        levels = np.ascontiguousarray(np.stack([s[3] for s in sets], axis=1))
        piecewise = all(out.terms[t].kind in PIECEWISE_LINEAR and h == 1.0 for t, _, h, _ in sets)
        if (points is None and piecewise and self.agg_method in ("max", "sum")
                and self.imp_method in ("min", "prod")):
            pxs, pys, pn = self._polylines(out, sets)
            return kernels.defuzz_exact_batch(     # floats: integers compile a kernel of their own
                pxs, pys, pn, levels, kernels.IMP_MIN if self.imp_method == "min" else kernels.IMP_PROD,
                kernels.AGG_MAX if self.agg_method == "max" else kernels.AGG_SUM,
                kernels.DEFUZZ_CODES[self.defuzz], *map(float, out.range), float(no_fire))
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
        no_fire = self.no_fire_value(out)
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

    def sugeno_heights(self, o, strengths):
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
                            self.no_fire_value(self.outputs[o]))

    def _sugeno(self, o, strengths, xs):
        heights, den = self.sugeno_heights(o, strengths)
        num = np.zeros(strengths.shape[1])
        for term, w in heights:
            if term.kind == "constant":
                num += w * term.params[0]
            else:
                num += w * (term.params[-1] + sum(p * x for p, x in zip(term.params[:-1], xs)))
        return self._sugeno_divide(o, num, den)

    def evaluate_exact(self, *inputs, points=None):
        flat, shape, nan = self.prepare(inputs)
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
        """The compiled table when it serves within ``tolerance``, else None (``compiled.table``)."""
        return compiled.table(self, tolerance)

    def note(self, line: str) -> None:
        """Say ``line`` on stderr, once per system."""
        if line not in self._noted:
            self._noted.add(line)
            print(f"fusionstereo: {line}", file=sys.stderr, flush=True)

    def clear_derived(self) -> None:
        """Forget the tables built from this system (its numbers were changed)."""
        self.derived, self._noted = {}, set()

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
        return compiled.lookup(comp, inputs)

    def rate(self, *inputs, tolerance=TABLE_TOLERANCE, exact_limit=EXACT_LIMIT) -> np.ndarray:
        """The first output for score volumes (D x ... per voxel, 1 x ... per region), float32
        D x ...; the fastest path within ``tolerance`` serves (``volume.rate``)."""
        return volume.rate(self, *inputs, tolerance=tolerance, exact_limit=exact_limit)

    # -- compiled path -----------------------------------------------------------------
    def compile(self, nodes: int | None = None, check: int = 100000, seed: int = 0) -> CompiledPath:
        """The compiled lookup table, built once (``compiled.compile_table``)."""
        return compiled.compile_table(self, nodes, check, seed)

    def exact_work(self) -> float:
        """Rough count of the operations of one exact evaluation (what a compiled table's
        node costs): outputs whose terms are not piecewise linear take GRID_POINTS samples."""
        per = len(self.rules) * sum(len(v.terms) for v in self.inputs)
        for out in self.outputs:
            if self.kind == "sugeno":
                per += len(self.rules)
            elif (all(t.kind in PIECEWISE_LINEAR for t in out.terms) and not any(r.hedges for r in self.rules)
                  and self.agg_method in ("max", "sum") and self.imp_method in ("min", "prod")):
                per += 40 * len(out.terms)
            else:
                per += GRID_POINTS * len(out.terms)
        return float(per)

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
