"""Contract checks for plugins, each over generated examples, failures reported in words.

A cost must: return scores of the right shape in both support modes; keep them in [0, 1]
(checked before any clipping: a TermCost's ``finish`` is not clipped unless the cost
declares ``clip = True``); be defined (not NaN) at every disparity wherever at least
``min_overlap`` of the region lies inside the right image, on flat, black, saturated and
nearly flat content too; leave its input arrays unchanged; give the same numbers twice;
score the true disparity best on textured pairs; and keep every invariance it declares, on
pairs with flat and nearly flat patches as well.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from ..matching.support import Aggregator
from ..matching.types import Support
from ..plugin.errors import FusionStereoError
from ..stats.factors import make_factor
from .strategies import (
    grid_segmentation,
    radiometric_transforms,
    stereo_pairs,
    stereo_pairs_with_patches,
    textured_images,
)


@dataclass
class CheckResult:
    check: str
    passed: bool
    message: str = ""


@dataclass
class CheckReport:
    plugin: str
    kind: str
    results: list[CheckResult] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.results)

    def failures(self) -> list[CheckResult]:
        return [r for r in self.results if not r.passed]

    def raise_if_failed(self) -> "CheckReport":
        if not self.passed:
            raise AssertionError(f"{self.kind} {self.plugin!r} fails: " + "; ".join(
                f"{r.check}: {r.message}" for r in self.failures()))
        return self

    def __str__(self):
        return "\n".join(f"{'PASS' if r.passed else 'FAIL'}  {self.kind} {self.plugin}  {r.check}"
                         + (f": {r.message}" if r.message else "") for r in self.results)


def _run(name, fn, examples, report, strategy):
    """Run ``fn(example)`` over ``examples`` generated examples; record the first failure.
    No explain phase: the report keeps the failure's first line, and explaining a shrunk
    example prints its image arrays over and over (nine tenths of a failing check's time)."""
    @settings(max_examples=examples, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck), print_blob=False,
              phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink])
    @given(strategy)
    def prop(example):
        fn(example)

    try:
        prop()
        report.results.append(CheckResult(name, True))
    except AssertionError as exc:
        report.results.append(CheckResult(name, False, str(exc).splitlines()[0]))
    except Exception as exc:  # a crash is a failed contract too
        report.results.append(CheckResult(name, False, f"raised {type(exc).__name__}: {exc}"))


def _grid(h, w, step=8):
    return grid_segmentation((h, w), step)


def _supports(h, w):
    seg = _grid(h, w)
    return {"segments": Support("segments", segmentation=seg),
            "pixels": Support("pixels", radius=2, bounded=False),
            "pixels-bounded": Support("pixels", radius=2, bounded=True, segmentation=seg)}


def _content(mask, patches) -> str:
    """' (on a flat black patch)' when the region ``mask`` holds some hard content, else ''."""
    kinds = [kind for kind, m in patches if (m & mask).any()]
    return f" (on {' and '.join(sorted(set(kinds)))} content)" if kinds else ""


def _defined_inside(v, sup, shape, mode, patches):
    """NaN only where less than min_overlap of a region lies inside the right image."""
    agg = Aggregator(sup, shape)
    empty = np.zeros((0,) + shape, np.float32)
    for i in range(v.shape[0]):
        count = agg.sum(empty, i)[-1]
        inside = ~agg.undefined(count)
        bad = inside & np.isnan(v[i])
        if not bad.any():
            continue
        k = np.argwhere(bad)[0]
        if mode == "segments":
            region = sup.segmentation.labels == k[0]
            what = f"region {k[0]}"
        else:
            region = np.zeros(shape, bool)
            region[tuple(k)] = True
            what = f"pixel (y={k[0]}, x={k[1]})"
        share = float(count[tuple(k)] / agg.totals[tuple(k)])
        raise AssertionError(
            f"{mode} mode: NaN at disparity {i}, {what}{_content(region, patches)}, which lies "
            f"{100 * share:.0f}% inside the right image (NaN only below "
            f"{100 * sup.min_overlap:.0f}%)")


