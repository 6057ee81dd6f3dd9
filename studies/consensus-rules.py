"""How much a per-pixel combination of the default's map with the single-cost pipelines'
maps could gain on a degraded pair, on the tuning cells only (docs/fuzzy-fusion.md,
"Combining the maps instead").

    python studies/consensus-rules.py [--maps /tmp/consensus-maps] [--seeds 40] [--no-learn]

Per cell (Motorcycle, the four shared Middlebury scenes and synthetic tuning scenes of seeds
1 to N, rendered as studies/cost-predictors.py renders them, under noise-8, blur-2, motion-9,
jpeg-15 and blur-jpeg) it keeps the default pipeline's map and each single-cost pipeline's
(census, zncc, gradient-sad alone: cost-predictors' singles), with the right-view winners of
each one's SGM, in ``--maps`` (one npz a cell, so a rerun only matches what is missing or was kept by other code).
Then it scores each combination rule of ``rules``, per pixel over those maps, and a learned
selector (a conditional logit over the four maps, ``features``) in two folds: mean bad1, the
cells more than 0.5 point over the cell's best single cost (issue 38 item 5's bound) and the
worst regret, real and synthetic cells apart, by condition.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import zlib
from pathlib import Path

import numpy as np

from fusionstereo import get_registry
from fusionstereo.matching.conditions import apply_named
from fusionstereo.matching.cache import source_digest
from fusionstereo.matching.io import atomic_path
from fusionstereo.matching.metrics import evaluate
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo_plugins.fuser import confidence
from fusionstereo_plugins.refiner.lr_check import lr_consistent

ROOT = Path(__file__).resolve().parents[1]
# the singles, cells and conditions of studies/cost-predictors.py (a script, loaded by path)
_spec = importlib.util.spec_from_file_location("cost_predictors", ROOT / "studies" / "cost-predictors.py")
predictors = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(predictors)
COSTS, CONDITIONS, BOUND = predictors.COSTS, predictors.CONDITIONS, predictors.BOUND
MAPS = ["default", *COSTS]


def runs(pair, reg):
    """(name, result) of the default's match and each single's, in MAPS' order."""
    for name in MAPS:
        config = (get_registry().get("matcher", "fusion").default_pipeline() if name == "default"
                  else predictors.single(name))
        yield name, Pipeline(config, reg).run(pair)


def collect(pair, reg) -> dict:
    """The default's and each single's map, their SGM right-view winners, the truth and the
    pair's view confidences."""
    out = {"gt": pair.gt.astype(np.float32)}
    for name, result in runs(pair, reg):
        out[name] = result.values.astype(np.float32)
        out[f"{name}-right"] = np.asarray(result.extras["right"], np.float32)
    out["views"] = np.array([confidence.view_confidence(k, pair.left, pair.right)
                             for k in confidence.VIEWS])
    return out


def local_agreement(maps: list, rights: list, radius: int) -> np.ndarray:
    """K x H x W: per map, the share of the (2 radius + 1)^2 box around each pixel whose
    disparity its own right-view winners confirm within one (lr-check's test)."""
    import cv2   # deferred: only the boxed shares need it
    k = 2 * radius + 1
    return np.stack([cv2.blur(lr_consistent(d, r, 1.0).astype(np.float32), (k, k),
                              borderType=cv2.BORDER_REFLECT) for d, r in zip(maps, rights)])


def choose(stack: np.ndarray, shares: np.ndarray, margin: float) -> np.ndarray:
    """Per pixel, the map of the largest share; the fused one (``stack[0]``) unless another's
    is larger by more than ``margin``."""
    shares = shares.copy()
    shares[0] += margin
    return np.take_along_axis(stack, np.argmax(shares, axis=0)[None], 0)[0]


def near(a, b, tol=1.0):
    with np.errstate(invalid="ignore"):
        return np.abs(a - b) <= tol


