"""Compile (and cache) the numba kernels of the installed plugins once, on tiny inputs.

    python -m fusionstereo.testing.warm

A test session calls it before its workers start, so that they load the kernels from numba's
cache instead of each compiling them again. Every installed cost runs in segment mode and in
pixel mode (bounded and box windows), then every preset of each matcher that has presets and
its default, on a small synthetic pair.
"""
from __future__ import annotations

import time

from ..matching.cache import StageCache
from ..matching.types import Support
from ..plugin.errors import FusionStereoError
from ..plugin.registry import get_registry


def warm_up(registry=None, verbose: bool = False) -> float:
    """Run the kernels once; returns the seconds it took."""
    t0 = time.perf_counter()
    reg = registry or get_registry()
    pair = reg.create("dataset", "synthetic", {"width": 48, "height": 36, "max_disparity": 5,
                                               "seeds": [0]}).load("seed-0")
    seg = reg.create("segmenter", "slic", {"n_segments": 12}).segment(pair.left)
    supports = [Support("segments", segmentation=seg),
                Support("pixels", radius=1, bounded=True, segmentation=seg),
                Support("pixels", radius=1, bounded=False)]
    for name in reg.names("cost"):
        try:
            cost = reg.create("cost", name)
        except FusionStereoError:      # a cost with required parameters
            continue
        for sup in supports:
            for disparities in ((0, 5), (-2, 2)):
                cost.score(pair.left, pair.right, disparities, sup)
        if verbose:
            print(f"cost {name}: {time.perf_counter() - t0:.1f} s")
    for name in reg.names("matcher"):
        cls = reg.get("matcher", name)
        configs = [cls.preset(p) for p in getattr(cls, "preset_names", lambda: [])()]
        for config in configs:
            if "segmenter" in config and config["segmenter"]:
                config["segmenter"] = dict(config["segmenter"], n_segments=12)
            matcher = reg.create("matcher", name, {k: config.get(k) for k in cls.parameters})
            matcher.match(pair, registry=reg, cache=StageCache(enabled=False))
        if verbose:
            print(f"matcher {name}: {time.perf_counter() - t0:.1f} s")
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"kernels compiled and cached in {warm_up(verbose=True):.1f} s")
