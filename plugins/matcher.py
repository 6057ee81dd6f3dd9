"""Built-in matchers: the fusion pipeline, and OpenCV's block matcher and SGBM as baselines."""
from __future__ import annotations

import copy
import time

import cv2
import numpy as np

from fusionstereo import DisparityMap, Matcher, Param, ParameterError, get_registry, grey, hookimpl
from fusionstereo.fuzzy.combine import Combiner
from fusionstereo.matching.budget import check_memory
from fusionstereo.plugin.params import did_you_mean
from fusionstereo.matching.pipeline import Pipeline, describe, equalisers, validate_pipeline

# The best pipeline shipped: census, zero-mean NCC and gradient-SAD on 3 x 3 windows (the
# census has its own 9 x 7 transform), fused by the learned rule base fusion-learned (each cost
# rated, the ratings averaged with weights that follow how the two views differ in noise, blur
# (and how streaked it is) and JPEG blocking; studies/learn-fusion.py learned them on the tuning scenes), semi-global
# matching on that, left-right check, unknown pixels filled by a colour-weighted median, a
# robust plane per SLIC segment for outliers, a median and a small colour-weighted median.
# Wider windows before SGM fatten edges. Mean bad1 over Motorcycle and the shared scenes under
# paper-six (benchmarks/robustness.py): 14.66 % with the plain mean of the three costs (the
# preset ``mean``), 14.51 % with census and zncc rated by fusion-rated (the former default,
# benchmarks/ablation/fuzzy-rated.toml), 14.10 % with this pipeline; 26.83 % against 29.16
# and 31.63 % on the 25 degraded tuning cells (docs/fuzzy-fusion.md), where a blurrier
# view's pair reaches the costs equalised (defocus: the sharper view blurred to match, also
# when the other is JPEG-blocked), and a noisier view's smoothed against its noise (denoise).
DEFAULT_FUSER = {"plugin": "fuzzy", "rulebase": "fusion-learned"}
DEFAULT_PIPELINE = {
    "support": {"mode": "pixels", "radius": 1, "bounded": True},
    "segmenter": {"plugin": "slic", "n_segments": 1500},
    "equaliser": [{"plugin": "defocus", "blocking": 0.5}, {"plugin": "denoise"}],
    "costs": {"census": {}, "zncc": {}, "gradient-sad": {}},
    "fuser": DEFAULT_FUSER,
    "selector": {"plugin": "sgm", "uniqueness": 25.0},
    "refiners": [{"plugin": "lr-check"}, {"plugin": "weighted-median", "stride": 2},
                 {"plugin": "plane-fit"}, {"plugin": "median"},
                 {"plugin": "weighted-median", "only_unknown": False, "radius": 3,
                  "sigma_space": 5.0}],
}


PAPER_SEGMENTS = {
    "support": {"mode": "segments"},
    "segmenter": {"plugin": "slic", "n_segments": 800},
    "costs": {"ncc": {}, "nmi": {"bins": 32}, "gsad": {"plugin": "gradient-sad"}},
    "fuser": {"plugin": "mix", "inputs": {"dc1": ["ncc"], "dc2": ["nmi", "gsad"]}, "weight": 0.5},
}
# the paper's costs and rule base, fusing before aggregation: radiometric-36 rates every
# (pixel, disparity) from DC1 = NCC and DC2 = alpha NMI + (1 - alpha) gradient-SAD, then the
# default's SGM and refiners (a window of radius 2: NMI needs more than 9 pixels)
PAPER_FUZZY_SGM = dict(
    DEFAULT_PIPELINE, support={"mode": "pixels", "radius": 2, "bounded": True},
    costs={"ncc": {}, "nmi": {"bins": 32}, "gsad": {"plugin": "gradient-sad"}},
    fuser={"plugin": "fuzzy", "rulebase": "radiometric-36", "inputs": ["dc1", "dc2"],
           "mix": {"dc1": ["ncc"], "dc2": ["nmi", "gsad"]}, "weight": 0.5})
