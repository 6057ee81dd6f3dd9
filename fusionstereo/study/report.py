"""report.html (self-contained: figures embedded), tables/*.csv and results.json of a study."""
from __future__ import annotations

import base64
import html
import json
import time
from pathlib import Path

import pandas as pd

from ..matching.compare import views_figure
from ..matching.conditions import apply_condition
from ..matching.io import atomic_path, safe_name
from ..matching.io import jsonable as _clean
from .worker import decode_map


def _img(path) -> str:
    p = Path(path)
    if not p.is_file():
        return f"<p class=err>missing figure {html.escape(str(p))}</p>"
    data = base64.b64encode(p.read_bytes()).decode()
    return f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(p.stem)}"><figcaption>{html.escape(p.name)}</figcaption></figure>'


def _table(df: pd.DataFrame, index=False) -> str:
    return df.to_html(index=index, float_format=lambda v: f"{v:.4g}", border=0, classes="t", na_rep="")


def _write_csv(df, path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False)
    return path


def runs_table(state) -> pd.DataFrame:
    rows = []
    for runs in list(state.design.values()) + list(state.validation.values()):
        for r in runs:
            res = state.results.get(r.id, {})
            row = {"experiment": r.experiment, "phase": r.phase, "row": r.row, "kind": r.kind,
                   **{f"factor:{k}": v for k, v in r.factors.items()}, "condition": r.condition,
                   "pair": r.pair, "replicate": r.replicate, "seed": r.seed, "run_id": r.id,
                   "status": res.get("status", "missing"), "error": res.get("error")}
            row.update({k: v for k, v in (res.get("metrics") or {}).items() if k != "pixels"})
            rows.append(row)
    return pd.DataFrame(rows)


def _views(state, out: Path, reg) -> dict[str, str]:
    """Per pair, the paper's Figure 3: left view, right view and disparity map per condition."""
    study = state.study
    spec = dict(study.dataset)
    dataset = reg.create("dataset", spec.pop("plugin"), spec, "data.dataset")
    # the disparity maps shown: the validation run at the optimum if there is one, else the
    # design centre (or first run) of the first experiment
    chosen = {}
    for runs in list(state.validation.values()) + list(state.design.values()):
        for r in runs:
            if r.keep_map and (r.pair, r.condition) not in chosen and (out / "maps" / f"{r.id}.npz").is_file():
                chosen[(r.pair, r.condition)] = r
    figures = {}
    for pid in study.pairs:
        base = dataset.load(pid)
        per = {}
        label = ""
        for cond in study.conditions:
            pair = apply_condition(base, cond, study.condition_specs.get(cond), reg, seed=study.seed,
                                   dataset=dataset, pair_id=pid)
            per[cond] = {"left": pair.left, "right": pair.right, "gt": pair.gt}
            r = chosen.get((pid, cond))
            if r is not None:
                per[cond]["disp"] = decode_map((out / "maps" / f"{r.id}.npz").read_bytes())
                label = f"{r.experiment} {r.kind} " + ", ".join(
                    f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.factors.items())
        figures[pid] = views_figure(pid, per, study.conditions, label, base.disparities,
                                    out / "figures" / "views" / f"{pid}.png")
    return figures


