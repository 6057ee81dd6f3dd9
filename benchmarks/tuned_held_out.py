"""The setting a tuning study chose, on the held-out synthetic scenes, beside the shipped default.

    python benchmarks/tuned_held_out.py results/default-optuna [--experiment tuned] [--pairs 4]

Reads the study's confirmed optimum from OUT/results.json (the first optimum of the
experiment, across the conditions), sets it on the study's pipeline through the study's own
factor bindings, writes that pipeline to OUT/held-out/tuned.toml and runs it and the default
fusion (and OpenCV's SGBM, the peer) on the first ``--pairs`` seeded synthetic scenes of
``benchmarks/robustness.py --held-out`` under paper-six. The study never saw these scenes.
Tables and figures in OUT/held-out; the means go to benchmarks/results/tuned_held_out.json
(bad1 does not vary between runs, so there are no repeats).
"""
from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path

from record import figure, write

from fusionstereo.matching.compare import run_compare
from fusionstereo.matching.io import atomic_path
from fusionstereo.matching.tomlwrite import dumps
from fusionstereo.plugin.registry import get_registry
from fusionstereo.study.schema import parse_study
from fusionstereo.study.store import Store

HELD_OUT = {"width": 320, "height": 240, "max_disparity": 40, "n_objects": 5}   # robustness.py's


def tuned_pipeline(out: Path, experiment: str, reg) -> tuple[dict, dict]:
    """(the study's pipeline with the experiment's optimum set, the optimum's settings)."""
    store = Store(out, readonly=True)
    try:
        text = store.get_meta("study_text")
        path = Path(store.get_meta("study_path"))
    finally:
        store.close()
    study = parse_study(tomllib.loads(text), path, text, reg)
    exp = next(e for e in study.experiments if e.name == experiment)
    optimum = json.loads((out / "results.json").read_text())["summary"]["optimum"]
    key = next(k for k in optimum if k.startswith(f"{experiment} ("))
    settings = optimum[key]["settings"]
    params = study.method["params"]
    for f in exp.factors:
        params = exp.bindings[f.name].apply(params, settings[f.name])
    return {k: v for k, v in params.items() if v is not None}, settings


def write_pipeline(path: Path, pipeline: dict, comment: str) -> None:
    """``pipeline`` as a --config file that reads back as exactly it: ``replace = true``, so
    that a stage the study's pipeline has none of stays absent, not the default's."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(f"# {comment}\n" + dumps({"pipeline": {"replace": True, **pipeline}}))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", help="the --out folder of a tuning study")
    ap.add_argument("--experiment", default="tuned")
    ap.add_argument("--pairs", type=int, default=4, help="held-out scenes (1..12)")
    args = ap.parse_args()
    reg = get_registry()
    out = Path(args.out)
    pipeline, settings = tuned_pipeline(out, args.experiment, reg)
    folder = out / "held-out"
    folder.mkdir(parents=True, exist_ok=True)
    tuned = folder / "tuned.toml"
    write_pipeline(tuned, pipeline, f"{args.experiment}'s optimum: {json.dumps(settings)}")
    ds = reg.create("dataset", "synthetic", {"seeds": list(range(101, 101 + args.pairs)), **HELD_OUT})
    methods = ["opencv-sgbm", str(tuned), "fusion"]
    df, _, _ = run_compare(ds, ds.pairs(), "paper-six", methods, folder, reg)
    mean = df.groupby("method")["bad1"].mean()
    cells = len(df) // len(methods)
    print(f"held-out synthetic scenes, mean bad1 over {cells} cells (pairs x paper-six):")
    table = df.pivot_table(index=["pair", "condition"], columns="method", values="bad1")
    diff = table[str(tuned)] - table["fusion"]
    figures = {}
    for m, label in zip(methods, ["opencv-sgbm", "tuned", "default fusion"]):
        print(f"  {label:16s} {mean[m]:6.2f}")
        figures[f"mean bad1 {label}"] = figure(mean[m], "% bad1", cells=cells)
    figures["mean bad1 tuned"].update(better_than_default=int((diff < -0.05).sum()),
                                      worse_than_default=int((diff > 0.05).sum()),
                                      settings=settings)
    write("tuned_held_out", figures, notes=f"study {out.name}, experiment {args.experiment}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