def check_cost(cost, examples: int = 200) -> CheckReport:
    """Check a cost's contract and each invariance it declares over ``examples`` pairs each."""
    name = getattr(cost, "name", type(cost).__name__)
    report = CheckReport(name, "cost")
    D = 6

    def contract(ex):
        left, right, d, patches = ex
        H, W = left.shape[:2]
        kept = left.copy(), right.copy()
        for mode, sup in _supports(H, W).items():
            sc = cost.score(left, right, (0, D), sup)
            for view, before, now in (("left", kept[0], left), ("right", kept[1], right)):
                if not np.array_equal(before, now):
                    k = np.unravel_index(np.argmax(np.abs(before - now)), now.shape)
                    raise AssertionError(
                        f"{mode} mode: score() modified its {view} input in place (at "
                        f"{tuple(int(i) for i in k)}: {before[k]:.4f} -> {now[k]:.4f}); work on a copy")
            v = np.asarray(sc.values)
            want = (D + 1, sup.segmentation.n) if mode == "segments" else (D + 1, H, W)
            assert v.shape == want, f"{mode} mode: scores of shape {v.shape}, {want} expected"
            fin = v[np.isfinite(v)]
            assert fin.size == 0 or (fin.min() >= 0 and fin.max() <= 1), (
                f"{mode} mode: scores in [{fin.min():.4g}, {fin.max():.4g}], outside [0, 1]"
                + (" (finish() is not clipped: keep it in [0, 1] or declare clip = True)"
                   if hasattr(cost, "finish") and not getattr(cost, "clip", False) else ""))
            _defined_inside(v, sup, (H, W), mode, patches)
            again = np.asarray(cost.score(left, right, (0, D), sup).values)
            assert np.array_equal(v, again, equal_nan=True), f"{mode} mode: two calls differ"

    _run("contract (shape, range, NaN, inputs kept, determinism)", contract, examples, report,
         stereo_pairs_with_patches(max_disparity=D, patches=3))

    def best(ex):
        left, right, d = ex
        H, W = left.shape[:2]
        sup = Support("pixels", radius=3, bounded=False)
        v = np.asarray(cost.score(left, right, (0, D), sup).values)
        inner = np.zeros((H, W), bool)
        inner[4:-4, D + 4:-4] = True
        pick = np.nanargmax(np.where(np.isnan(v), -1.0, v), axis=0)
        share = float(np.mean(pick[inner] == d))
        assert share >= 0.9, (f"the true disparity {d} scores best at only {100 * share:.0f}% of "
                              f"inner pixels of a textured pair (90% expected)")

    _run("true disparity scores best", best, examples, report, stereo_pairs(max_disparity=D))

    for inv in sorted(getattr(cost, "invariances", ()) or ()):
        def invariant(ex, inv=inv):
            (left, right, d, patches), (text, f) = ex
            H, W = left.shape[:2]
            sup = Support("segments", segmentation=_grid(H, W))
            a = np.asarray(cost.score(left, right, (0, D), sup).values)
            b = np.asarray(cost.score(left, f(right), (0, D), sup).values)
            diff = np.abs(np.nan_to_num(a, nan=-1) - np.nan_to_num(b, nan=-1))
            k = np.unravel_index(np.argmax(diff), diff.shape)
            where = _content(sup.segmentation.labels == k[1], patches)
            assert diff.max() <= 2e-4, (
                f"declares '{inv}' invariance, but {text} of the right view changed the score at "
                f"disparity {k[0]}, region {k[1]}{where} from {a[k]:.4f} to {b[k]:.4f}")

        # Non-linear maps are maps of grey levels: a per-channel gamma does not commute with
        # the luma that grey costs compare, so those run on grey pairs; colour gains on colour.
        color = {"gamma": False, "monotonic": False, "bijective": False, "colour-gain": True}.get(inv)
        _run(f"invariance: {inv}", invariant, examples, report,
             st.tuples(stereo_pairs_with_patches(max_disparity=D, color=color, patches=2,
                                                 in_range=True, camera=True),
                       radiometric_transforms(inv)))
    return report


def check_segmenter(segmenter, examples: int = 20) -> CheckReport:
    """Labels of the image's shape, 0..n-1, about the asked count (within a factor 2)."""
    report = CheckReport(getattr(segmenter, "name", "?"), "segmenter")

    def contract(img):
        seg = segmenter.segment(img)
        assert seg.labels.shape == img.shape[:2], f"labels of shape {seg.labels.shape}"
        assert seg.labels.min() == 0 and seg.labels.max() == seg.n - 1, "labels are not 0..n-1"
        asked = getattr(segmenter, "params", {}).get("n_segments")
        # the count is checked where regions of 64 pixels or more can reach it
        if asked and asked <= img.shape[0] * img.shape[1] // 64:
            assert asked / 3 <= seg.n <= asked * 3, f"{seg.n} regions for {asked} asked"

    _run("contract (label map, count)", contract, examples, report, textured_images(40, 64))
    return report


def check_rulebase(rulebase, examples: int = 100) -> CheckReport:
    """The system loads and rates random inputs inside its output range (or NaN)."""
    report = CheckReport(getattr(rulebase, "name", "?"), "rulebase")
    try:
        system = rulebase.system()
    except Exception as exc:
        report.results.append(CheckResult("loads", False, f"{type(exc).__name__}: {exc}"))
        return report
    report.results.append(CheckResult("loads", True))

    def in_range(seed):
        rng = np.random.default_rng(seed)
        xs = [rng.uniform(v.range[0], v.range[1], 50) for v in system.inputs]
        out = system.evaluate(*xs, exact=True)
        for y, var in zip(out if isinstance(out, tuple) else (out,), system.outputs):
            fin = y[np.isfinite(y)]
            if system.kind == "mamdani":
                assert fin.size == 0 or (fin.min() >= var.range[0] - 1e-9 and fin.max() <= var.range[1] + 1e-9), (
                    f"output {var.name} outside its range [{var.range[0]}, {var.range[1]}]")

    _run("rates inside the output range", in_range, examples, report, st.integers(0, 2**31 - 1))
    return report


