"""Whether a learned per-pixel confidence of each map finds the pixels where a single-cost
pipeline's map beats the default's, on the tuning cells only (docs/fuzzy-fusion.md, "A learned
confidence of each map").

    python studies/map-confidence.py [--maps /tmp/map-confidence] [--seeds 40]
        [--cells degraded|paper-six] [--collect-only | --ranking | --timing REPEATS] [--no-peer]

Per cell (the degraded tuning cells of studies/consensus-rules.py, or Motorcycle and the four
shared scenes under paper-six) it keeps in ``--maps`` (one npz a cell, keyed by the code's
``source_digest``) the default's map and each single-cost pipeline's (census, zncc,
gradient-sad alone) with what the match already measures of each (its confidence measures:
uniqueness, lr, rating; the right-view winners), the left view and the pair's view
confidences. From those, per map and pixel, ``features``: the measures, the deviation from
the 5 x 5 median, the left view's local gradient, the distance to the nearest left-right
failure, the agreement with each other map and the view confidences.

It fits P(map within one of the truth | its features) in two folds (the real cells with
seeds 1 to N/2 | seeds N/2+1 to N; paper-six: one scene out at a time), by (a) one
first-order Sugeno system a map tuned by ANFIS (``fusionstereo.fuzzy.learn``, genfis grid
start) over ANFIS_INPUTS, and (b) scikit-learn's HistGradientBoostingClassifier over every
feature, for reference (``pip install -e '.[studies]'``), and chooses per pixel the map of the highest P:
the fused one unless beaten by a margin m, m chosen on the fitting fold. Scored as
consensus-rules scores (mean bad1, cells over the best single + 0.5, worst regret), beside
the default and the two oracles.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import zlib
from pathlib import Path

import numpy as np

from fusionstereo import get_registry
from fusionstereo.matching.cache import StageCache, source_digest
from fusionstereo.matching.conditions import apply_named, condition_names
from fusionstereo.matching.io import atomic_path
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo_plugins.fuser import confidence

ROOT = Path(__file__).resolve().parents[1]
# the maps, cells and scoring of studies/consensus-rules.py (a script, loaded by path)
_spec = importlib.util.spec_from_file_location("consensus_rules", ROOT / "studies" / "consensus-rules.py")
consensus = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(consensus)
predictors = consensus.predictors
COSTS, MAPS, BOUND = consensus.COSTS, consensus.MAPS, consensus.BOUND
MEASURES = ("uniqueness", "lr", "rating")


def collect(pair, reg) -> dict:
    """Per map: its disparities, right-view winners and confidence measures (float16); the
    truth, the left view and the pair's view confidences."""
    out = {"gt": pair.gt.astype(np.float32), "left": np.asarray(pair.left, np.float16)}
    for name, result in consensus.runs(pair, reg):
        out[name] = result.values.astype(np.float32)
        out[f"{name}-right"] = np.asarray(result.extras["right"], np.float16)
        found = result.extras["confidence_measures"]
        for m in MEASURES:
            out[f"{name}-{m}"] = np.asarray(found[m], np.float16)
    out["views"] = np.array([confidence.view_confidence(k, pair.left, pair.right)
                             for k in confidence.VIEWS])
    return out


def cell_list(reg, kind: str, shared: Path, seeds: int):
    """(file stem, group, condition, fold key, dataset, pair id) of each cell: ``degraded``
    consensus-rules' cells, ``paper-six`` Motorcycle and the shared scenes under paper-six."""
    if kind == "degraded":
        conds = predictors.CONDITIONS
        sets = predictors.cells(reg, shared, seeds)
    else:
        conds = condition_names("paper-six")
        sets = list(predictors.cells(reg, shared, 0))[:2]
    for label, ds in sets:
        for pid in ds.pairs():
            for cond in conds:
                group = "synthetic" if label == "synthetic" else "real"
                if kind == "paper-six":
                    key = pid
                else:
                    key = int(pid.split("-")[-1]) if group == "synthetic" else 0
                yield f"{label}-{pid}-{cond}", group, cond, key, ds, pid