# the default's stages on census and zncc with the fuzzy fuser fusion-texture: it trusts
# census over ZNCC where the left view is flat, with its texture terms and window as
# studies/fusion-texture-tuning.toml chose them on the 30 tuning cells (benchmarks/ablation/fuzzy-fuser-tuned.toml)
FUZZY_TEXTURE = dict(
    DEFAULT_PIPELINE, costs={"census": {}, "zncc": {}},
    fuser={"plugin": "fuzzy", "rulebase": "fusion-texture", "inputs": ["census", "zncc", "texture"],
           "radius": 5, "mf": {"texture": {"Flat": {"b": 0.35}, "Textured": {"a": 0.0}}}})

# the fastest configuration that stays accurate: census on one-pixel support written as
# 8-bit costs, semi-global matching in one downward sweep (5 paths, 16-bit sums, the right
# view read from the same sums), left-right check, a 5 x 5 median of the kept pixels, the
# unknown ones filled from the row's background, a 3 x 3 median; no segmentation, no float
# volume. Chosen on the 30 tuning cells (benchmarks/robustness.py): mean bad1 23.1 % with
# p1 0.03, p2 0.2 and the fill then one median, 22.5 % with p1 0.05, p2 0.3, 21.2 % with
# the medians either side of the fill; a 3 x 3 census window sum (19.8 %) leaves the 8-bit
# path. docs/realtime.md has its speed and accuracy
REALTIME = {
    "support": {"mode": "pixels", "radius": 0, "bounded": False},
    "segmenter": None,
    "costs": {"census": {}},
    "fuser": None,
    "selector": {"plugin": "sgm-sweep", "p1": 0.05, "p2": 0.3},
    "refiners": [{"plugin": "lr-check"}, {"plugin": "median", "size": 5}, {"plugin": "hole-fill"},
                 {"plugin": "median", "size": 3}],
}

PRESETS = {
    "best": DEFAULT_PIPELINE,
    "mean": dict(DEFAULT_PIPELINE, fuser={"plugin": "weighted-sum"}),
    "fuzzy-texture": FUZZY_TEXTURE,
    "paper-fuzzy-sgm": PAPER_FUZZY_SGM,
    "paper-mix": dict(PAPER_SEGMENTS, selector={"plugin": "argmax", "input": "dc2"}),
    "paper-fuzzy": dict(PAPER_SEGMENTS, selector={"plugin": "fuzzy", "rulebase": "radiometric-36",
                                                  "inputs": ["dc1", "dc2"]}),
    "realtime": REALTIME,
}