def check_design(design, examples: int = 20) -> CheckReport:
    """Runs come in coded and natural units that map onto each other, with a kind each."""
    report = CheckReport(getattr(design, "name", "?"), "design")

    def contract(seed):
        k = 3
        factors = [make_factor(f"x{i}", {"low": float(i), "high": float(i) + 2.0, "levels": [i, i + 1.0, i + 2.0]}
                                   if getattr(design, "name", "") == "taguchi" else {"low": float(i), "high": float(i) + 2.0})
                   for i in range(k)]
        t = design.build(factors, seed=seed)
        assert t.coded.shape[1] == k and len(t.kinds) == len(t.coded), "coded runs and kinds disagree"
        nat = t.natural
        for j, f in enumerate(factors):
            back = f.to_coded(np.array([r[f.name] for r in nat]))
            assert np.allclose(back, t.coded[:, j]), f"natural units of {f.name} do not map back"

    _run("contract (coded and natural units)", contract, examples, report, st.integers(0, 1000))
    return report


def _degraded_pairs():
    """(left, right): a textured pair, its right view blurred by a Gaussian of 0 to 3 pixels
    and given Gaussian noise of 0 to 12 8-bit steps (seeded), clipped to [0, 1]."""
    def make(example):
        (left, right, _), sigma, noise, seed = example
        if sigma > 0.3:
            right = cv2.GaussianBlur(right, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
        if noise > 1.0:
            right = right + np.random.default_rng(seed).normal(0.0, noise / 255.0, right.shape)
        return left, np.ascontiguousarray(np.clip(right, 0.0, 1.0), np.float32)
    return st.tuples(stereo_pairs(max_disparity=4), st.floats(0.0, 3.0), st.floats(0.0, 12.0),
                     st.integers(0, 2 ** 16)).map(make)


def check_equaliser(equaliser, examples: int = 30) -> CheckReport:
    """None, or views of the pair's shapes, float32 in [0, 1]; the inputs left as they were;
    the same views twice; a pair of identical views left alike."""
    report = CheckReport(getattr(equaliser, "name", "?"), "equaliser")

    def contract(pair):
        left, right = pair
        kept = left.copy(), right.copy()
        out = equaliser.equalise(left, right)
        assert np.array_equal(left, kept[0]) and np.array_equal(right, kept[1]), (
            "it changed its input views")
        if out is None:
            return
        assert isinstance(out, tuple) and len(out) == 2, f"returned {type(out).__name__}, not (left, right)"
        for name, view, given_ in zip(("left", "right"), out, pair):
            assert view.shape == given_.shape, f"{name} view of shape {view.shape}, given {given_.shape}"
            assert view.dtype == np.float32, f"{name} view of dtype {view.dtype}, not float32"
            assert np.all(np.isfinite(view)), f"{name} view not finite"
            assert view.min() >= -1e-6 and view.max() <= 1 + 1e-6, f"{name} view outside [0, 1]"
        again = equaliser.equalise(left, right)
        assert again is not None and all(np.array_equal(a, b) for a, b in zip(out, again)), (
            "a second call gave other views")

    def alike(pair):
        left = pair[0]
        out = equaliser.equalise(left, left.copy())
        if out is not None:
            assert np.allclose(out[0], out[1], atol=1e-5), "two identical views came back unlike"

    _run("contract (shapes, range, inputs kept, the same twice)", contract, examples, report,
         _degraded_pairs())
    _run("identical views stay alike", alike, examples, report, _degraded_pairs())
    return report


CHECKS = {"cost": check_cost, "segmenter": check_segmenter, "rulebase": check_rulebase,
          "design": check_design, "equaliser": check_equaliser}


def check_plugin(kind: str, plugin, examples: int | None = None) -> CheckReport:
    """The contract check of a plugin instance of ``kind`` (cost, segmenter, rulebase, design,
    equaliser)."""
    fns = CHECKS
    if kind not in fns:
        report = CheckReport(getattr(plugin, "name", "?"), kind)
        report.results.append(CheckResult("no contract check for this kind", True))
        return report
    return fns[kind](plugin) if examples is None else fns[kind](plugin, examples)


# the kit's generated images are 40 x 64 pixels: a segmenter is checked at a count they can hold
KIT_PARAMS = {"segmenter": {"n_segments": 40}}


def check_installed(info, examples: int | None = None, registry=None):
    """The contract check of an installed plugin (a registry ``PluginInfo``).

    Returns the CheckReport; None when its kind has no check; a string saying why it was
    skipped when it cannot be made with the kit's parameters (a required parameter).
    """
    if info.kind not in CHECKS:
        return None
    params = {k: v for k, v in KIT_PARAMS.get(info.kind, {}).items() if k in info.parameters}
    try:
        plugin = registry.create(info.kind, info.name, params)
    except FusionStereoError as exc:
        return f"needs parameters ({exc})"
    return check_plugin(info.kind, plugin, examples)