def write_report(state, out: Path, reg, summary) -> Path:
    study = state.study
    tables_dir = out / "tables"
    payload = {"study": {"name": study.name, "seed": study.seed, "file": str(study.path),
                         "description": study.description, "dataset": study.dataset,
                         "pairs": study.pairs, "conditions": study.conditions,
                         "method": study.method["params"] | {"plugin": study.method["plugin"]},
                         "executor": study.executor},
               "summary": {"runs": summary.runs, "computed": summary.computed,
                           "reused": summary.reused, "failed": summary.failed,
                           "optimum": summary.optimum},
               "experiments": {}, "failures": summary.failures,
               "analysis_errors": summary.analysis_errors}
    runs = runs_table(state)
    _write_csv(runs, tables_dir / "runs.csv")
    parts = [f"<h1>{html.escape(study.name)}</h1>",
             f"<p>{html.escape(study.description)}</p>" if study.description else "",
             "<h2>Study</h2>", _plugin_set(study, reg),
             f"<p>{summary.runs} distinct runs: {summary.computed} computed now, {summary.reused} "
             f"taken from the store or shared between design rows, <b>{summary.failed} failed</b>.</p>"]
    parts.append(_summary_html(state, tables_dir, payload))
    try:
        views = _views(state, out, reg)
        parts.append("<h2>Views and disparity maps per condition</h2>")
        parts += [_img(p) for p in views.values()]
    except Exception as exc:  # the views need the data; the rest of the report does not
        parts.append(f"<p class=err>views not drawn: {html.escape(f'{type(exc).__name__}: {exc}')}</p>")
    for exp in study.experiments:
        ej = payload["experiments"].setdefault(exp.name, {"analyses": []})
        parts.append(f"<h2>Experiment {html.escape(exp.name)}: design {html.escape(exp.design_name)}</h2>")
        design = runs[(runs["experiment"] == exp.name) & (runs["phase"] == "design")]
        if not design.empty:
            cols = [f"factor:{f.name}" for f in exp.factors]
            resp = exp.responses[next(iter(exp.responses))].column
            if resp in design.columns:
                wide = design.pivot_table(index=["row", "kind"] + cols, columns="condition", values=resp,
                                          aggfunc="mean").reset_index()
                wide.columns = [str(c).replace("factor:", "") for c in wide.columns]
                _write_csv(wide, tables_dir / f"{safe_name(exp.name)}__design.csv")
                parts.append(f"<h3>Runs ({html.escape(resp)}, mean over pairs and seeds)</h3>" + _table(wide))
                ej["design"] = _clean(wide.to_dict(orient="records"))
        for o in state.outcomes.get(exp.name, []) + state.validation_outcomes.get(exp.name, []):
            parts.append(_outcome_html(o, tables_dir, ej))
    fails = pd.DataFrame(summary.failures)
    parts.append("<h2>Failures</h2>" + (_table(fails) if not fails.empty else "<p>no run failed</p>"))
    if summary.analysis_errors:
        parts.append("<h3>Analyses that failed</h3>" + _table(pd.DataFrame(summary.analysis_errors)))
    parts.append("<h2>Timings</h2>" + _timings(state, runs, tables_dir, payload))
    with atomic_path(out / "results.json") as tmp:
        Path(tmp).write_text(json.dumps(_clean(payload), indent=1, default=str))
    doc = (f"<!doctype html><html><head><meta charset=utf-8><title>{html.escape(study.name)}</title>"
           f"<style>{CSS}</style></head><body>{''.join(parts)}"
           f"<footer>written {time.strftime('%Y-%m-%d %H:%M:%S')} by fusionstereo from {html.escape(str(out))}</footer>"
           "</body></html>")
    path = out / "report.html"
    with atomic_path(path) as tmp:
        Path(tmp).write_text(doc)
    return path


def summary_tables(state) -> dict[str, tuple[str, pd.DataFrame]]:
    """name -> (title, rows) of every summary table the analyses contributed, rows of all
    experiments and scopes together, each with its experiment and scope first."""
    merged: dict[str, tuple[str, list]] = {}
    for exp in state.study.experiments:
        for o in state.outcomes.get(exp.name, []) + state.validation_outcomes.get(exp.name, []):
            if o.result is None:
                continue
            for name, table in o.result.summary_tables.items():
                title, rows = merged.setdefault(name, (table.title, []))
                rows += [{"experiment": exp.name, "scope": o.key, **row} for row in table.rows]
    return {name: (title, pd.DataFrame(rows)) for name, (title, rows) in merged.items() if rows}


