"""Which cost still works on a degraded pair: per-cost predictors against the single-cost
pipelines, on the tuning cells only.

    python studies/cost-predictors.py [--cache /tmp/cost-predictors] [--seeds 40]
        [--rulebases A.toml,B.toml]

Per cell (Motorcycle, the four shared Middlebury scenes and synthetic tuning scenes, seeds 1
on, rendered as benchmarks/robustness.py renders its held-out ones, under noise-8, blur-2,
motion-9, jpeg-15 and blur-jpeg): bad1 of the default pipeline with each of census, zncc and
gradient-sad alone (the recipe's singles), and per cost the candidate predictors of it,
measured on the pair the costs score (the equaliser's views):

- ``distinct``: distinct:COST's share (plugins/fuser/distinct.py: left-right agreement of
  the winners after a 9 x 9 box); ``lr-raw``, ``distinct-5``, ``distinct-15``: the same
  unboxed, boxed 5 x 5 and 15 x 15;
- ``sgm-volume-2`` / ``-4``: the share of pixels whose SGM winner passes the default's
  uniqueness and agrees within one disparity with the right view's, SGM run on the cost's
  own scores pooled 2 x 2 (4 x 4) and every 2nd (4th) disparity, which the fuser holds
  anyway; ``sgm-sub-2``: on the scores subsampled 2 x 2 (each block's first pixel);
  ``sgm-views-2``: on views halved, disparities halved, the cost scoring them anew;
  ``sgm-full``: on the whole volume (the default's SGM, a full SGM a cost);
- ``consensus-2`` / ``-full``: the mean share of pixels where the cost's SGM winner (as in
  sgm-volume-2, sgm-full) is within one disparity of each other cost's;
- ``peak-ratio``: the mean peak ratio (second best cost over best, costs 1 - score, the
  second at least two disparities away) of the cost's scores, Hu and Mordohai's PKRN;
- ``margin``: the mean winner margin (best score minus second best) of the scores.

With ``--rulebases``, also bad1 of the default pipeline with each of those rule bases for
its fuzzy fuser (cached by the file's content), and per rule base and condition the cells
over the bound of issue 38 item 5 (0.5 point over the cell's best single cost) and the worst
regret, real and synthetic apart.

Prints, for the real and the synthetic cells apart, per predictor and condition how often
the cost of its largest value (ties: the first of COSTS) is the cell's best single cost and
the regret (bad1 of the chosen cost's pipeline over the best single's), mean and worst;
beside them each cost alone and one cost per condition. Every cell's figures are cached in
``--cache`` (one JSON file per cell, with the digest of the code that measured it), so a
rerun only measures what is missing or was measured by other code.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from fusionstereo import get_registry
from fusionstereo.matching.cache import StageCache, source_digest
from fusionstereo.matching.conditions import apply_named
from fusionstereo.matching.io import atomic_path
from fusionstereo.matching.metrics import evaluate_pair
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo.matching.types import StereoPair, Support
from fusionstereo_plugins.fuser import distinct

ROOT = Path(__file__).resolve().parents[1]
COSTS = ["census", "zncc", "gradient-sad"]
CONDITIONS = ["noise-8", "blur-2", "motion-9", "jpeg-15", "blur-jpeg"]
SYNTHETIC = {"width": 320, "height": 240, "max_disparity": 40, "n_objects": 5}
PREDICTORS = ["distinct", "sgm-volume-2", "sgm-volume-4", "sgm-views-2", "peak-ratio", "margin",
              "sgm-sub-2", "sgm-full", "lr-raw", "distinct-5", "distinct-15"]
CONSENSUS = ["consensus-2", "consensus-full"]
BOUND = 0.5     # points bad1 the default may lose to a cell's best single cost (issue 38 item 5)


def single(cost: str) -> dict:
    """The default pipeline with ``cost`` alone, as it is (benchmarks/ablation/single-*.toml)."""
    config = get_registry().get("matcher", "fusion").default_pipeline()
    config["costs"] = {cost: {}}
    config["fuser"] = {"plugin": "weighted-sum"}
    return config


def lr_share(left: np.ndarray, right: np.ndarray, ds: np.ndarray) -> float:
    """Share of all pixels whose left winner is defined and agrees within one disparity with
    the right view's winner at x - d."""
    H, W = left.shape
    ok = np.isfinite(left)
    d = np.where(ok, left, 0).astype(np.int64)
    xs = np.arange(W)[None, :] - d
    inside = ok & (xs >= 0)
    r = right[np.arange(H)[:, None], np.clip(xs, 0, W - 1)]
    agree = inside & np.isfinite(r) & (np.abs(r - left) <= 1)
    return float(agree.sum() / left.size)