class Fusion(Matcher):
    """The fusion pipeline as a matcher; its parameters are the pipeline's tables.

    The default's fuser follows the costs: where they are replaced or added to (``--set
    'costs={sad={}}'``), each cost its rule base does not rate by name is rated by its
    ``COST`` rules, with a note on stderr.

    Presets (``Fusion.preset(name)``): ``best`` (the default), ``mean`` (the default with
    the weighted sum of its three costs instead of their learned fusion), ``paper-mix`` (the paper's
    plugin set with winner-takes-all on alpha NMI + (1 - alpha) gradient-SAD),
    ``paper-fuzzy`` (the paper's set with the 36-rule selector), ``paper-fuzzy-sgm`` (the
    paper's costs and rule base as a fuzzy fuser before SGM and the default's refiners),
    ``fuzzy-texture`` (the default's stages on census and zncc with the tuned
    fusion-texture rule base as their fuser),
    ``realtime`` (the fastest that stays accurate: census as 8-bit costs, one-sweep SGM,
    left-right check, a row fill and a small median; docs/realtime.md),
    ``single-COST`` (one cost,
    one disparity per SLIC segment, winner takes all).
    """

    name = "fusion"
    summary = "the pipeline: segment, score, fuse, select, refine (default: the best shipped)"
    parameters = {
        key: Param(list if key == "refiners" else dict, copy.deepcopy(DEFAULT_PIPELINE.get(key)),
                   f"pipeline {key} (docs/study-files.md)", nullable=True)
        for key in ("support", "segmenter", "costs", "fuser", "selector", "refiners")
    }
    # a table, or a list of tables run in order; the tables are checked with the pipeline
    parameters["equaliser"] = Param((dict, list), copy.deepcopy(DEFAULT_PIPELINE["equaliser"]),
                                    "pipeline equaliser: a table or a list of tables, in order "
                                    "(docs/study-files.md)", nullable=True)
    parameters["confidence"] = Param(dict, None, "how the per-pixel confidence is combined: "
                                     "{rulebase = NAME, mf = ..., enabled = true} "
                                     "(docs/confidence.md); none: confidence-3", nullable=True)

    @classmethod
    def validate_params(cls, params, where, registry):
        # the stages, resolved without being built: a study checks its method this way
        validate_pipeline(_config(params), registry or get_registry(), where)
        Combiner(params.get("confidence"), f"{where}.confidence", registry)

    @staticmethod
    def plugins_used(params, registry) -> set:
        """(kind, name) of every stage of the pipeline these parameters make."""
        config = _config(params)
        spec = validate_pipeline(config, registry or get_registry(), "pipeline")
        used = {("cost", name) for name, _ in spec["costs"].values()}
        used |= {("refiner", name) for name, _ in spec["refiners"]}
        for kind in ("segmenter", "fuser", "selector"):
            if spec[kind] is not None:
                used.add((kind, spec[kind][0]))
        used |= {("equaliser", name) for name, _ in equalisers(spec)}
        return used

    @staticmethod
    def describe(params, registry=None) -> dict:
        """The pipeline these parameters run: every stage's plugin and parameters, defaults
        filled in."""
        return describe(validate_pipeline(_config(params), registry or get_registry()))

    @staticmethod
    def shared_work(params) -> dict:
        """What decides the segmentation and the scores: runs that agree on it share them."""
        return {k: params.get(k) for k in ("support", "segmenter", "equaliser", "costs")}

    @staticmethod
    def default_pipeline() -> dict:
        return copy.deepcopy(DEFAULT_PIPELINE)

    @staticmethod
    def preset_names() -> list[str]:
        return list(PRESETS)

    @staticmethod
    def preset(name: str) -> dict:
        if name.startswith("single-"):
            return {"support": {"mode": "segments"},
                    "segmenter": {"plugin": "slic", "n_segments": 800},
                    "costs": {name[len("single-"):]: {}}, "selector": {"plugin": "argmax"}}
        if name not in PRESETS:
            raise ParameterError(f"fusion preset {name!r}{did_you_mean(name, list(PRESETS))}: "
                                 f"expected one of {', '.join(PRESETS)}, or single-COST for "
                                 "one cost alone (single-census)")
        return copy.deepcopy(PRESETS[name])

    @staticmethod
    def confidence_combiner(table, registry=None):
        """What a pipeline combines its confidence measures with: the rule base of its
        ``confidence`` table (docs/confidence.md), or None where that table disables it."""
        combiner = Combiner(table, registry=registry)
        return combiner if combiner.enabled else None

    def pipeline(self, **kwargs) -> Pipeline:
        return Pipeline(_config(self.params), **kwargs)

    def match(self, pair, **kwargs):
        t = time.perf_counter()
        pipeline = self.pipeline(**kwargs)
        if pipeline.support.get("mode") == "pixels":
            check_memory(pair)              # refused before any work when it cannot fit
        out = pipeline.run(pair)
        out.timings["total"] = time.perf_counter() - t
        out.extras["pipeline"] = pipeline.describe()
        return out


def _config(params) -> dict:
    """The pipeline table of the matcher's parameters (the stages left unset dropped)."""
    return {k: v for k, v in params.items() if v is not None}


