"""The training recipe of the rule base fusion-learned (plugins/rulebase/fusion-learned.toml).

    python studies/learn-fusion.py [--out plugins/rulebase/fusion-learned.toml] [--cache DIR]
    python studies/learn-fusion.py --figures docs/figures      # its surfaces, nothing learned
    python studies/learn-fusion.py --pixel-leans 0.5,1         # the mixture with agree:COST too

fusion-learned rates each cost by fusion-rated's rating (steep at both ends), or as it is,
and averages the ratings weighted by how far each cost is trusted in the pair: its rules read
the cost's term and how the two views differ, so that each corner has its own weights, the
rule weights of that corner's rules. The corners, while the pair's ``blocking`` (one view
shows JPEG's blocks) is Low: noise Low and blur Low (clean), noise High and blur Low (noisy),
blur High (a blurred view also reads as less noisy, so noise does not split it) split by the
pair's ``streak`` into blurred (streak Low: a Gaussian, alike in every direction) and
streaked (streak High: a motion streak); and two where blocking is High (JPEG's blocks also
read as noise: blocking tells them apart), split by blur (a blurred pair's views reach the
costs equalised by the default's ``defocus``, JPEG's alone do not; no tuning cell streaks a
JPEG view, so streak does not split that corner). This recipe learns the weights from
ground truth on the tuning data only: Motorcycle, the four shared Middlebury scenes and
synthetic tuning scenes (seeds 1 to 12; the held-out ones are seeds 101 on), after the whole
pipeline (the equalisers, SGM and the refiners): per degraded corner, every point of a
mixture design over census, zncc and gradient-sad (``mixture``) runs the default pipeline on
the corner's cells. The bound of item 5 is the objective: per cell a point's regret is its
bad1 over the best single-cost pipeline of the cell (a cost as it is: the points of one
cost, not rated); over ALL the corner's cells, real and synthetic together, the point with
the fewest cells over 0.5 point wins, then the lowest worst regret, then the lowest mean
bad1 (rule weights: the point over its largest weight). The corners' cells, on each of the
five scenes and the twelve synthetic ones: noise-8 (noisy); blur-2 (blurred: blur 0.55 to
0.76, streak at most 0.08); motion-9 (streaked: blur 0.55 to 0.65, streak 0.12 to 0.26);
jpeg-15 (blocking High, blur Low; the five scenes only) and blur-jpeg (blocking High, blur
mostly High; streak at most 0.08). The clean corner keeps its point (``CLEAN``): it is not
searched again, so the default's clean pairs are rated as before.
NMI is left out: alone at the default's 3 x 3 windows it is 66 to 76 % bad1 on the degraded
Motorcycle cells (the best single cost 17 to 42 %), and its histograms are the slowest cost.
73 cells and 23 points in about 10 minutes on two cores (loaded by other work), 1.2 GB;
with ``--cache DIR`` a rerun measures only the cells whose views, stages or code changed.
"""
from __future__ import annotations

import argparse
import copy
import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from fusionstereo import fuzzy, get_registry
from fusionstereo.matching.cache import StageCache, source_digest
from fusionstereo.matching.conditions import apply_named
from fusionstereo.matching.io import atomic_path
from fusionstereo.matching.metrics import evaluate_pair
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo_plugins.fuser import following

ROOT = Path(__file__).resolve().parents[1]
COSTS = ["census", "zncc", "gradient-sad"]
# each corner by what its rules read of the views, and its tuning cells
CORNERS = {"clean": "noise is Low and blur is Low and blocking is Low",
           "noisy": "noise is High and blur is Low and blocking is Low",
           "blurred": "blur is High and streak is Low and blocking is Low",
           "streaked": "blur is High and streak is High and blocking is Low",
           "blocking": "blur is Low and blocking is High",
           "blurred-blocking": "blur is High and blocking is High"}
# the clean corner keeps the centroid, rated, without a lean: the point this search chose on
# paper-six's 11-20 of the five scenes (the lowest mean within the bound), by which the
# default's clean pairs are rated; its cells are not run again
CLEAN = (np.ones(3), 0.0, 0.0, 0.0)
GROUPS = {"noisy": ["noise-8"], "blurred": ["blur-2"], "streaked": ["motion-9"],
          "blocking": ["jpeg-15"], "blurred-blocking": ["blur-jpeg"]}
