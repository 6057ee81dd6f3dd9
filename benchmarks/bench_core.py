"""Speed against OpenCV's StereoSGBM as its users call it (``compute`` on 8-bit grey views made
before the clock starts), in the same process, on Motorcycle (741 x 500, disparities 0..63).

    python benchmarks/bench_core.py [--repeats 7]    # exit 1 if a target is missed

A ratio is the median over repeats of time / SGBM's time in the same repeat (run back to back,
so the machine's drift cancels), the repeats' range in brackets; each repeat gets a fresh pair
(the right view one 8-bit step brighter), the stage cache is off, a warm-up call loads numba's
code first. Targets: the default at most 10 x (aim 5 x), the real-time preset 1.5 x (aim 1 x),
the paper-style pipeline (SLIC 800, ncc + nmi + gradient-sad, the fuzzy selector) 5 x, each
cost in segment and pixel mode 1.5 x (nmi 3 x), each shipped fusion rule base's fuse step
1.5 x the weighted sum's; also the segmenters beside scikit-image's and two threads against
one, and the equalisers on a clean and a degraded pair. Figures go to
benchmarks/results/bench_core.json.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
from skimage import segmentation as sks

from record import figure, write

from fusionstereo import FuseContext, fuzzy, get_registry
from fusionstereo.matching.cache import StageCache
from fusionstereo.matching.conditions import apply_named
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo.matching.threads import n_threads, set_threads
from fusionstereo.matching.types import StereoPair, Support
from fusionstereo_plugins.fuser import following
from fusionstereo_plugins.matcher import grey_u8

COST_TARGET = {"nmi": 3.0}            # x SGBM; every other cost 1.5
# the default with another fuzzy fuser: each shipped fusion rule base as studies/ tuned it,
# and the former default (fusion-rated over census and zncc)
FUZZY_DEFAULTS = {name: tomllib.loads((Path(__file__).parent / "ablation" / f"{name}.toml")
                                      .read_text())["pipeline"]
                  for name in ("fuzzy-confidence-tuned", "fuzzy-fuser-tuned", "fuzzy-rated")}
PAPER = {
    "support": {"mode": "segments"},
    "segmenter": {"plugin": "slic", "n_segments": 800},
    "costs": {"ncc": {}, "nmi": {"bins": 32}, "gsad": {"plugin": "gradient-sad"}},
    "fuser": {"plugin": "mix", "inputs": {"dc1": ["ncc"], "dc2": ["nmi", "gsad"]}, "weight": 0.5},
    "selector": {"plugin": "fuzzy", "rulebase": "radiometric-36", "inputs": ["dc1", "dc2"]},
}


def fuzzy_fuser(b, reg, support, rulebase, inputs, repeats=None):
    """The fuzzy fuser (``rulebase`` over ``inputs``, else over the costs it rates) against
    the weighted sum of the same costs in the default's pixel mode, on the same fresh scores
    each repeat, its table (if any) built before the first."""
    named = inputs or following.rated_costs(fuzzy.load(rulebase))
    costs = [reg.create("cost", n) for n in named if n in reg.names("cost")]
    wsum = reg.create("fuser", "weighted-sum")
    fz = reg.create("fuser", "fuzzy", {"rulebase": rulebase, "radius": 5, "inputs": inputs})
    ratios, seconds = [], []
    for k in range(-1, repeats or b.repeats):
        p = b.fresh(k)
        scores = {c.name: c.score(p.left, p.right, p.disparities, support) for c in costs}
        context = FuseContext(p.left, p.right, support)
        t = time.perf_counter()
        wsum.fuse(scores)
        tw = time.perf_counter() - t
        t = time.perf_counter()
        fz.fuse(scores, context)
        tf = time.perf_counter() - t
        if k >= 0:
            ratios.append(tf / tw)
            seconds.append((tw, tf))
    tw, tf = (statistics.median(x) for x in zip(*seconds))
    r = statistics.median(ratios)
    met = r <= 1.5
    b.ok &= met
    b.figures[f"fuse {rulebase} / weighted sum"] = figure(r, "x weighted sum", (min(ratios), max(ratios)), 1.5)
    print(f"{'fuse: ' + rulebase + ' / weighted sum':44s} {tf:8.3f} s {r:7.2f} x wsum "
          f"[{min(ratios):.2f}-{max(ratios):.2f}]  <= 1.5 x  {'MET' if met else 'MISSED'} "
          f"(weighted sum of {', '.join(c.name for c in costs)} {tw * 1000:.0f} ms)")


def equaliser_rows(b, reg, pair) -> None:
    """The default's equalisers, as it sets them, on Motorcycle, each x SGBM on the repeat's
    clean pair: on a clean pair (each one's check alone), and on the pair under the
    degradations each one equalises (``defocus``: blur-2 and jpeg-15, the blur estimated
    and the sharper view blurred; ``denoise``: noise-8, the noise estimated and the noisier
    view smoothed) and one it leaves."""
    degraded = {"defocus": ("blur-2", "jpeg-15", "noise-8"), "denoise": ("noise-8", "blur-2")}
    for table in reg.get("matcher", "fusion").default_pipeline()["equaliser"]:
        name, params = table["plugin"], {k: v for k, v in table.items() if k != "plugin"}
        eq = reg.create("equaliser", name, params)
        r, s, _ = b.ratio(lambda p: eq.equalise(p.left, p.right))
        b.line(f"equaliser {name}, a clean pair", r, s)
        for cond in degraded.get(name, ()):
            deg = apply_named(pair, cond, reg)
            r, s, _ = b.ratio(lambda p, d=deg: eq.equalise(d.left, d.right))
            b.line(f"equaliser {name}, {cond}", r, s)


class Bench:
    def __init__(self, pair, repeats):
        self.base, self.repeats = pair, repeats
        self.sgbm = get_registry().create("matcher", "opencv-sgbm")
        self.ok = True
        self.figures = {}

    def fresh(self, k: int) -> StereoPair:
        right = np.clip(self.base.right + (k + 1) / 255.0, 0, 1).astype(np.float32)
        return StereoPair(self.base.left, right, self.base.disparities, gt=self.base.gt,
                          name=f"motorcycle+{k + 1}")

    def ratio(self, fn):
        """(median ratio to SGBM, median seconds, the last result) of fn(pair)."""
        fn(self.fresh(-1))
        ratios, seconds, out = [], [], None
        for k in range(self.repeats):
            pair = self.fresh(k)
            views = grey_u8(pair.left), grey_u8(pair.right)
            t = time.perf_counter()
            self.sgbm.stereo(pair).compute(*views)
            ts = time.perf_counter() - t
            t = time.perf_counter()
            out = fn(pair)
            tx = time.perf_counter() - t
            ratios.append(tx / ts)
            seconds.append(tx)
        self.spread = (min(ratios), max(ratios))
        return statistics.median(ratios), statistics.median(seconds), out

    def line(self, what, ratio, seconds, target=None, aim=None):
        """One figure, its MET / MISSED, and the range of the repeats' ratios: on a shared
        host they can differ by a factor of two, which a verdict near the target should be
        read against."""
        lo, hi = self.spread
        self.figures[what] = figure(ratio, "x SGBM", self.spread, target, seconds=round(seconds, 4))
        flag = f"[{lo:.2f}-{hi:.2f}]  "
        if target is not None:
            met = ratio <= target
            self.ok &= met
            flag += f"<= {target:g} x  {'MET' if met else 'MISSED'}"
            if aim is not None:
                flag += f" (aim {aim:g} x: {'met' if ratio <= aim else 'not yet'})"
        print(f"{what:44s} {seconds:8.3f} s {ratio:7.2f} x SGBM {flag}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    reg = get_registry()
    pair = reg.create("dataset", "motorcycle").load("motorcycle")
    b = Bench(pair, args.repeats)
    views = grey_u8(pair.left), grey_u8(pair.right)
    _, t_sgbm, _ = b.ratio(lambda p: b.sgbm.stereo(p).compute(*views))
    print(f"OpenCV StereoSGBM on Motorcycle: {t_sgbm * 1000:.0f} ms (median of {args.repeats},"
          f" compute on the 8-bit grey views); {n_threads()} threads\n")
    r, s, _ = b.ratio(lambda p: b.sgbm.match(p))
    b.line("opencv-sgbm matcher (with its conversions)", r, s)

    default = reg.get("matcher", "fusion").default_pipeline()
    r, s, res = b.ratio(lambda p: Pipeline(default, cache=StageCache(enabled=False)).run(p))
    b.line("default pipeline", r, s, 10, 5)
    stages = {k: v for k, v in res.timings.items() if k != "total"}
    total = sum(stages.values())
    print("  stages: " + ", ".join(f"{k} {100 * v / total:.0f}%" for k, v in stages.items()))
    r, s, _ = b.ratio(lambda p: Pipeline(PAPER, cache=StageCache(enabled=False)).run(p))
    b.line("paper-style pipeline (segments, fuzzy)", r, s, 5)
    realtime = reg.get("matcher", "fusion").preset("realtime")
    r, s, res = b.ratio(lambda p: Pipeline(realtime, cache=StageCache(enabled=False)).run(p))
    b.line("real-time preset (fusion:realtime)", r, s, 1.5, 1)
    print("  stages: " + ", ".join(f"{k} {1000 * v:.0f} ms" for k, v in res.timings.items()))
    equaliser_rows(b, reg, pair)

    print()
    seg800 = reg.create("segmenter", "slic", {"n_segments": 800}).segment(pair.left)
    seg1500 = reg.create("segmenter", "slic", {"n_segments": 1500}).segment(pair.left)
    supports = {"segments": Support("segments", segmentation=seg800),
                "pixels": Support("pixels", radius=1, bounded=True, segmentation=seg1500)}
    three = ["census", "zncc", "texture"]
    for rulebase, inputs in (("fusion-rated", ["census", "zncc"]), ("fusion-confidence", three),
                             ("fusion-texture", three), ("fusion-learned", None)):
        fuzzy_fuser(b, reg, supports["pixels"], rulebase, inputs)
    mean = reg.get("matcher", "fusion").preset("mean")
    r, s, _ = b.ratio(lambda p: Pipeline(mean, cache=StageCache(enabled=False)).run(p))
    b.line("default with the weighted sum (fusion:mean)", r, s, 10)
    for name, pipeline in FUZZY_DEFAULTS.items():
        r, s, _ = b.ratio(lambda p, pl=pipeline: Pipeline(pl, cache=StageCache(enabled=False)).run(p))
        b.line(f"default, fuser {name}", r, s, 10)

    print()
    for name in reg.names("cost"):
        cost = reg.create("cost", name)
        for mode, sup in supports.items():
            r, s, _ = b.ratio(lambda p: cost.score(p.left, p.right, p.disparities, sup))
            b.line(f"cost {name} ({mode})", r, s, COST_TARGET.get(name, 1.5))

    print()
    rgb = pair.left
    peers = {"slic": lambda im: sks.slic(im, n_segments=800, compactness=10.0, start_label=0),
             "felzenszwalb": lambda im: sks.felzenszwalb(im, scale=100.0, sigma=0.8, min_size=20),
             "grid": lambda im: sks.slic(im, n_segments=800, compactness=10.0, start_label=0)}
    for name in ("slic", "felzenszwalb", "grid"):
        seg = reg.create("segmenter", name, {"n_segments": 800})
        r, s, _ = b.ratio(lambda p: seg.segment(p.left))
        peer = peers[name]
        peer(rgb)
        tp = statistics.median(_timed(lambda: peer(rgb)) for _ in range(3))
        label = "skimage slic" if name != "felzenszwalb" else "skimage felzenszwalb (one scale)"
        print(f"{'segmenter ' + name:44s} {s:8.3f} s {r:7.2f} x SGBM   {s / tp:5.2f} x {label}")
        b.figures[f"segmenter {name} / {label}"] = figure(s / tp, f"x {label}")

    print()
    before = n_threads()
    got = {}
    for k in (1, before):
        set_threads(k)
        _, got[k], res = b.ratio(lambda p: Pipeline(default, cache=StageCache(enabled=False)).run(p))
        got[(k, "map")] = res.values
    set_threads(before)
    same = np.array_equal(got[(1, "map")], got[(before, "map")], equal_nan=True)
    print(f"default pipeline on 1 thread {got[1]:.3f} s, on {before} {got[before]:.3f} s: "
          f"{got[1] / got[before]:.2f} x faster; disparities {'equal' if same else 'DIFFER'}")
    b.ok &= same
    b.figures["two threads against one"] = figure(got[1] / got[before], "x faster",
                                                  threads=before, equal=bool(same))
    b.figures["SGBM"] = figure(t_sgbm, "s")
    print(f"\n{'all targets met' if b.ok else 'some target MISSED'}")
    write("bench_core", b.figures, args.repeats)
    return 0 if b.ok else 1


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    sys.exit(main())