def vote(stack: np.ndarray, weights: np.ndarray, bias: float) -> np.ndarray:
    """Per pixel, the candidate (stack[0] the fused one) with the largest weight of maps
    within one disparity of it; the fused one wins ties (``bias`` added to its own)."""
    K = stack.shape[0]
    support = np.zeros_like(stack)
    for k in range(K):
        for j in range(K):
            support[k] += weights[j] * near(stack[k], stack[j])
    support[0] += bias
    best = np.argmax(support, axis=0)
    return np.take_along_axis(stack, best[None], 0)[0]


def two_agree(f, singles, held=None, fused_held=None) -> np.ndarray:
    """The fused map, except where two single-cost maps agree within one with each other
    and neither with it: there their mean (of the first such pair). With ``held`` (per
    single, a confidence of each pixel) only where both singles' is above ``fused_held``
    (the fused map's)."""
    out = f.copy()
    n = len(singles)
    done = np.zeros(f.shape, bool)
    for i in range(n):
        for j in range(i + 1, n):
            a, b = singles[i], singles[j]
            m = near(a, b) & ~near(a, f) & ~near(b, f) & ~done
            if held is not None:
                m &= (held[i] > fused_held) & (held[j] > fused_held)
            out[m] = 0.5 * (a[m] + b[m])
            done |= m
    return out


def rules(cell) -> dict:
    f = cell["default"]
    singles = [cell[c] for c in COSTS]
    stack = np.stack([f, *singles])
    maps, rights = [cell[n] for n in MAPS], [cell[f"{n}-right"] for n in MAPS]
    lr = local_agreement(maps, rights, 0)
    gt = cell["gt"]
    with np.errstate(invalid="ignore"):
        err = np.abs(stack - gt)
    err = np.where(np.isfinite(err), err, np.inf)
    out = {
        "default": f,
        "median of the four": np.nanmedian(stack, axis=0),
        "median of the three singles": np.nanmedian(stack[1:], axis=0),
        "two singles agree, not the fused": two_agree(f, singles),
        "two agree, both lr hold, the fused's fails": two_agree(f, singles, lr[1:], lr[0]),
        "two agree, both lr hold": two_agree(f, singles, lr[1:], 0.5),
        **{f"two agree, both local lr {2 * r + 1}x{2 * r + 1} above the fused's": two_agree(
            f, singles, (sh := local_agreement(maps, rights, r))[1:], sh[0])
           for r in (3, 7)},
        "three singles agree, not the fused": np.where(
            near(singles[0], singles[1]) & near(singles[0], singles[2]) & near(singles[1], singles[2])
            & ~near(singles[0], f) & ~near(singles[1], f) & ~near(singles[2], f),
            np.nanmedian(stack[1:], axis=0), f),
        "vote, the fused counting 2 (ties: fused)": vote(
            stack, np.array([2, 1, 1, 1], np.float32)[:, None, None], 0.5),
        **{f"vote weighted by local lr {2 * r + 1}x{2 * r + 1} (ties: fused)": vote(
            stack, local_agreement(maps, rights, r), 0.01) for r in (3, 7)},
        "vote (ties: fused)": vote(stack, np.ones(len(MAPS), np.float32)[:, None, None], 0.5),
        "vote weighted by lr (ties: fused)": vote(stack, lr, 0.5),
        "vote weighted by lr + 0.5 (ties: fused)": vote(stack, lr + 0.5, 0.25),
        "fused unless its lr fails and a single's holds": np.where(
            (lr[0] == 0) & (lr[1:].max(axis=0) > 0),
            np.take_along_axis(stack[1:], np.argmax(lr[1:], axis=0)[None], 0)[0], f),
        **{f"local lr {2 * r + 1}x{2 * r + 1}, fused unless beaten by {m}": choose(
            stack, local_agreement(maps, rights, r), m)
           for r in (3, 7, 15) for m in (0.05, 0.15)},
        "the map of the highest lr share": stack[int(np.argmax(lr.reshape(len(MAPS), -1).mean(axis=1)))],
        "oracle per cell (bound)": stack[int(np.argmin([np.mean(~(e <= 1)) for e in err]))],
        "oracle per pixel (bound)": np.take_along_axis(stack, np.argmin(err, axis=0)[None], 0)[0],
    }
    return out


