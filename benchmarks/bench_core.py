"""Core speed and memory on Motorcycle (741 x 500, disparities 0..63, 800 SLIC segments).

    python benchmarks/bench_core.py            # prints a table; exit 1 if a target is missed

Every figure is measured in this run, after one warm-up call (numba compiles, caches load),
as the best of 3 repeats; ratios compare with OpenCV StereoSGBM timed here too.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from fusionstereo.matching.cache import StageCache
from fusionstereo.matching.pipeline import Pipeline
from fusionstereo.matching.types import Support
from fusionstereo.plugin.registry import get_registry

TARGETS = {"ncc": 0.15, "gradient-sad": 0.15, "sad": 0.15, "census": 0.15, "nmi": 0.5}
PAPER = {
    "segmenter": {"plugin": "slic", "n_segments": 800},
    "costs": {"ncc": {}, "nmi": {"bins": 32}, "gsad": {"plugin": "gradient-sad"}},
    "fuser": {"plugin": "mix", "inputs": {"dc1": ["ncc"], "dc2": ["nmi", "gsad"]}, "weight": 0.5},
    "selector": {"plugin": "argmax", "input": "dc2"},
}


def best_of(fn, repeats=3):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def peak_rss_of_match() -> float:
    """Peak resident memory (MB) of a fresh process running the paper-style match."""
    code = (
        "import resource, json, sys\n"
        "sys.path.insert(0, %r)\n"
        "from bench_core import PAPER\n"
        "from fusionstereo import get_registry\n"
        "from fusionstereo.matching.pipeline import Pipeline\n"
        "from fusionstereo.matching.cache import StageCache\n"
        "pair = get_registry().create('dataset', 'motorcycle').load('motorcycle')\n"
        "import gc; gc.collect()\n"
        "base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "Pipeline(PAPER, cache=StageCache(enabled=False)).run(pair)\n"
        "peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "print(json.dumps({'peak': peak / 1024, 'base': base / 1024}))\n"
    ) % str(__import__("pathlib").Path(__file__).parent)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    reg = get_registry()
    pair = reg.create("dataset", "motorcycle").load("motorcycle")
    seg = reg.create("segmenter", "slic", {"n_segments": 800}).segment(pair.left)
    sup = Support("segments", segmentation=seg)
    rows, ok = [], True
    sgbm = reg.create("matcher", "opencv-sgbm")
    t_sgbm = best_of(lambda: sgbm.match(pair))
    rows.append(("opencv-sgbm match", t_sgbm, None))
    for name, target in TARGETS.items():
        cost = reg.create("cost", name)
        t = best_of(lambda: cost.score(pair.left, pair.right, (0, 63), sup))
        rows.append((f"cost {name} (segments)", t, target))
    t_pipe = best_of(lambda: Pipeline(PAPER, cache=StageCache(enabled=False)).run(pair))
    rows.append(("paper-style pipeline", t_pipe, 1.0))

    print(f"{'what':34s} {'seconds':>8s} {'target':>7s} {'t/target':>9s} {'t/sgbm':>7s}")
    for what, t, target in rows:
        ratio = f"{t / target:9.2f}" if target else " " * 9
        flag = ""
        if target and t > target:
            ok, flag = False, "  MISSED"
        tgt = f"{target:7.2f}" if target else " " * 7
        print(f"{what:34s} {t:8.3f} {tgt} {ratio} {t / t_sgbm:7.1f}{flag}")

    # linear growth in pixels x disparities: three sizes of the same scene
    ncc = reg.create("cost", "ncc")
    sizes, times = [], []
    for scale in (0.5, 0.71, 1.0):
        import cv2
        h, w = int(500 * scale), int(741 * scale)
        L = cv2.resize(pair.left, (w, h), interpolation=cv2.INTER_AREA)
        R = cv2.resize(pair.right, (w, h), interpolation=cv2.INTER_AREA)
        nd = int(64 * scale)
        s = reg.create("segmenter", "slic", {"n_segments": 800}).segment(L)
        sp = Support("segments", segmentation=s)
        t = best_of(lambda: ncc.score(L, R, (0, nd - 1), sp))
        sizes.append(h * w * nd)
        times.append(t)
    exponent = float(np.polyfit(np.log(sizes), np.log(times), 1)[0])
    flag = "" if abs(exponent - 1.0) <= 0.15 else "  MISSED"
    ok &= not flag
    print(f"ncc time ~ (pixels x disparities)^{exponent:.2f}  (target 1.00 +- 0.15){flag}")
    mem = peak_rss_of_match()
    flag = "" if mem["peak"] <= 1024 else "  MISSED"
    ok &= not flag
    print(f"peak memory of the paper-style match: {mem['peak']:.0f} MB "
          f"(process before the match {mem['base']:.0f} MB; target <= 1024 MB){flag}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
