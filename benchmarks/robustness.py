"""Accuracy under radiometric change: the default, the real-time preset, the paper's plugin set
and OpenCV SGBM on Motorcycle and the four shared Middlebury scenes under paper-six (30 cells).

    python benchmarks/robustness.py [--out results/robustness] [--held-out] [--methods A.toml,...]
                                    [--conditions paper-six|degraded] [--scenes 12]

Runs ``fusionstereo compare`` per dataset and prints bad1 per cell and, under paper-six, the
targets: the default below SGBM in every cell with mean bad1 <= 15 %, the preset at most half
of SGBM's mean bad1.
``--held-out`` runs seeded synthetic scenes nothing was chosen on, with the default's choices
crossed (benchmarks/ablation/*.toml); ``--conditions degraded`` the right view's degradations
(noise, blur, JPEG), each method against the best single-cost pipeline of each cell when
single-*.toml are among the methods. Means go to benchmarks/results/robustness[-held-out]
[-CONDITIONS].json; bad1 does not vary between runs of the same code, so there are no repeats.
A run merges its figures into the file by name (a run with other ``--methods`` adds its own and
keeps the others, each naming the run that measured it) when the file's conditions and scenes
are this run's; a file over other ones is replaced.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd
from record import figure, write

from fusionstereo.matching.compare import run_compare
from fusionstereo.plugin.registry import get_registry

ROOT = Path(__file__).resolve().parents[1]
METHODS = ["opencv-sgbm", "fusion:paper-fuzzy", "fusion:realtime", "fusion"]
REALTIME = "fusion:realtime"          # target: at most half of SGBM's mean bad1


def realtime_target(figures, mean) -> None:
    """The real-time preset's mean bad1 against half of SGBM's, printed and recorded."""
    half = float(mean["opencv-sgbm"]) / 2
    met = bool(mean[REALTIME] <= half)
    figures[f"mean bad1 {REALTIME}"].update(target=round(half, 4), met=met)
    print(f"{REALTIME}: mean bad1 {mean[REALTIME]:.2f} against at most {half:.2f} (half of "
          f"SGBM's): {'MET' if met else 'MISSED'}")


def cells(df) -> pd.DataFrame:
    """bad1 per cell (pair, condition) and method: the one table every figure reads."""
    return df.pivot_table(index=["pair", "condition"], columns="method", values="bad1")


def compare_cells(table, methods) -> dict:
    """Each extra method against the default, cell by cell (``table``: ``cells``); with
    single-cost pipelines among them (``single-*.toml``), each other method against the best
    of them in each cell and against SGBM (the bound: at most 0.5 point worse than the best
    single cost, below SGBM). Returns the default's two bound figures (cells over each,
    target 0), none without singles."""
    for m in methods:
        diff = table[m] - table["fusion"]
        print(f"  {Path(m).stem}: mean {table[m].mean():.3f} against fusion {table['fusion'].mean():.3f}; "
              f"better in {int((diff < -0.05).sum())}, worse in {int((diff > 0.05).sum())} "
              f"of {len(table)} cells (by more than 0.05)")
    singles = [m for m in methods if Path(m).stem.startswith("single-")]
    if not singles:
        return {}
    best = table[singles].min(axis=1)
    print(f"  best single cost per cell: mean {best.mean():.3f}")
    for m in [m for m in [*methods, "fusion"] if m not in singles]:
        over = table[m] - best
        print(f"  {Path(m).stem}: worse than the best single cost by more than 0.5 in "
              f"{int((over > 0.5).sum())} of {len(table)} cells (worst {over.max():+.2f}); "
              f"not below SGBM in {int((table[m] >= table['opencv-sgbm']).sum())}")
    over = table["fusion"] - best
    above = int((over > 0.5).sum())
    not_below = int((table["fusion"] >= table["opencv-sgbm"]).sum())
    return {"cells fusion over its best single cost + 0.5":
            figure(above, "cells", cells=len(table), worst=round(float(over.max()), 4),
                   target=0),
            "cells fusion not below opencv-sgbm":
            figure(not_below, "cells", cells=len(table), target=0)}


def mean_figures(table, mean, methods) -> dict:
    """Mean bad1 per method; for each extra method, the cells (``table``: ``cells``) where it
    beats or loses to the default by more than 0.05."""
    figures = {}
    for m, v in mean.items():
        extra = {}
        if m in methods:
            diff = table[m] - table["fusion"]
            extra = {"better_than_default": int((diff < -0.05).sum()),
                     "worse_than_default": int((diff > 0.05).sum())}
        figures[f"mean bad1 {Path(m).stem}"] = figure(v, "% bad1", cells=len(table), **extra)
    return figures


def tuning_datasets(reg, shared) -> list:
    """(label, dataset) of the tuning cells: Motorcycle and the shared Middlebury scenes at
    ``shared``, every pair of each under the condition set."""
    return [("motorcycle", reg.create("dataset", "motorcycle", {})),
            ("middlebury", reg.create("dataset", "middlebury", {"path": str(shared)}))]


def held_out_dataset(reg, scenes=12):
    """The held-out scenes: seeded synthetic pairs (seeds 101 on) nobody chose anything on."""
    return reg.create("dataset", "synthetic", {"seeds": list(range(101, 101 + scenes)), "width": 320,
                                               "height": 240, "max_disparity": 40,
                                               "n_objects": 5})


def held_out(reg, out: Path, extra=(), conditions="paper-six", scenes=12) -> int:
    ablation = ROOT / "benchmarks" / "ablation"
    # the ablation of the radius and the fill belongs to the conditions it was chosen on
    chosen = ("radius-4-row-fill", "radius-1-row-fill", "radius-4-weighted-fill")
    methods = ["opencv-sgbm", *(str(ablation / f"{name}.toml") for name in
                                (chosen if conditions == "paper-six" else ())),
               *extra, REALTIME, "fusion"]
    ds = held_out_dataset(reg, scenes)
    df, _, _ = run_compare(ds, ds.pairs(), conditions, methods, out, reg)
    mean = df.groupby("method")["bad1"].mean()[methods]
    print(f"held-out synthetic scenes, mean bad1 over {len(df) // len(methods)} cells:")
    for m in methods:
        print(f"  {Path(m).stem:24s} {mean[m]:6.2f}")
    table = cells(df)
    bound = compare_cells(table, extra)
    suffix = "" if conditions == "paper-six" else f"-{conditions}"
    figures = {**mean_figures(table, mean, extra), **bound}
    if conditions == "paper-six":          # the preset's target is set on these conditions
        realtime_target(figures, mean)
    write(f"robustness-held-out{suffix}", figures, merge=True,
          scope={"conditions": conditions, "pairs": [f"synthetic/{p}" for p in ds.pairs()]})
    return 0


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "results" / "robustness"))
    ap.add_argument("--shared", default=str(ROOT.parent / "shared" / "data" / "middlebury-2005"))
    ap.add_argument("--held-out", action="store_true", help="the ablation on synthetic scenes")
    ap.add_argument("--methods", default="", help="more methods, comma-separated (pipeline "
                    ".toml files, fusion:PRESET), each compared with the default cell by cell")
    ap.add_argument("--conditions", default="paper-six", help="a condition set: paper-six "
                    "(default) or degraded (noise, blur, motion blur, JPEG of the right view)")
    ap.add_argument("--scenes", type=int, default=12, help="held-out scenes (seeds 101 on)")
    args = ap.parse_args()
    extra = [m.strip() for m in args.methods.split(",") if m.strip()]
    reg = get_registry()
    suffix = "" if args.conditions == "paper-six" else f"-{args.conditions}"
    if args.held_out:
        return held_out(reg, Path(args.out) / f"held-out{suffix}", extra, args.conditions, args.scenes)
    base = METHODS if args.conditions == "paper-six" else ["opencv-sgbm", REALTIME, "fusion"]
    frames, pairs = [], []
    for label, ds in tuning_datasets(reg, args.shared):
        pairs += [f"{label}/{p}" for p in ds.pairs()]
        df, _, _ = run_compare(ds, ds.pairs(), args.conditions, base + extra,
                               Path(args.out) / f"{label}{suffix}", reg)
        frames.append(df)
    df = pd.concat(frames)
    every = cells(df)
    table = every[base]
    print(table.round(1).to_string())
    mean = table.mean()
    wins = int((table["fusion"] < table["opencv-sgbm"]).sum())
    print("\nmean bad1 over", len(table), "cells:", ", ".join(f"{m} {mean[m]:.2f}" for m in base))
    print(f"fusion below opencv-sgbm in {wins} of {len(table)} cells")
    bound = compare_cells(every, extra)
    figures = {**mean_figures(every, df.groupby("method")["bad1"].mean()[base + extra], extra),
               **bound}
    if args.conditions == "paper-six":     # the targets are set on the paper's conditions
        print(f"target mean <= 15: {'met' if mean['fusion'] <= 15 else 'not met'}")
        figures["mean bad1 fusion"].update(target=15, met=bool(mean["fusion"] <= 15))
        realtime_target(figures, mean)
    worst = table["fusion"].idxmax()
    figures["worst cell fusion"] = figure(table["fusion"].max(), "% bad1", cell=" ".join(worst))
    figures["cells fusion below opencv-sgbm"] = figure(wins, "cells", cells=len(table))
    write(f"robustness{suffix}", figures, merge=True,
          scope={"conditions": args.conditions, "pairs": pairs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
