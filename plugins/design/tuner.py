"""The ``optuna`` design: model-based optimisation by optuna's samplers, asked and told in
batches by the study runner.

Samplers: ``tpe`` (tree-structured Parzen estimator, one or several responses), ``cmaes``
(CMA-ES, through the ``cmaes`` package; one response, numeric factors), ``nsga2`` (NSGA-II,
several responses: a Pareto front), ``random``. None needs torch. Every sampler is seeded by
the study, so a replay of the same tells asks for the same trials. Factors: a range (float,
or integer where the factor binds an int parameter), ``scale = "log"``, or ``levels``
(categorical, or a numeric list to choose from).
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from fusionstereo import (
    AnalysisResult,
    Design,
    Optimum,
    Param,
    ParameterError,
    Proposal,
    Search,
    SummaryTable,
)
from fusionstereo.stats import plots


def _optuna():
    import optuna  # deferred: optuna takes a second to import; only a study that uses it pays
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _distribution(optuna, f):
    d = optuna.distributions
    if f.levels:
        return d.CategoricalDistribution(list(f.levels))
    if f.integer:
        lo, hi = math.ceil(f.low), math.floor(f.high)
        if lo > hi:
            raise ParameterError(f"design 'optuna': factor {f.name!r} binds an integer parameter "
                                 f"and its range [{f.low:g}, {f.high:g}] holds no integer")
        return d.IntDistribution(lo, hi, log=f.log)
    return d.FloatDistribution(f.low, f.high, log=f.log)


class OptunaDesign(Design):
    """Trials proposed by an optuna sampler from the responses of the trials before."""

    name = "optuna"
    adaptive = True
    summary = "adaptive: optuna's TPE, CMA-ES or NSGA-II (Pareto front) in seeded batches"
    parameters = {
        "sampler": Param(str, "tpe", "tpe, cmaes, nsga2 (several responses) or random",
                         choices=("tpe", "cmaes", "nsga2", "random")),
        "batch": Param(int, 2, "trials asked for at once (run in parallel)", min=1, max=1000),
        "startup": Param(int, 8, "random trials before TPE or CMA-ES use a model", min=0,
                         max=10000),
        "population": Param(int, 8, "NSGA-II population size", min=2, max=10000),
        "enqueue": Param(list, None, "settings tried first, in order (e.g. the shipped "
                         "default): [{factor = value, ...}]", nullable=True),
    }

    def search(self, factors, goals, seed=0):
        if self.sampler == "cmaes":
            if len(goals) > 1:
                raise ParameterError("design 'optuna': the cmaes sampler optimises one response; "
                                     f"this experiment has {len(goals)} (use nsga2 or tpe)")
            if any(f.categorical for f in factors):
                raise ParameterError("design 'optuna': the cmaes sampler needs numeric factors")
        names = [f.name for f in factors]
        for k, point in enumerate(self.enqueue or []):
            if not isinstance(point, dict) or sorted(point) != sorted(names):
                raise ParameterError(f"design 'optuna': enqueue[{k}] must set every factor "
                                     f"({', '.join(names)}), got {point!r}")
            for f in factors:
                v = point[f.name]
                bad = (v not in f.levels) if f.levels else not (
                    isinstance(v, (int, float)) and not isinstance(v, bool) and f.low <= v <= f.high)
                if bad:
                    raise ParameterError(f"design 'optuna': enqueue[{k}].{f.name} = {v!r} is "
                                         "outside the factor's levels or range")
                # the sampler would be told a value its integer distribution cannot hold,
                # while the run took the nearest integer
                if f.integer and not f.levels and v != round(v):
                    raise ParameterError(f"design 'optuna': enqueue[{k}].{f.name} = {v!r}: the "
                                         "factor binds an integer parameter; expected an integer")
        if self.sampler == "nsga2" and len(goals) < 2:
            raise ParameterError("design 'optuna': nsga2 is for two or more responses; with one, "
                                 "use tpe or cmaes")
        return OptunaSearch(self, factors, goals, seed)


class OptunaSearch(Search):
    def __init__(self, design, factors, goals, seed):
        optuna = _optuna()
        self.factors, self.goals, self.design = list(factors), dict(goals), design
        self.names = list(goals)
        self.directions = ["maximize" if g.get("goal") == "maximize" else "minimize"
                           for g in goals.values()]
        s = optuna.samplers
        sampler = {
            "tpe": lambda: s.TPESampler(seed=seed, n_startup_trials=design.startup,
                                        constant_liar=design.batch > 1),
            "cmaes": lambda: s.CmaEsSampler(seed=seed, n_startup_trials=design.startup),
            "nsga2": lambda: s.NSGAIISampler(seed=seed, population_size=design.population),
            "random": lambda: s.RandomSampler(seed=seed),
        }[design.sampler]()
        self.study = optuna.create_study(directions=self.directions, sampler=sampler)
        self.dists = {f.name: _distribution(optuna, f) for f in self.factors}
        for point in design.enqueue or []:
            self.study.enqueue_trial(dict(point))
        self.pending: list = []
        self.history: list[dict] = []

    def ask(self):
        self.pending = [self.study.ask(self.dists) for _ in range(self.design.batch)]
        return [Proposal(dict(t.params), kind="trial", stage="search") for t in self.pending]

    def _value(self, name, observed):
        goal = self.goals[name]
        v = observed[name]
        return abs(v - float(goal["target"])) if goal.get("goal") == "target" else v

    def tell(self, proposals, observed):
        state = _optuna().trial.TrialState
        for trial, obs in zip(self.pending, observed):
            values = None if obs is None else [self._value(n, obs) for n in self.names]
            if values is None or not all(np.isfinite(values)):
                self.study.tell(trial, state=state.FAIL)
                values = [np.nan] * len(self.names)
            else:
                self.study.tell(trial, values if len(values) > 1 else values[0])
            self.history.append({"trial": trial.number + 1, **trial.params,
                                 **dict(zip(self._objectives(), values))})
        self.pending = []

    def _objectives(self) -> list[str]:
        return [f"|{n} - target|" if self.goals[n].get("goal") == "target" else n
                for n in self.names]

    def result(self, out=None):
        import pandas as pd  # deferred: pandas loads when a design runs, not when it is listed
        res = AnalysisResult()
        complete = [t for t in self.study.trials if t.values is not None]
        if not complete:
            return None
        hist = pd.DataFrame(self.history)
        objectives = self._objectives()
        res.tables["history"] = hist
        res.captions["history"] = ("Optimisation history: each trial's settings and the "
                                   "objective values told to the sampler")
        imp = self._importances(objectives, res)
        if len(self.names) == 1:
            best = self.study.best_trial
            front = [best]
        else:
            front = self.study.best_trials
            res.tables["pareto_front"] = hist[hist["trial"].isin([t.number + 1 for t in front])]
            res.captions["pareto_front"] = ("The Pareto front: trials no other trial beats on "
                                            "every response")
            best = self._knee(front)
        settings = dict(best.params)
        predicted = {n: float(v) for n, v in zip(self.names, best.values)
                     if self.goals[n].get("goal") != "target"}
        res.optimum = Optimum(settings, predicted, float(best.values[0]), objectives[0],
                              interval_note="the optimum is the best observed trial, not a "
                                            "model's prediction")
        res.summary = {"sampler": self.design.sampler, "trials": len(self.study.trials),
                       "complete": len(complete), "best_trial": best.number + 1,
                       "best": settings, "values": dict(zip(objectives, best.values)),
                       "pareto_front": len(front)}
        res.summary_tables["optuna"] = _summary_table(self.design.sampler, best, objectives,
                                                         settings, len(self.study.trials))
        if out is not None:
            Path(out).mkdir(parents=True, exist_ok=True)
            res.figures["history"] = plots.optimisation_history(
                hist, objectives, self.directions, Path(out) / "history.png")
            res.captions["history_figure"] = "Objective per trial and the best so far"
            if imp is not None:
                res.figures["importances"] = plots.importances(imp, Path(out) / "importances.png")
            if len(objectives) >= 2:
                res.figures["pareto_front"] = plots.pareto_front(
                    hist, objectives[0], objectives[1], [t.number + 1 for t in front],
                    best.number + 1, Path(out) / "pareto_front.png")
                res.captions["pareto_front"] = (f"Trials over {objectives[0]} and {objectives[1]}: "
                                                "the Pareto front and the point confirmed")
            res.captions["importances"] = "Each factor's importance to each objective (PED-ANOVA)"
        return res

    def _importances(self, objectives, res):
        """PED-ANOVA importances (optuna's evaluator that needs no scikit-learn), one column
        per objective; None with a note where too few trials finished."""
        import pandas as pd  # deferred: pandas loads when a design runs, not when it is listed
        optuna = _optuna()
        cols = {}
        for k, name in enumerate(objectives):
            # PED-ANOVA ranks the trials of low target values: a maximised one is negated
            sign = -1.0 if self.directions[k] == "maximize" else 1.0
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    ev = optuna.importance.PedAnovaImportanceEvaluator()
                    cols[name] = optuna.importance.get_param_importances(
                        self.study, evaluator=ev, normalize=True,
                        target=lambda t, k=k, sign=sign: sign * t.values[k])
            except (ValueError, RuntimeError, ZeroDivisionError) as exc:
                res.summary.setdefault("notes", []).append(f"importances of {name}: {exc}")
        if not cols:
            return None
        table = pd.DataFrame({"factor": [f.name for f in self.factors]})
        for name, imp in cols.items():
            table[name] = [float(imp.get(f.name, 0.0)) for f in self.factors]
        res.tables["importances"] = table
        res.captions["importances"] = ("Factor importances per objective (PED-ANOVA over the "
                                       "better trials; normalised to sum to 1)")
        return table

    def _knee(self, front):
        """The Pareto trial nearest the ideal point once each objective is scaled to [0, 1]
        over the front (its minimum is 0 whatever the direction)."""
        v = np.array([t.values for t in front], float)
        sign = np.array([1.0 if d == "minimize" else -1.0 for d in self.directions])
        w = v * sign
        span = np.ptp(w, axis=0)
        z = (w - w.min(axis=0)) / np.where(span > 0, span, 1.0)
        return front[int(np.argmin(np.linalg.norm(z, axis=1)))]


def _summary_table(sampler, best, objectives, settings, trials):
    return SummaryTable("Optuna: the best trial", [
        {"sampler": sampler, "trials": trials, "best trial": best.number + 1, **settings,
         **dict(zip(objectives, map(float, best.values)))}])