def keep(folder: Path, reg, kind: str, shared: Path, seeds: int, only_existing: bool) -> list[dict]:
    """Match what is missing or was kept by other code; the list of cells kept."""
    code = source_digest()
    out, bases = [], {}
    for stem, group, cond, key, ds, pid in cell_list(reg, kind, shared, seeds):
        f = folder / f"{stem}.npz"
        if only_existing and not f.exists():
            continue
        if not only_existing and not consensus.current(f, code):
            if (ds, pid) not in bases:
                bases.clear()
                bases[(ds, pid)] = ds.load(pid)
            cell = collect(apply_named(bases[(ds, pid)], cond, reg, dataset=ds, pair_id=pid), reg)
            with atomic_path(f) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez_compressed(fh, code=np.array(code), **cell)
            print(f"kept {stem}", file=sys.stderr, flush=True)
        out.append({"file": f, "group": group, "condition": cond, "key": key})
    return out


# the columns of ``features``: the map's own measures, then the view's texture, its
# agreement with each map of MAPS (1 with itself) and with the others as a share, the pair's
# view confidences, and which map it is
FEATURES = ["uniqueness", "lr", "rating", "median-deviation", "lr-failure-distance",
            "lr-share-7", "texture", *(f"agrees-{n}" for n in MAPS), "agreement",
            *(f"view-{v}" for v in confidence.VIEWS), "map"]
MEDIAN_RANGE = 4.0      # pixels of deviation from the 5 x 5 median beyond which it says no more
FAILURE_RANGE = 16.0    # pixels to the nearest left-right failure beyond which it says no more
TEXTURE_RANGE = 0.1     # mean gradient magnitude (views in [0, 1]) at which texture saturates


def gray(view: np.ndarray) -> np.ndarray:
    v = np.asarray(view, np.float32)
    return v.mean(axis=-1) if v.ndim == 3 else v


def texture(left: np.ndarray) -> np.ndarray:
    """The left view's gradient magnitude (Sobel / 8), mean over 5 x 5, over TEXTURE_RANGE,
    at most 1."""
    import cv2   # deferred: only the features need it
    g = gray(left)
    g = g / 255.0 if g.max() > 1.5 else g
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    m = cv2.blur(np.sqrt(gx * gx + gy * gy), (5, 5), borderType=cv2.BORDER_REFLECT)
    return np.minimum(m / TEXTURE_RANGE, 1.0)