def _opencv_range(pair):
    dmin, dmax = pair.disparities
    num = int(np.ceil((dmax - dmin + 1) / 16.0) * 16)
    return dmin, num


def grey_u8(img):
    """The 8-bit grey view OpenCV's matchers take, from a float image in [0, 1]."""
    return np.clip(np.rint(grey(img) * 255), 0, 255).astype(np.uint8)


def _finish(raw, dmin, t):
    disp = raw.astype(np.float32) / 16.0
    disp[raw < dmin * 16] = np.nan
    return DisparityMap(disp, {"total": time.perf_counter() - t})


class OpenCVSGBM(Matcher):
    """OpenCV StereoSGBM on grey images; invalid results unknown. Defaults as BASELINES."""

    name = "opencv-sgbm"
    summary = "OpenCV semi-global block matching (baseline)"
    parameters = {
        "block_size": Param(int, 5, "matching block side (odd)", min=1, max=31),
        "p1": Param(int, 200, "smoothness penalty for +-1 disparity changes", min=0),
        "p2": Param(int, 800, "smoothness penalty for larger changes (> p1)", min=0),
        "uniqueness": Param(int, 10, "uniqueness ratio, percent", min=0, max=100),
        "speckle_window": Param(int, 100, "speckle filter window (0: off)", min=0),
        "speckle_range": Param(int, 2, "speckle filter range", min=0),
        "disp12_max_diff": Param(int, 1, "left-right check tolerance (-1: off)", min=-1),
        "mode": Param(str, "sgbm", "'sgbm' (5 paths), 'hh' (8 paths) or '3way'",
                      choices=("sgbm", "hh", "3way")),
    }

    def stereo(self, pair):
        """The ``cv2.StereoSGBM`` these parameters make for the pair's disparities: what a
        user of OpenCV calls ``compute(left_u8, right_u8)`` on (benchmarks time that call)."""
        dmin, num = _opencv_range(pair)
        modes = {"sgbm": cv2.STEREO_SGBM_MODE_SGBM, "hh": cv2.STEREO_SGBM_MODE_HH,
                 "3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY}
        return cv2.StereoSGBM_create(
            dmin, num, self.block_size, P1=self.p1, P2=self.p2,
            uniquenessRatio=self.uniqueness, speckleWindowSize=self.speckle_window,
            speckleRange=self.speckle_range, disp12MaxDiff=self.disp12_max_diff,
            mode=modes[self.mode])

    def match(self, pair, **_):
        t = time.perf_counter()
        raw = self.stereo(pair).compute(grey_u8(pair.left), grey_u8(pair.right))
        return _finish(raw, pair.disparities[0], t)


class OpenCVBM(Matcher):
    """OpenCV StereoBM (block matching with prefilter and texture threshold) on grey images."""

    name = "opencv-bm"
    summary = "OpenCV block matching (baseline)"
    parameters = {
        "block_size": Param(int, 15, "matching block side (odd, 5..255)", min=5, max=255),
        "texture_threshold": Param(int, 10, "minimum texture to accept a match", min=0),
        "uniqueness": Param(int, 15, "uniqueness ratio, percent", min=0, max=100),
        "speckle_window": Param(int, 100, "speckle filter window (0: off)", min=0),
        "speckle_range": Param(int, 2, "speckle filter range", min=0),
    }

    def match(self, pair, **_):
        t = time.perf_counter()
        dmin, num = _opencv_range(pair)
        bm = cv2.StereoBM_create(num, self.block_size | 1)
        bm.setMinDisparity(dmin)
        bm.setTextureThreshold(self.texture_threshold)
        bm.setUniquenessRatio(self.uniqueness)
        bm.setSpeckleWindowSize(self.speckle_window)
        bm.setSpeckleRange(self.speckle_range)
        return _finish(bm.compute(grey_u8(pair.left), grey_u8(pair.right)), dmin, t)


@hookimpl
def register_matchers(register):
    for cls in (Fusion, OpenCVSGBM, OpenCVBM):
        register(cls)