# synthetic tuning scenes beside them, as robustness.py renders its held-out ones but from
# seeds 1 to 12 (the held-out scenes are seeds 101 on), in every degraded corner but JPEG
# alone: where the best single cost changes from scene to scene (census, zncc, gradient-sad)
# five real scenes are too few to choose a corner's point on. With 40 (--synthetic 40,
# 185 cells, 13 minutes) the blurred corner takes zncc alone and the noisy one census and
# gradient-sad half as they are: 5 of the 185 cells over the bound against 8, but one of the
# 25 real degraded tuning cells of robustness.py over it (+0.52; mean 26.95 against 26.83 %),
# so the twelve stay. Counting the real cells over the bound first instead does not help:
# where one cost as it is is a real cell's best single cost its regret there is nil, so the
# blurred-blocking corner then takes gradient-sad as it is, 15 of its 45 cells over
SYNTHETIC = {"seeds": list(range(1, 13)), "width": 320, "height": 240, "max_disparity": 40,
             "n_objects": 5}
SYNTHETIC_GROUPS = {c: GROUPS[c] for c in ("noisy", "blurred", "streaked", "blurred-blocking")}
LEANS = (0.5, 1.0)        # the shares of a cost's weight that its distinct:COST Low takes
# the shares of a cost's weight that its agree:COST Low may take (--pixel-leans); none by
# default: on the 225 degraded tuning cells a pixel lean added to the shipped corners put 2
# to 6 real cells over the bound (docs/fuzzy-fusion.md), so the shipped rules read none
PIXEL_LEANS = ()
BOUND = 0.5               # points bad1 a corner's vector may lose to a cell's best single cost
COST_WEIGHT = 0.5      # the template's trust: a cost nobody learned weighs half the best
TERMS = ("Poor", "Weak", "Strong", "Excellent")
# a cost taken as it is: the output terms of the identity through the rating's knots
LINEAR = {"Poor": "Poor", "Weak": "Weak-linear", "Strong": "Strong-linear", "Excellent": "Excellent"}