SAMPLES = 4000      # pixels a cell where the maps differ in being right, for the selector
RADII = (0, 3, 7, 15)


def features(cell) -> tuple[np.ndarray, np.ndarray]:
    """(K x H x W x P features of each candidate map at each pixel, K x H x W maps): its
    left-right agreement boxed over each of RADII, how many other maps agree with it within
    one (over 3), the same weighted by their 7 x 7 agreement, and the candidate's own
    constant and its slopes along the pair's noise, blur, blocking and streak."""
    maps, rights = [cell[n] for n in MAPS], [cell[f"{n}-right"] for n in MAPS]
    stack = np.stack(maps)
    shares = {r: local_agreement(maps, rights, r) for r in RADII}
    K = len(MAPS)
    out = []
    for k in range(K):
        agree = np.zeros(stack.shape[1:], np.float32)
        weighted = np.zeros(stack.shape[1:], np.float32)
        for j in range(K):
            if j != k:
                n = near(stack[k], stack[j]).astype(np.float32)
                agree += n
                weighted += n * shares[7][j]
        own = np.zeros((K, 1 + len(confidence.VIEWS)), np.float32)
        own[k] = np.r_[1.0, cell["views"]]
        planes = np.stack([*(shares[r][k] for r in RADII), agree / (K - 1), weighted / (K - 1)], -1)
        out.append(np.concatenate([planes, np.broadcast_to(own.ravel(), (*planes.shape[:2], own.size))], -1))
    return np.stack(out), stack