def _summary_html(state, tables_dir, payload) -> str:
    """One screen of what the study found, from the summary tables the analyses declare."""
    parts = ["<h2>Summary</h2>"]
    for name, (title, df) in summary_tables(state).items():
        fname = f"summary_{name}"
        _write_csv(df, tables_dir / f"{fname}.csv")
        payload.setdefault("summary_tables", {})[fname] = _clean(df.to_dict(orient="records"))
        parts.append(f"<h3>{html.escape(title)}</h3>" + _table(df))
    return "".join(parts)


def _plugin_set(study, reg) -> str:
    rows = [("dataset", json.dumps(study.dataset)), ("pairs", ", ".join(study.pairs)),
            ("conditions", ", ".join(study.conditions)), ("matcher", study.method["plugin"]),
            ("executor", json.dumps(study.executor)), ("seed", str(study.seed)),
            ("study file", str(study.path))]
    params = {k: v for k, v in study.method["params"].items() if v is not None}
    rows.append(("parameters", json.dumps(params, indent=1)))
    body = "".join(f"<tr><th>{html.escape(k)}</th><td><pre>{html.escape(v)}</pre></td></tr>" for k, v in rows)
    return f"<table class=t>{body}</table>"


def _outcome_html(o, tables_dir, ej) -> str:
    title = f"{o.analysis} ({o.scope}{'' if o.key in ('all', 'pooled') else ': ' + o.key})"
    parts = [f"<h3>{html.escape(title)}</h3>"]
    entry = {"analysis": o.analysis, "scope": o.scope, "key": o.key, "notes": o.notes, "error": o.error}
    for n in o.notes:
        parts.append(f"<p class=note>{html.escape(n)}</p>")
    if o.error:
        parts.append(f"<p class=err>failed: {html.escape(o.error)}</p>")
    if o.result is not None:
        res = o.result
        summ = _clean(res.summary)
        entry["summary"] = summ
        entry["tables"] = {}
        entry["figures"] = {k: str(v) for k, v in res.figures.items()}
        parts.append(f"<details><summary>summary</summary><pre>{html.escape(json.dumps(summ, indent=1))}</pre></details>")
        for name, t in res.tables.items():
            t = t.reset_index() if not isinstance(t.index, pd.RangeIndex) else t
            _write_csv(t, tables_dir / f"{safe_name(o.experiment)}__{safe_name(o.key)}__{o.analysis}__{name}.csv")
            entry["tables"][name] = _clean(t.to_dict(orient="records"))
            parts.append(f"<h4>{html.escape(name)}</h4>" + _table(t))
        parts += [_img(p) for p in res.figures.values() if p]
    ej["analyses"].append(entry)
    return "<section>" + "".join(parts) + "</section>"


def _timings(state, runs, tables_dir, payload) -> str:
    rows = []
    for rid, res in state.results.items():
        for stage, s in (res.get("timings") or {}).items():
            rows.append({"stage": stage, "seconds": s})
    if not rows:
        return "<p>no timings</p>"
    t = pd.DataFrame(rows).groupby("stage")["seconds"].agg(["count", "mean", "sum"]).reset_index()
    _write_csv(t, tables_dir / "timings.csv")
    payload["timings"] = _clean(t.to_dict(orient="records"))
    return _table(t)


CSS = """
body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
h1{border-bottom:2px solid #444}h2{margin-top:2em;border-bottom:1px solid #aaa}
table.t{border-collapse:collapse;font-size:12px;margin:.5em 0}
table.t td,table.t th{border:1px solid #ccc;padding:2px 6px;text-align:right}
table.t th{background:#f0f0f0}pre{margin:0;text-align:left;font-size:11px}
figure{display:inline-block;margin:.5em}img{max-width:100%}figcaption{font-size:11px;color:#666}
.err{color:#b00}.note{color:#665}footer{margin-top:3em;font-size:11px;color:#888}
"""