def mixture(pixel_leans=None):
    """The mixture design, (weights, share taken as it is, lean, pixel lean) per point. Rated: each cost
    alone, the halves of each two costs (the simplex's edges) and the centroid; as it is:
    each cost alone (the single-cost pipelines each cell's bound is taken from); half rated,
    half as it is: census alone, zncc alone (the best single cost under most blur-2 cells)
    and census's half with gradient-sad. Each point of two costs or
    more also leans on the pair's most distinct cost (``lean`` 0.5 and 1: a cost whose
    distinct:COST is Low loses that share of its weight), and each such point again with a
    pixel lean of ``pixel_leans`` (default ``PIXEL_LEANS``: where a cost's agree:COST is
    Low, around a pixel where another cost's winners agree left against right more often,
    it loses that share of its weight there)."""
    singles = [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
    rated = [*singles, (0.5, 0.5, 0), (0.5, 0, 0.5), (0, 0.5, 0.5), (1 / 3, 1 / 3, 1 / 3)]
    points = ([(np.array(p, float), 0.0) for p in rated]
              + [(np.array(p, float), 1.0) for p in singles]
              + [(np.array(p, float), 0.5) for p in ((1, 0, 0), (0, 1, 0), (0.5, 0, 0.5))])
    mixed = [(w, share) for w, share in points if np.count_nonzero(w) > 1]
    pair = ([(w, share, 0.0, 0.0) for w, share in points]
            + [(w, share, lean, 0.0) for lean in LEANS for w, share in mixed])
    return pair + [(w, share, lean, pixel) for pixel in (PIXEL_LEANS if pixel_leans is None
                                                          else pixel_leans)
                   for w, share, lean, _ in pair if np.count_nonzero(w) > 1]


def choose(bad: list[list[float]], points) -> int:
    """The point of the bound: per cell its regret (bad1 over the cell's best single-cost
    pipeline: the points of one cost as it is); the point with the fewest cells over BOUND,
    then the lowest worst regret, then the lowest mean. ``bad``: per point, its bad1 per
    cell (all the corner's cells, real and synthetic together)."""
    b = np.asarray(bad, float)
    r = regrets(b, points)
    return int(np.lexsort((b.mean(axis=1), r.max(axis=1), (r > BOUND).sum(axis=1)))[0])


def regrets(bad: np.ndarray, points) -> np.ndarray:
    """Per point and cell, bad1 over the best single-cost pipeline's in that cell."""
    singles = [k for k, (w, share, *_) in enumerate(points) if share == 1 and np.count_nonzero(w) == 1]
    return bad - bad[singles].min(axis=0)


def rule_text(weights: dict) -> str:
    """The rules: each cost's four terms in each corner, weighed by the corner's weight, rated
    and as it is in the corner's shares (``weights``: corner -> (weights, share as it is,
    lean, pixel lean)): the two sets of rules are partitions of unity, so the cost's rating
    is the mixture. With a lean, each rule is split by the cost's distinct:COST, High at the
    full weight and Low at (1 - lean) of it; with a pixel lean, again by its agree:COST, High
    at the full weight and Low at (1 - pixel lean)."""
    lines = []
    for c in [*COSTS, "COST"]:
        for corner, views in CORNERS.items():
            w, share, lean, pixel = weights[corner]
            w, share, lean, pixel = ((COST_WEIGHT, 0.0, 0.0, 0.0) if c == "COST"
                                     else (w[COSTS.index(c)], share, lean, pixel))
            splits = [(a + b, ka * kb) for a, ka in _split(f"distinct:{c}", lean)
                      for b, kb in _split(f"agree:{c}", pixel)]
            for part, outputs in ((1 - share, TERMS), (share, [LINEAR[t] for t in TERMS])):
                for extra, k in splits:
                    if w * part * k <= 0:
                        continue
                    for term, out in zip(TERMS, outputs):
                        lines.append(f'    "if {c} is {term} and {views}{extra} then score is {out} '
                                     f'({w * part * k:.3g})",')
    return "rules = [\n" + "\n".join(lines) + "\n]\n"


def _split(name: str, lean: float) -> list[tuple[str, float]]:
    """A rule's parts on a confidence that leans it: none without a lean, else High at the
    full weight and Low at (1 - lean) of it."""
    return [("", 1.0)] if lean == 0 else [(f" and {name} is High", 1.0),
                                          (f" and {name} is Low", 1.0 - lean)]


def agree_inputs(rules: str) -> str:
    """The agree:COST inputs that ``rules`` read, as rule-base text: Low falls and High rises
    between 0.5 and 1 (1 for the cost that holds best around the pixel)."""
    return "".join(f"""# how well {c}'s winners agree left against right around the pixel (9 x 9), over the
# best such cost's there (1 for it)
[[inputs]]
name = "agree:{c}"
range = [0.0, 1.0]
terms = [
    {{ name = "Low", mf = "linzmf", params = [0.5, 1.0] }},
    {{ name = "High", mf = "linsmf", params = [0.5, 1.0] }},
]

""" for c in COSTS if f"agree:{c} is" in rules)


def write(weights: dict, out: Path, base: Path) -> None:
    """``base`` (fusion-learned's inputs and terms) with the rules of these weights, and the
    agree:COST inputs they read (fusion-learned's own rules read none)."""
    text = Path(base).read_text()
    head, _, rest = text.partition("rules = [")
    _, _, tail = rest.partition("\n]\n")
    rules = rule_text(weights)
    if "agree:" in rules and "agree:" not in tail:
        before, mark, after = tail.partition("[[outputs]]")
        tail = before + agree_inputs(rules) + mark + after
    with atomic_path(out) as tmp:
        Path(tmp).write_text(head + rules + tail)
    fuzzy.read(out)          # the file reads back


def pipeline(rulebase: str) -> dict:
    config = get_registry().get("matcher", "fusion").default_pipeline()
    config["costs"] = {c: {} for c in COSTS}
    config["fuser"] = {"plugin": "fuzzy", "rulebase": rulebase}
    return config


def cell_key(pair, seen, config: dict, code: str) -> str:
    """What a point's bad1 on a cell follows from, hashed: the pair (its views, ground truth
    and disparities), the views the equalisers give the costs (so a change of the equalisers
    that leaves the cell's views as they were keeps its figures), the other stages and the
    code (``source_digest``)."""
    h = hashlib.sha1(json.dumps({k: v for k, v in config.items() if k not in ("equaliser", "fuser")},
                                sort_keys=True).encode())
    h.update(code.encode())
    for a in (pair.left, pair.right, pair.gt, seen.left, seen.right):
        h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
    h.update(repr(pair.disparities).encode())
    return h.hexdigest()[:16]


def search(shared: Path, base: Path, folder: Path, log, cache_dir: Path | None = None,
           pixel_leans=PIXEL_LEANS) -> dict:
    """bad1 of every mixture point in every corner's cells: corner -> per point, per cell.
    ``cache_dir``: each cell's figures by ``cell_key`` and point (its rules' sha1), read
    back where a cell and a point were measured before; ``pixel_leans``: as ``mixture``'s."""
    reg = get_registry()
    points = mixture(pixel_leans)
    code = source_digest() if cache_dir is not None else ""
    files = []
    for k, (w, share, lean, pixel) in enumerate(points):   # each point as a rule base whose degraded corners agree
        f = folder / f"point-{k}.toml"
        write({c: CLEAN if c == "clean" else (w / w.max(), share, lean, pixel) for c in CORNERS},
              f, base)
        files.append(str(f))
    bad = {c: [[] for _ in points] for c in GROUPS}
    real = dict.fromkeys(GROUPS, 0)     # each corner's real cells (the first): for the report
    for name, params, groups in (("motorcycle", {}, GROUPS),
                                 ("middlebury", {"path": str(shared)}, GROUPS),
                                 ("synthetic", SYNTHETIC, SYNTHETIC_GROUPS)):
        ds = reg.create("dataset", name, params)
        for pid in ds.pairs():
            base_pair = ds.load(pid)
            for corner, conds in groups.items():
                for cond in conds:
                    pair = apply_named(base_pair, cond, reg, dataset=ds, pair_id=pid)
                    cache = StageCache()        # the costs once per cell, for every point
                    held, found = None, {}
                    if cache_dir is not None:
                        first = Pipeline(pipeline(files[0]), reg, cache)
                        held = cache_dir / f"{cell_key(pair, first.equalise(pair), pipeline(''), code)}.json"
                        found = json.loads(held.read_text()) if held.exists() else {}
                    for k, f in enumerate(files):
                        # the rules, inputs and terms, not the comments above them
                        rules = hashlib.sha1(Path(f).read_text().partition("rules = [")[2]
                                             .encode()).hexdigest()[:16]
                        if rules not in found:
                            disp = Pipeline(pipeline(f), reg, cache).run(pair).values
                            found[rules] = evaluate_pair(disp, pair)["bad1"]
                        bad[corner][k].append(found[rules])
                    if held is not None:
                        with atomic_path(held) as tmp:
                            Path(tmp).write_text(json.dumps(found))
                    real[corner] += name != "synthetic"
                    log(f"{pid} {cond}: " + ", ".join(f"{bad[corner][k][-1]:.1f}" for k in range(len(points))))
    return bad, real


def figures(rulebase: Path, folder: Path) -> None:
    """The learned rule base's control surfaces over census and the pair's noise or blur
    (the other inputs at their midpoints: a cost's slope is its share of the trust), and each
    cost's share of the trust over (noise, blur)."""
    from fusionstereo.fuzzy.plots import surface_figure   # deferred: matplotlib
    from fusionstereo.matching.io import pyplot, save_figure
    system, _ = following.following(fuzzy.read(rulebase), COSTS, "the recipe")
    names = [v.name for v in system.inputs]
    folder.mkdir(parents=True, exist_ok=True)
    # the surfaces hold the inputs they do not draw at their ranges' middles: blocking's
    # drawn over [0, 0.2] holds it at 0.1, Low, so that they show the other corners; streak
    # over [0, 0.1] at 0.05, Low (a blurred pair is the Gaussian's corner); over
    # census and noise, blur's over [0, 0.3] holds it at 0.15, Low (clean to noisy), and over
    # census and blur, noise is held at 0.5, High (noisy to blurred); every distinct:COST,
    # drawn over [0.9, 1], at 0.95: the costs alike in distinctness, so no lean tells them apart
    for view, other, held in (("noise", "blur", (0.0, 0.3)), ("blur", "noise", (0.0, 1.0))):
        shown = copy.deepcopy(system)
        shown.inputs[names.index("blocking")].range = (0.0, 0.2)
        shown.inputs[names.index("streak")].range = (0.0, 0.1)      # held at 0.05, Low
        for v in shown.inputs:
            if v.name.startswith("distinct:"):
                v.range = (0.9, 1.0)
        shown.inputs[names.index(other)].range = held
        surface_figure(shown, folder / f"fusion-learned-census-{view}.png",
                       inputs=(names.index("census"), names.index(view)))
    # and census against zncc in the blurred corner (noise and blur at 0.5, both High)
    surface_figure(shown, folder / "fusion-learned-surface.png",
                   inputs=(names.index("census"), names.index("zncc")))
    plt = pyplot()
    x = np.linspace(0, 1, 41)
    N, B = np.meshgrid(x, x)
    fig, axes = plt.subplots(1, len(COSTS), figsize=(3.4 * len(COSTS), 3.0), squeeze=False)
    im = None
    for ax, c in zip(axes[0], COSTS):   # a cost's rating from 0 to 1, the others held at 0
        args = {n: np.full_like(N, float(n.startswith("distinct:"))) for n in names}
        args["noise"], args["blur"] = N, B
        lo = system.evaluate_exact(*[args[n] for n in names])
        args[c] = np.ones_like(N)
        share = system.evaluate_exact(*[args[n] for n in names]) - lo
        im = ax.contourf(N, B, share, levels=np.linspace(0, 1, 11), cmap="viridis")
        ax.set_title(f"{c}: share of the trust", fontsize=9)
        ax.set_xlabel("noise")
        ax.set_ylabel("blur")
    fig.colorbar(im, ax=list(axes[0]), fraction=0.02)
    save_figure(fig, folder / "fusion-learned-trust.png", dpi=100)


def main() -> int:
    ap = argparse.ArgumentParser()
    default = ROOT / "plugins" / "rulebase" / "fusion-learned.toml"
    ap.add_argument("--out", default=str(default))
    ap.add_argument("--shared", default=str(ROOT.parent / "shared" / "data" / "middlebury-2005"))
    ap.add_argument("--cache", default="", help="keep each cell's figures in this folder "
                    "and read them back where the cell's views, stages and code are as they were")
    ap.add_argument("--figures", default="", help="write the rule base's surfaces and trust "
                    "shares in this folder (and learn nothing)")
    ap.add_argument("--pixel-leans", default="", help="also the mixed points with these "
                    "pixel leans on agree:COST, comma-separated shares in (0, 1] (e.g. 0.5,1)")
    ap.add_argument("--synthetic", type=int, default=len(SYNTHETIC["seeds"]),
                    help="synthetic tuning scenes, seeds 1 to N (at most 100: the held-out "
                    "scenes are seeds 101 on)")
    args = ap.parse_args()
    if not 0 <= args.synthetic <= 100:
        ap.error(f"--synthetic {args.synthetic}: 0 to 100 scenes (seeds 101 on are held out)")
    SYNTHETIC["seeds"] = list(range(1, args.synthetic + 1))
    try:
        leans = tuple(float(x) for x in args.pixel_leans.split(",") if x.strip())
    except ValueError:
        ap.error(f"--pixel-leans {args.pixel_leans!r}: comma-separated numbers in (0, 1] expected")
    if any(not 0 < x <= 1 for x in leans):
        ap.error(f"--pixel-leans {args.pixel_leans!r}: each share in (0, 1]")
    if args.figures:
        figures(Path(args.out), Path(args.figures))
        return 0
    points = mixture(leans)
    with tempfile.TemporaryDirectory() as tmp:
        if args.cache:
            Path(args.cache).mkdir(parents=True, exist_ok=True)
        means, real = search(Path(args.shared), default, Path(tmp),
                       lambda line: print(line, file=sys.stderr, flush=True),
                       Path(args.cache) if args.cache else None, leans)
    weights = {"clean": CLEAN}
    for corner, bad in means.items():
        k = choose(bad, points)
        weights[corner] = (points[k][0] / points[k][0].max(), *points[k][1:])
        b = np.asarray(bad)
        r = regrets(b, points)
        regret, over = r.max(axis=1), (r > BOUND).sum(axis=1)
        over_real = (r[:, :real[corner]] > BOUND).sum(axis=1)
        print(f"{corner} ({b.shape[1]} cells, {real[corner]} real): " + ", ".join(
            f"({', '.join(f'{x:.2f}' for x in p)}; {share:g} as it is; lean {lean:g}; pixel "
            f"{pixel:g}) mean {b[j].mean():.2f} worst {regret[j]:+.2f} over {over[j]} "
            f"({over_real[j]} real)"
            for j, (p, share, lean, pixel) in enumerate(points)) + f"; chosen {k}", flush=True)
    write(weights, Path(args.out), default)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