def sample(cell, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(K x n x P features, K x n right) at up to SAMPLES pixels (seeded by the cell's name)
    where some maps are within one of the truth and some not."""
    X, stack = features(cell)
    with np.errstate(invalid="ignore"):
        ok = np.abs(stack - cell["gt"]) <= 1
    count = ok.sum(axis=0).ravel()
    idx = np.flatnonzero((count > 0) & (count < len(MAPS)))
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    idx = rng.choice(idx, min(SAMPLES, idx.size), replace=False) if idx.size else idx
    return X.reshape(len(MAPS), -1, X.shape[-1])[:, idx], ok.reshape(len(MAPS), -1)[:, idx]


def fit(X: np.ndarray, ok: np.ndarray, steps: int = 300) -> np.ndarray:
    """Weights of a conditional logit over the candidates (each pixel's choice the softmax of
    X @ w), fitted by Adam to the log-probability of choosing a right map; L2 1e-3."""
    w = np.zeros(X.shape[-1])
    m, v = np.zeros_like(w), np.zeros_like(w)
    for t in range(1, steps + 1):
        s = X @ w
        p = np.exp(s - s.max(axis=0))
        p /= p.sum(axis=0)
        q = p * ok / np.maximum((p * ok).sum(axis=0), 1e-12)
        g = -np.einsum("kn,knp->p", q - p, X) / X.shape[1] + 1e-3 * w
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        w -= 0.05 * (m / (1 - 0.9 ** t)) / (np.sqrt(v / (1 - 0.999 ** t)) + 1e-8)
    return w


def select(cell, *weights: np.ndarray) -> list[np.ndarray]:
    """Per set of weights, the map of each pixel's highest-rated candidate (ties: the fused)."""
    X, stack = features(cell)
    return [np.take_along_axis(stack, np.argmax(X @ w, axis=0)[None], 0)[0] for w in weights]


def table(rows: list[dict], names: list[str], conditions=CONDITIONS) -> None:
    for group in ("real", "synthetic"):
        sub = [r for r in rows if r["group"] == group]
        if not sub:
            continue
        print(f"\n{group} cells ({len(sub)}): mean bad1 (cells over best single + {BOUND}, "
              "worst regret)\n")
        print("| rule | " + " | ".join([*conditions, "all"]) + " |")
        print("|---" * (len(conditions) + 2) + "|")
        for n in names:
            line = []
            for cond in [*conditions, "all"]:
                s = [r for r in sub if cond == "all" or r["condition"] == cond]
                lost = np.array([r["bad1"][n] - r["best"] for r in s])
                line.append(f"{np.mean([r['bad1'][n] for r in s]):.2f} ({int((lost > BOUND).sum())}, "
                            f"{lost.max():+.2f})")
            print(f"| {n} | " + " | ".join(line) + " |")
        print("| best single | " + " | ".join(
            f"{np.mean([r['best'] for r in sub if c == 'all' or r['condition'] == c]):.2f}"
            for c in [*conditions, "all"]) + " |")


def current(f: Path, code: str) -> bool:
    """Whether a cell's maps were kept by this code (``source_digest``): a change of a cost,
    SGM or a refiner matches the cell again."""
    if not f.exists():
        return False
    with np.load(f) as z:
        return "code" in z.files and str(z["code"]) == code


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--maps", default="/tmp/consensus-maps")
    ap.add_argument("--shared", default=str(ROOT.parent / "shared" / "data" / "middlebury-2005"))
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--score-only", action="store_true", help="score the maps already kept, by whatever code")
    ap.add_argument("--learn", action=argparse.BooleanOptionalAction, default=True,
                    help="also fit and score the learned selector (two folds)")
    args = ap.parse_args()
    folder = Path(args.maps)
    folder.mkdir(parents=True, exist_ok=True)
    reg = get_registry()
    code = source_digest()
    rows = []
    for label, ds in predictors.cells(reg, Path(args.shared), args.seeds):
        for pid in ds.pairs():
            base = None
            for cond in CONDITIONS:
                f = folder / f"{label}-{pid}-{cond}.npz"
                if args.score_only and not f.exists():
                    continue
                if not args.score_only and not current(f, code):
                    base = base or ds.load(pid)
                    cell = collect(apply_named(base, cond, reg, dataset=ds, pair_id=pid), reg)
                    with atomic_path(f) as tmp:
                        with open(tmp, "wb") as fh:
                            np.savez_compressed(fh, code=np.array(code), **cell)
                    print(f"{label} {pid} {cond}", file=sys.stderr, flush=True)
                with np.load(f) as z:
                    cell = {k: z[k] for k in z.files if k != "code"}
                bad = {n: evaluate(m, cell["gt"])["bad1"] for n, m in rules(cell).items()}
                best = min(evaluate(cell[c], cell["gt"])["bad1"] for c in COSTS)
                seed = int(pid.split("-")[-1]) if label == "synthetic" else 0
                rows.append({"group": "synthetic" if label == "synthetic" else "real",
                             "condition": cond, "seed": seed, "file": f, "best": best,
                             "bad1": bad, "sample": sample(cell, f.stem) if args.learn else None})
    names = list(rows[0]["bad1"]) if rows else []
    if args.learn and rows:
        # two folds: the real cells with the first half of the synthetic seeds, the second
        # half; each fold's cells chosen by the weights fitted on the other's
        half = args.seeds // 2
        folds = [[r for r in rows if r["seed"] <= half], [r for r in rows if r["seed"] > half]]
        weights = [fit(np.concatenate([r["sample"][0] for r in fold], 1),
                       np.concatenate([r["sample"][1] for r in fold], 1)) for fold in folds]
        every = fit(np.concatenate([r["sample"][0] for r in rows], 1),
                    np.concatenate([r["sample"][1] for r in rows], 1))
        for i, fold in enumerate(folds):
            for r in fold:
                with np.load(r["file"]) as z:
                    cell = {k: z[k] for k in z.files if k != "code"}
                other, inside = select(cell, weights[1 - i], every)
                r["bad1"]["learned selector (2-fold)"] = evaluate(other, cell["gt"])["bad1"]
                r["bad1"]["learned selector (in sample)"] = evaluate(inside, cell["gt"])["bad1"]
        names += ["learned selector (2-fold)", "learned selector (in sample)"]
        print("selector weights, all cells: " + " ".join(f"{x:.3f}" for x in every))
    table(rows, names)
    return 0


if __name__ == "__main__":
    sys.exit(main())
