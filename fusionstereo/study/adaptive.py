"""The study runner's loop for adaptive designs (``fusionstereo.kinds.design``).

Ask the design for a batch, run what the store lacks (through the study's executor, store
and stage cache: a batch runs in parallel), tell the design the batch's responses, and go on
until the budget of trials is spent, the design stops by itself, or the time limit ends this
invocation between batches. Nothing of a search is kept but the runs: a resumed study builds
a new search from the seed and replays the asks and tells of the batches in the store (their
runs have the same ids, so nothing is computed again), then proposes what the unbroken study
would have.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..matching.io import safe_name
from .analysis import Outcome
from .expand import Run, coded_settings, expand_runs, goals_of
from .schema import Experiment, Study, StudyError


@dataclass
class SearchRecord:
    """What the runner did with one adaptive experiment's search."""

    search: object
    trials: int = 0
    batches: int = 0
    stopped: str = ""
    refused: list = field(default_factory=list)     # proposals a stage refused, with why
    history: list = field(default_factory=list)     # per trial: batch, settings, observed


def observed_means(exp: Experiment, runs: list[Run], results: dict) -> dict | None:
    """Each response's mean over a proposal's finished runs (conditions x pairs x seeds);
    None when none of them finished."""
    ok = [results[r.id]["metrics"] for r in runs
          if results.get(r.id, {}).get("status") == "ok" and results[r.id].get("metrics")]
    if not ok:
        return None
    out = {}
    for name, resp in exp.responses.items():
        vals = [float(m[resp.column]) for m in ok if m.get(resp.column) is not None]
        out[name] = float(np.mean(vals)) if vals else float("nan")
    return out


def drive(study: Study, exp: Experiment, reg, results_of, run_batch=None, started=None,
          note=None) -> tuple[list[Run], SearchRecord]:
    """Every design run of an adaptive experiment, asking and telling batch by batch.

    ``results_of(ids) -> {id: result}`` reads the store; ``run_batch(runs)`` computes what
    the store lacks (None: only replay what the store holds, as ``fusionstereo report``
    does, stopping at the first batch it does not hold whole). ``started``: when this
    invocation began (``time.perf_counter()``), for the budget's time limit.
    """
    search = exp.design.search(exp.factors, goals_of(exp), seed=study.seed)
    rec = SearchRecord(search)
    budget = exp.budget.get("trials", 20)
    limit = exp.budget.get("time_limit")
    runs: list[Run] = []
    row, fresh = 1, 0       # fresh: batches computed by this invocation
    while True:
        if rec.trials >= budget:
            rec.stopped = f"the budget of {budget} trials is spent"
            break
        batch = list(search.ask())[: budget - rec.trials]
        if not batch:
            rec.stopped = "the design stopped by itself"
            break
        per, batch_runs, refused = [], [], []
        for k, p in enumerate(batch):
            try:
                rs = expand_runs(study, exp, [p.settings], "design", [p.kind],
                                 [coded_settings(exp, p.settings)], reg, keep_rows=[1],
                                 start=row + k, stages=[p.stage], blocks=[p.block])
            except StudyError as exc:      # a stage refused the settings: told as None
                refused.append({"trial": row + k, "batch": rec.batches + 1, **p.settings,
                                "reason": str(exc).rsplit(": ", 1)[-1]})
                rs = []
            per.append(rs)
            batch_runs += rs
        stored = results_of({r.id for r in batch_runs})
        replayed = all(r.id in stored for r in batch_runs)
        if run_batch is None and not replayed:
            rec.stopped = (f"incomplete: the store holds {rec.batches} whole batch(es); "
                           "`fusionstereo run` goes on")
            break
        if (not replayed and fresh and limit is not None and started is not None
                and time.perf_counter() - started > limit):
            # a batch the store holds is replayed whatever the time, and every invocation
            # computes at least one new batch: only new work waits
            rec.stopped = (f"the time limit of {limit:g} s ended this invocation after "
                           f"{rec.trials} trials; running the study again goes on")
            if note is not None:
                note(f"{exp.name}: {rec.stopped}")
            break
        if run_batch is not None:
            run_batch(batch_runs)          # a replayed batch: only runs that failed again
            fresh += not replayed
        results = results_of({r.id for r in batch_runs})
        rec.refused += refused
        observed = [observed_means(exp, rs, results) if rs else None for rs in per]
        search.tell(batch, observed)
        rec.batches += 1
        for k, (p, obs) in enumerate(zip(batch, observed)):
            rec.history.append({"trial": row + k, "batch": rec.batches, "stage": p.stage,
                                "block": p.block, "kind": p.kind, **p.settings,
                                **(obs or {}), "ran": obs is not None})
        rec.trials += len(batch)
        row += len(batch)
        runs += batch_runs
    return runs, rec


def search_outcome(exp: Experiment, rec: SearchRecord, out) -> Outcome:
    """The search's own result (its tables, figures, optimum) as an outcome of the
    experiment, first of its outcomes, so that its optimum is the experiment's."""
    o = Outcome(exp.name, exp.design_name, "across-conditions", "all",
                responses=list(exp.responses))
    o.notes.append(f"{rec.trials} trials in {rec.batches} batch(es): {rec.stopped}")
    if rec.refused:
        o.notes.append(f"{len(rec.refused)} proposal(s) refused by a stage (told as failed)")
    fig_dir = None if out is None else out / "figures" / safe_name(exp.name) / "all" / exp.design_name
    try:
        o.result = rec.search.result(fig_dir)
    except Exception as exc:   # a design plugin's bug must not lose the runs or the report
        o.error = f"{type(exc).__name__}: {exc}"
    if o.result is not None:
        # as it would run: an integer parameter's nearest integer
        def as_run(values):
            return {k: exp.bindings[k].coerce(v) if k in exp.bindings and isinstance(v, float)
                    else v for k, v in values.items()}
        if o.result.optimum is not None:
            o.result.optimum.settings = as_run(o.result.optimum.settings)
        for table in o.result.summary_tables.values():
            table.rows = [as_run(r) for r in table.rows]
    if o.result is not None:
        o.result.tables.setdefault("trials", pd.DataFrame(rec.history))
        o.result.captions.setdefault("trials", "Every trial the design asked for, batch by batch, "
                                     "with each response's mean over conditions, pairs and seeds")
        if rec.refused:
            o.result.tables["refused"] = pd.DataFrame(rec.refused)
            o.result.captions["refused"] = "Proposals whose settings a stage refused"
    return o


def drive_all(state, store, reg, out, run_batch=None, started=None, note=None) -> None:
    """Every adaptive experiment of ``state.study``: its runs into ``state.design``, its
    search's outcome into ``state.searches``; with ``run_batch``, the store's list of the
    study's runs is brought up to date (a changed study file is judged against it)."""
    adaptive = [e for e in state.study.experiments if e.adaptive]
    for exp in adaptive:
        runs, rec = drive(state.study, exp, reg, store.results, run_batch, started, note)
        state.design[exp.name] = runs
        state.searches[exp.name] = search_outcome(exp, rec, out)
    if adaptive and run_batch is not None:
        store.set_meta(design_ids=sorted({r.id for rs in state.design.values() for r in rs}))