def own_features(d: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(deviation from the 5 x 5 median over MEDIAN_RANGE, distance to the nearest pixel whose
    left-right check fails over FAILURE_RANGE, share of the 7 x 7 box that passes), each at
    most 1; unknown disparities count as failures and deviate fully."""
    import cv2   # deferred: only the features need it
    known = np.isfinite(d)
    med = cv2.medianBlur(np.where(known, d, 0).astype(np.float32), 5)
    dev = np.where(known, np.minimum(np.abs(d - med) / MEDIAN_RANGE, 1.0), 1.0)
    holds = consensus.lr_consistent(d, right, 1.0) & known
    dist = cv2.distanceTransform(holds.astype(np.uint8), cv2.DIST_L2, 3)
    share = cv2.blur(holds.astype(np.float32), (7, 7), borderType=cv2.BORDER_REFLECT)
    return dev, np.minimum(dist / FAILURE_RANGE, 1.0), share


def features(cell) -> tuple[np.ndarray, np.ndarray]:
    """(K x H x W x len(FEATURES) features of each map at each pixel, K x H x W maps)."""
    stack = np.stack([cell[n] for n in MAPS]).astype(np.float32)
    tex = texture(cell["left"])
    K = len(MAPS)
    agree = np.stack([[consensus.near(stack[k], stack[j]) for j in range(K)] for k in range(K)])
    out = np.empty((K, *stack.shape[1:], len(FEATURES)), np.float32)
    for k, name in enumerate(MAPS):
        planes = [np.nan_to_num(cell[f"{name}-{m}"].astype(np.float32), nan=0.0) for m in MEASURES]
        planes += own_features(stack[k], cell[f"{name}-right"].astype(np.float32))
        planes += [tex, *agree[k], (agree[k].sum(axis=0) - 1) / (K - 1)]
        planes += [np.full(tex.shape, v, np.float32) for v in cell["views"]]
        planes.append(np.full(tex.shape, k, np.float32))
        out[k] = np.stack(planes, -1)
    return out, stack


DIFFER, AGREE = 3000, 500    # pixels sampled a cell: where the maps differ in being right, and not


def right_of(stack: np.ndarray, gt: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.abs(stack - gt) <= 1


def sample(cell, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(K x n x P features, K x n right) at up to DIFFER pixels (seeded by the cell's name)
    where some maps are within one of the truth and some not, and AGREE where all are or
    none is (of the known truth)."""
    X, stack = features(cell)
    ok = right_of(stack, cell["gt"])
    count = ok.sum(axis=0).ravel()
    known = np.isfinite(cell["gt"]).ravel()
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    picked = []
    for where, n in (((count > 0) & (count < len(MAPS)), DIFFER),
                     (((count == 0) | (count == len(MAPS))) & known, AGREE)):
        idx = np.flatnonzero(where)
        picked.append(rng.choice(idx, min(n, idx.size), replace=False) if idx.size else idx)
    idx = np.concatenate(picked)
    K = len(MAPS)
    return X.reshape(K, -1, X.shape[-1])[:, idx], ok.reshape(K, -1)[:, idx]


def predict(model, X: np.ndarray, stack: np.ndarray) -> np.ndarray:
    """K x H x W: the model's P where the maps do not all agree within one with each other;
    elsewhere 1 for the fused map and 0 for the others (the choice cannot matter there but
    at the edge of the tolerance)."""
    K = len(stack)
    together = np.ones(stack.shape[1:], bool)
    for k in range(K):
        for j in range(k + 1, K):
            together &= consensus.near(stack[k], stack[j])
    p = np.zeros(stack.shape, np.float32)
    p[0] = 1.0
    apart = ~together
    if apart.any():
        p[:, apart] = model(X[:, apart])
    return p


def choose(stack: np.ndarray, p: np.ndarray, margin: float) -> np.ndarray:
    """Per pixel, the map of the highest P (K x H x W); the fused one (``stack[0]``) unless
    another's is higher by more than ``margin``."""
    p = p.copy()
    p[0] += margin
    return np.take_along_axis(stack, np.argmax(p, axis=0)[None], 0)[0]


MARGINS = (0.0, 0.05, 0.1, 0.2)
# the Sugeno system's inputs (2 terms each, one system a map): the measures that rank a map's
# pixels best among the features (see the docs)
ANFIS_INPUTS = ("lr-share-7", "agreement", "rating", "uniqueness", "view-blur")
ANFIS_ROWS = 40000      # rows a map's system is tuned on (a tenth more check the epochs)
ANFIS_EPOCHS = 40


def rows(X: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return X.reshape(-1, X.shape[-1]), ok.reshape(-1)


def need_sklearn():
    try:
        from sklearn.ensemble import HistGradientBoostingClassifier
    except ImportError:
        sys.exit("map-confidence: the peer classifier needs scikit-learn: "
                 "pip install -e '.[studies]' (or --no-peer)")
    return HistGradientBoostingClassifier


class Trees:
    """P(right | features) by scikit-learn's gradient-boosted trees, the map a category."""

    name = "boosted trees (scikit-learn)"

    def __init__(self, X: np.ndarray, ok: np.ndarray):
        HistGradientBoostingClassifier = need_sklearn()
        Xr, y = rows(X, ok)
        self.model = HistGradientBoostingClassifier(
            max_iter=100, learning_rate=0.1, max_leaf_nodes=31, early_stopping=False,
            categorical_features=[FEATURES.index("map")], random_state=0)
        self.model.fit(Xr, y)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.model.predict_proba(X.reshape(-1, X.shape[-1]))[:, 1].reshape(X.shape[:-1])


class Sugeno:
    """P(right | features) by one first-order Sugeno system a map over ANFIS_INPUTS (2
    gbellmf terms each, genfis's grid), tuned by ANFIS against 0/1, clipped to [0, 1]."""

    name = "ANFIS, first-order Sugeno a map"

    def __init__(self, X: np.ndarray, ok: np.ndarray, seed: int = 0):
        from fusionstereo.fuzzy.learn import genfis, tune   # deferred: the fuzzy learner's imports
        cols = [FEATURES.index(n) for n in ANFIS_INPUTS]
        rng = np.random.default_rng(seed)
        self.systems, self.results = [], []
        for k in range(X.shape[0]):
            Xk, yk = X[k][:, cols].astype(float), ok[k].astype(float)
            idx = rng.permutation(len(yk))[: int(ANFIS_ROWS * 1.1)]
            cut = ANFIS_ROWS if len(idx) > ANFIS_ROWS else int(len(idx) * 0.9)
            fit, check = idx[:cut], idx[cut:]
            fis = genfis(Xk[fit], yk[fit], n_terms=2,
                         names=[*(n.replace("-", "_") for n in ANFIS_INPUTS), "right"])
            result = tune(fis, Xk[fit], yk[fit], check=(Xk[check], yk[check]), epochs=ANFIS_EPOCHS)
            self.systems.append(result.system)
            self.results.append(result)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        cols = [FEATURES.index(n) for n in ANFIS_INPUTS]
        out = np.empty(X.shape[:-1], np.float32)
        for k, system in enumerate(self.systems):
            Xk = X[k].reshape(-1, X.shape[-1])[:, cols].astype(float)
            out[k] = np.clip(system.evaluate_exact(*Xk.T), 0.0, 1.0).reshape(out.shape[1:])
        return out


def load(f: Path) -> dict:
    with np.load(f) as z:
        return {k: z[k] for k in z.files if k != "code"}


def folds_of(cells: list[dict], kind: str, seeds: int) -> list[tuple[list[int], list[int]]]:
    """(fitting cells, scored cells) of each model: two folds (the real cells with seeds 1
    to N/2 | the rest) for the degraded cells, one scene out at a time for paper-six."""
    if kind == "degraded":
        a = [i for i, c in enumerate(cells) if c["key"] <= seeds // 2]
        b = [i for i, c in enumerate(cells) if c["key"] > seeds // 2]
        return [(a, b), (b, a)]
    scenes = sorted({c["key"] for c in cells})
    return [([i for i, c in enumerate(cells) if c["key"] != s],
             [i for i, c in enumerate(cells) if c["key"] == s]) for s in scenes]


def over(bads: list[float], bests: list[float]) -> tuple[int, float]:
    lost = np.array(bads) - np.array(bests)
    return int((lost > BOUND).sum()), float(np.mean(bads))


def score(cells: list[dict], kind: str, seeds: int, methods, progress=print) -> list[str]:
    """Fit each method's model per fold, choose its margin on the fold it was fitted on,
    and put the scored fold's bad1 in each cell's ``bad1``; the names of what was added."""
    from fusionstereo.matching.metrics import evaluate
    folds = folds_of(cells, kind, seeds)
    samples = [c.pop("sample") for c in cells]
    models = []
    for make in methods:
        for f, (fit, _) in enumerate(folds):
            X = np.concatenate([samples[i][0] for i in fit], 1)
            ok = np.concatenate([samples[i][1] for i in fit], 1)
            models.append((make.name, f, make(X, ok)))
            progress(f"fitted {make.name}, fold {f + 1} of {len(folds)} ({X.shape[1]} pixels a map)")
    # per cell, model and margin: the chosen map's bad1
    got = {}
    for i, c in enumerate(cells):
        cell = load(c["file"])
        X, stack = features(cell)
        for name, f, model in models:
            p = predict(model, X, stack)
            for m in MARGINS:
                got[name, f, i, m] = evaluate(choose(stack, p, m), cell["gt"])["bad1"]
        del X
        if (i + 1) % 25 == 0 or i + 1 == len(cells):
            progress(f"chose {i + 1} of {len(cells)} cells")
    names = []
    for make in methods:
        for f, (fit, scored) in enumerate(folds):
            # the margin of the fewest cells over the bound, then the lowest mean, on the fit
            best_m = min(MARGINS, key=lambda m: over([got[make.name, f, i, m] for i in fit],
                                                     [cells[i]["best"] for i in fit]))
            progress(f"{make.name}, fold {f + 1}: margin {best_m}")
            for i in scored:
                cells[i]["bad1"][f"{make.name} (folds)"] = got[make.name, f, i, best_m]
                cells[i]["margin"] = best_m
        names.append(f"{make.name} (folds)")
    return names


def base_scores(cell) -> tuple[dict, float]:
    """bad1 of the default, each single, and the two oracles; the best single's."""
    from fusionstereo.matching.metrics import evaluate
    stack = np.stack([cell[n] for n in MAPS])
    gt = cell["gt"]
    with np.errstate(invalid="ignore"):
        err = np.abs(stack - gt)
    err = np.where(np.isfinite(err), err, np.inf)
    out = {n: evaluate(cell[n], gt)["bad1"] for n in MAPS}
    out["oracle per cell (bound)"] = min(out.values())
    out["oracle per pixel (bound)"] = evaluate(
        np.take_along_axis(stack, np.argmin(err, axis=0)[None], 0)[0], gt)["bad1"]
    return out, min(out[c] for c in COSTS)


def ranking(cells: list[dict], kind: str, seeds: int, methods) -> None:
    """How each method's P ranks the sampled pixels of the cells its first fold's model did
    not see: per map the area under the ROC curve of P against being right, where the maps
    differ in being right; and there, how often the map of the highest P is right, beside
    the fused map and the best map of each pixel (always)."""
    from sklearn.metrics import roc_auc_score
    fit, scored = folds_of(cells, kind, seeds)[0]
    X = np.concatenate([cells[i]["sample"][0] for i in fit], 1)
    ok = np.concatenate([cells[i]["sample"][1] for i in fit], 1)
    Xs = np.concatenate([cells[i]["sample"][0] for i in scored], 1)
    oks = np.concatenate([cells[i]["sample"][1] for i in scored], 1)
    differ = (oks.sum(axis=0) > 0) & (oks.sum(axis=0) < len(MAPS))
    print(f"\n{differ.sum()} sampled pixels of {len(scored)} cells where the maps differ in being "
          f"right: the fused map is right at {100 * oks[0, differ].mean():.1f} %\n")
    print("| model | " + " | ".join(f"AUC {n}" for n in MAPS) + " | map of the highest P right |")
    print("|---" * (len(MAPS) + 2) + "|")
    for make in methods:
        p = make(X, ok)(Xs)[:, differ]
        aucs = [roc_auc_score(oks[k, differ], p[k]) for k in range(len(MAPS))]
        right = np.take_along_axis(oks[:, differ], np.argmax(p, axis=0)[None], 0)[0]
        print(f"| {make.name} | " + " | ".join(f"{a:.3f}" for a in aucs) +
              f" | {100 * right.mean():.1f} % |")


def timing(reg, repeats: int, methods) -> None:
    """What the choice costs on Motorcycle under noise-8, each step over OpenCV SGBM's match
    in the same repeat (median over ``repeats``): the default's match, the three singles',
    the features and each method's choice (its model fitted on the cell itself: the time does
    not depend on what it learned)."""
    import time
    base = reg.create("dataset", "motorcycle", {})
    pair = apply_named(base.load(base.pairs()[0]), "noise-8", reg)
    sgbm = reg.create("matcher", "opencv-sgbm")
    # no stage cache: each repeat matches anew, as a pair's first match does
    pipes = {n: Pipeline(get_registry().get("matcher", "fusion").default_pipeline() if n == "default"
                         else predictors.single(n), reg, cache=StageCache(enabled=False)) for n in MAPS}
    cell = collect(pair, reg)
    X, ok = sample(cell, "timing")
    models = {make.name: make(X, ok) for make in methods}
    ratios = {}
    for _ in range(repeats):
        t = time.perf_counter()
        sgbm.match(pair)
        unit = time.perf_counter() - t
        for n, pipe in pipes.items():
            t = time.perf_counter()
            pipe.run(pair)
            ratios.setdefault(f"match: {n}", []).append((time.perf_counter() - t) / unit)
        t = time.perf_counter()
        Xc, stack = features(cell)
        ratios.setdefault("features", []).append((time.perf_counter() - t) / unit)
        for name, model in models.items():
            t = time.perf_counter()
            choose(stack, predict(model, Xc, stack), 0.0)
            ratios.setdefault(f"choice: {name}", []).append((time.perf_counter() - t) / unit)
    print(f"\nMotorcycle noise-8, x OpenCV SGBM's match in the same repeat (median of {repeats}):\n")
    for what, r in ratios.items():
        print(f"| {what} | {np.median(r):.2f} |")
    singles = sum(np.median(ratios[f"match: {c}"]) for c in COSTS)
    print(f"| the three singles together | {singles:.2f} |")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--maps", default="/tmp/map-confidence")
    ap.add_argument("--shared", default=str(ROOT.parent / "shared" / "data" / "middlebury-2005"))
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--cells", choices=("degraded", "paper-six"), default="degraded")
    ap.add_argument("--collect-only", action="store_true", help="keep the maps, score nothing")
    ap.add_argument("--timing", type=int, default=0, metavar="REPEATS",
                    help="only time the matches and the choice on Motorcycle under noise-8")
    ap.add_argument("--ranking", action="store_true",
                    help="only how the first fold's models rank the other fold's sampled pixels")
    ap.add_argument("--no-peer", action="store_true", help="without the scikit-learn peer")
    ap.add_argument("--score-only", action="store_true", help="score the maps already kept, by whatever code")
    args = ap.parse_args()
    folder = Path(args.maps)
    folder.mkdir(parents=True, exist_ok=True)
    reg = get_registry()
    if args.timing:
        timing(reg, args.timing, [Sugeno] + ([] if args.no_peer else [Trees]))
        return 0
    cells = keep(folder, reg, args.cells, Path(args.shared), args.seeds, args.score_only)
    if args.collect_only or not cells:
        return 0
    methods = [Sugeno] + ([] if args.no_peer else [Trees])
    if not args.no_peer:
        need_sklearn()
    for c in cells:
        cell = load(c["file"])
        c["bad1"], c["best"] = base_scores(cell)
        c["sample"] = sample(cell, c["file"].stem)
    if args.ranking:
        ranking(cells, args.cells, args.seeds, methods)
        return 0
    names = [*MAPS, *score(cells, args.cells, args.seeds, methods,
                           lambda s: print(s, file=sys.stderr, flush=True)),
             "oracle per cell (bound)", "oracle per pixel (bound)"]
    conds = predictors.CONDITIONS if args.cells == "degraded" else condition_names("paper-six")
    consensus.table(cells, names, conds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