def pooled(volume: np.ndarray, ds: np.ndarray, k: int):
    """The scores pooled k x k (the mean of the finite ones) at every k-th disparity, and
    those disparities over k."""
    keep = np.flatnonzero(ds % k == 0)
    v = volume[keep]
    D, H, W = v.shape
    v = v[:, : H // k * k, : W // k * k].reshape(D, H // k, k, W // k, k)
    with np.errstate(invalid="ignore"):
        out = np.nanmean(v, axis=(2, 4)).astype(np.float32)
    return np.ascontiguousarray(out), ds[keep] // k


def sgm_share(selector, volume: np.ndarray, ds: np.ndarray, winners=None) -> float:
    left, extras = selector.select({"s": volume}, ds)
    if winners is not None:
        winners.append(np.asarray(left, np.float32))
    return lr_share(np.asarray(left, np.float32), np.asarray(extras["right"], np.float32), ds)


def consensus(maps: dict) -> dict:
    """Per cost, the mean share of pixels where its winner is within one disparity of each
    other cost's."""
    out = {}
    for c, m in maps.items():
        shares = [float(np.mean(np.abs(m - o) <= 1)) for k, o in maps.items() if k != c]
        out[c] = float(np.mean(shares))
    return out


def peaks(volume: np.ndarray) -> tuple[float, float]:
    """(mean PKRN, mean margin) on distinct's sampled rows; scores to costs as 1 - score."""
    rows = distinct.sampled_rows(volume.shape[1])
    v = np.nan_to_num(volume[:, rows, :].astype(np.float64), nan=-np.inf)
    D = v.shape[0]
    best = np.argmax(v, axis=0)
    s1 = np.take_along_axis(v, best[None], 0)[0]
    idx = np.arange(D)[:, None, None]
    s2 = np.where(np.abs(idx - best[None]) > 1, v, -np.inf).max(axis=0)
    ok = np.isfinite(s1) & np.isfinite(s2)
    c1, c2 = 1.0 - s1[ok], 1.0 - s2[ok]
    pkrn = np.clip(c2 / np.maximum(c1, 1e-3), 0, 10)
    return float(pkrn.mean()), float((s1[ok] - s2[ok]).mean())


def halved(pair: StereoPair) -> StereoPair:
    import cv2   # deferred: only the views-halved predictor resizes
    def half(img):
        return cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
    lo, hi = pair.disparities
    return StereoPair(half(pair.left), half(pair.right), (lo // 2, hi // 2), name=pair.name + "-half")


def measure(pair, reg, found: dict) -> dict:
    """The figures ``found`` lacks, added to it."""
    ds = np.arange(pair.disparities[0], pair.disparities[1] + 1)
    found.setdefault("bad1", {})
    need = not all(c in found.get(p, {}) for p in CONSENSUS for c in COSTS)
    maps = {"consensus-2": {}, "consensus-full": {}}
    for p in PREDICTORS:
        found.setdefault(p, {})
    for cost in COSTS:
        pipe = Pipeline(single(cost), reg)
        if cost not in found["bad1"]:
            found["bad1"][cost] = evaluate_pair(pipe.run(pair).values, pair)["bad1"]
        if all(cost in found[p] for p in PREDICTORS) and not need:
            continue
        seen = pipe.equalise(pair)
        support = Support(**pipe.support)
        volume = pipe.score(seen, support)[cost].values
        v = np.ascontiguousarray(volume, np.float32)
        todo = {p for p in PREDICTORS if cost not in found[p]}
        if need:
            todo |= {"sgm-volume-2", "sgm-full"}
        for p, radius in (("distinct", distinct.RADIUS), ("lr-raw", 0), ("distinct-5", 2),
                          ("distinct-15", 7)):
            if p in todo:
                found[p][cost] = distinct.distinctness(v, ds, radius)
        for k in (2, 4):
            if f"sgm-volume-{k}" in todo:
                pv, dk = pooled(volume, ds, k)
                w = []
                found[f"sgm-volume-{k}"][cost] = sgm_share(pipe.selector, pv, dk, w)
                if k == 2:
                    maps["consensus-2"][cost] = w[0]
        if "sgm-sub-2" in todo:
            keep = np.flatnonzero(ds % 2 == 0)
            sub = np.ascontiguousarray(volume[keep][:, ::2, ::2])
            found["sgm-sub-2"][cost] = sgm_share(pipe.selector, sub, ds[keep] // 2)
        if "sgm-full" in todo:
            w = []
            found["sgm-full"][cost] = sgm_share(pipe.selector, v, ds, w)
            maps["consensus-full"][cost] = w[0]
        if "sgm-views-2" in todo:
            h = halved(seen)
            hv = pipe.score(h, support)[cost].values
            found["sgm-views-2"][cost] = sgm_share(pipe.selector, hv,
                                                   np.arange(h.disparities[0], h.disparities[1] + 1))
        if "peak-ratio" in todo or "margin" in todo:
            found["peak-ratio"][cost], found["margin"][cost] = peaks(volume)
    if need:
        for p in CONSENSUS:
            found[p] = consensus(maps[p])
    return found


def rulebase_key(path: str) -> str:
    """A rule base's cache key: its name and its content's sha1."""
    return f"{Path(path).stem}:{hashlib.sha1(Path(path).read_bytes()).hexdigest()[:8]}"


def defaults(pair, reg, found: dict, rulebases: list[str]) -> bool:
    """bad1 of the default pipeline with each rule base ``found`` lacks, added to it (the
    costs scored once for them all); whether any was measured."""
    found.setdefault("default", {})
    todo = [r for r in rulebases if rulebase_key(r) not in found["default"]]
    cache = StageCache()
    for r in todo:
        config = get_registry().get("matcher", "fusion").default_pipeline()
        config["fuser"] = {"plugin": "fuzzy", "rulebase": r}
        found["default"][rulebase_key(r)] = evaluate_pair(Pipeline(config, reg, cache).run(pair).values,
                                                          pair)["bad1"]
    return bool(todo)


def bound(rows: list[dict], rulebases: list[str]) -> None:
    """Per rule base, condition and group: cells over BOUND of the cell's best single cost,
    the worst regret and the mean bad1."""
    for r in rulebases:
        key = rulebase_key(r)
        for group in ("real", "synthetic"):
            chosen = [x for x in rows if (x["dataset"] == "synthetic") == (group == "synthetic")]
            line = []
            for cond in [*CONDITIONS, "all"]:
                sub = [x for x in chosen if cond == "all" or x["condition"] == cond]
                lost = np.array([x["default"][key] - min(x["bad1"].values()) for x in sub])
                mean = np.mean([x["default"][key] for x in sub])
                line.append(f"{cond} {int((lost > BOUND).sum())}/{len(sub)} over, worst "
                            f"{lost.max():+.2f}, mean {mean:.2f}")
            print(f"{key} {group}: " + "; ".join(line))


def cells(reg, shared: Path, seeds: int):
    yield "motorcycle", reg.create("dataset", "motorcycle", {})
    yield "middlebury", reg.create("dataset", "middlebury", {"path": str(shared)})
    yield "synthetic", reg.create("dataset", "synthetic", {"seeds": list(range(1, seeds + 1)), **SYNTHETIC})


def regret(row: dict, cost: str) -> float:
    return row["bad1"][cost] - min(row["bad1"].values())


def per_condition(rows: list[dict]) -> dict:
    """The one cost per condition of the lowest mean regret over all its cells: what a
    corner that cannot tell the scenes apart does at best."""
    return {cond: min(COSTS, key=lambda c: np.mean([regret(r, c) for r in rows
                                                     if r["condition"] == cond]))
            for cond in CONDITIONS}


def pick(row: dict, predictor: str, fixed: dict) -> str:
    """The cost a predictor names in a cell: the largest value's (``fixed-COST``: COST;
    ``one-per-condition``: ``per_condition``'s)."""
    if predictor == "one-per-condition":
        return fixed[row["condition"]]
    if predictor.startswith("fixed-"):
        return predictor[len("fixed-"):]
    return max(row[predictor], key=row[predictor].get)


def summary(rows: list[dict]) -> None:
    """Markdown tables, real and synthetic cells apart: per predictor and condition, how
    often its cost is the cell's best single cost, and its regret, mean and worst."""
    fixed = per_condition(rows)
    print("one cost per condition (lowest mean regret over every cell): "
          + ", ".join(f"{k} {v}" for k, v in fixed.items()))
    for group in ("real", "synthetic"):
        chosen = [r for r in rows if (r["dataset"] == "synthetic") == (group == "synthetic")]
        print(f"\n{group} tuning cells ({len(chosen)}): best single cost named, regret mean (worst)\n")
        print("| predictor | " + " | ".join([*CONDITIONS, "all"]) + " |")
        print("|---" * (len(CONDITIONS) + 2) + "|")
        for p in [*PREDICTORS, *CONSENSUS, *[f"fixed-{c}" for c in COSTS], "one-per-condition"]:
            line = []
            for cond in [*CONDITIONS, "all"]:
                sub = [r for r in chosen if cond == "all" or r["condition"] == cond]
                lost = [regret(r, pick(r, p, fixed)) for r in sub]
                hits = sum(1 for x in lost if x == 0)
                line.append(f"{hits}/{len(sub)}, {np.mean(lost):.2f} ({np.max(lost):.2f})")
            print(f"| {p} | " + " | ".join(line) + " |")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", default="/tmp/cost-predictors")
    ap.add_argument("--shared", default=str(ROOT.parent / "shared" / "data" / "middlebury-2005"))
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--only", default="", help="datasets to measure, comma-separated")
    ap.add_argument("--rulebases", default="", help="rule bases (.toml) whose default "
                    "pipelines to measure against the bound, comma-separated")
    args = ap.parse_args()
    rulebases = [r for r in args.rulebases.split(",") if r]
    for r in rulebases:
        if not Path(r).is_file():
            print(f"cost-predictors: --rulebases: no file {r!r}", file=sys.stderr)
            return 2
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    reg = get_registry()
    code = source_digest()
    rows = []
    for label, ds in cells(reg, Path(args.shared), args.seeds):
        for pid in ds.pairs():
            base = None
            for cond in CONDITIONS:
                f = cache / f"{label}-{pid}-{cond}.json"
                found = json.loads(f.read_text()) if f.exists() else {}
                if found.get("code") != code:       # kept by other code: measured again
                    found = {"dataset": label, "pair": pid, "condition": cond, "code": code}
                complete = all(c in found.get(p, {}) for p in ["bad1", *PREDICTORS, *CONSENSUS]
                               for c in COSTS)
                if not complete and not (args.only and label not in args.only.split(",")):
                    base = base or ds.load(pid)
                    pair = apply_named(base, cond, reg, dataset=ds, pair_id=pid)
                    measure(pair, reg, found)
                    with atomic_path(f) as tmp:
                        Path(tmp).write_text(json.dumps(found))
                    print(f"{label} {pid} {cond}: " + ", ".join(
                        f"{c} {found['bad1'][c]:.1f}" for c in COSTS), file=sys.stderr, flush=True)
                    complete = True
                if complete and rulebases and not (args.only and label not in args.only.split(",")):
                    if not all(rulebase_key(r) in found.get("default", {}) for r in rulebases):
                        base = base or ds.load(pid)
                        defaults(apply_named(base, cond, reg, dataset=ds, pair_id=pid), reg, found,
                                 rulebases)
                        with atomic_path(f) as tmp:
                            Path(tmp).write_text(json.dumps(found))
                        print(f"{label} {pid} {cond}: default " + ", ".join(
                            f"{rulebase_key(r)} {found['default'][rulebase_key(r)]:.1f}"
                            for r in rulebases), file=sys.stderr, flush=True)
                if complete:
                    rows.append(found)
    summary(rows)
    if rulebases:
        bound([r for r in rows if all(rulebase_key(b) in r.get("default", {}) for b in rulebases)],
              rulebases)
    return 0


if __name__ == "__main__":
    sys.exit(main())
