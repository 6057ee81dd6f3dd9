"""fusionstereo: fuzzy fusion of stereo matching costs, and designed experiments on them.

What plugin authors and users import lives here::

    from fusionstereo import TermCost, Param, grey, hookimpl      # a cost plugin
    from fusionstereo import match, load_pair, make_matcher       # matching from Python
    from fusionstereo import load_study, run_study, open_results  # studies from Python

Names are loaded on first use, so importing the package (and starting the command line)
does not import numba, OpenCV or the scientific stack.
"""
from __future__ import annotations

import importlib

import pluggy

__version__ = "0.1.0"

hookimpl = pluggy.HookimplMarker("fusionstereo")

# public name -> module that defines it
_PUBLIC = {
    # the plugin kernel
    "Plugin": "plugin.base", "Param": "plugin.params", "Check": "plugin.params",
    "odd": "plugin.params", "get_registry": "plugin.registry",
    "FusionStereoError": "plugin.errors", "ParameterError": "plugin.errors",
    "InputError": "plugin.errors", "PluginNotFound": "plugin.errors",
    # the contracts of the plugin kinds
    "Cost": "kinds.cost", "TermCost": "kinds.cost", "INVARIANCES": "kinds.cost",
    "Segmenter": "kinds.segmenter", "N_SEGMENTS": "kinds.segmenter",
    "Equaliser": "kinds.equaliser", "Fuser": "kinds.fuser", "FuseContext": "matching.types", "Selector": "kinds.selector",
    "Refiner": "kinds.refiner", "RefineContext": "matching.types",
    "Matcher": "kinds.matcher", "Dataset": "kinds.dataset",
    "Condition": "kinds.condition", "ConditionContext": "matching.types",
    "decode": "kinds.condition", "encode": "kinds.condition", "quantise": "kinds.condition",
    "RuleBase": "kinds.rulebase", "RuleBaseFile": "kinds.rulebase",
    "Design": "kinds.design", "Search": "kinds.design", "Proposal": "kinds.design",
    "Analysis": "kinds.analysis", "AnalysisResult": "kinds.analysis",
    "AnalysisContext": "kinds.analysis", "Optimum": "kinds.analysis",
    "SummaryTable": "kinds.analysis",
    "Executor": "kinds.executor",
    # data passed between stages, and helpers costs share
    "StereoPair": "matching.types", "Scores": "matching.types", "Support": "matching.types",
    "Segmentation": "matching.types", "DisparityMap": "matching.types",
    "grey": "matching.support", "empty_volume": "matching.buffers", "Aggregator": "matching.support",
    "njit": "matching.jit", "prange": "matching.jit",     # numba's, imported at the first call
    # matching from Python
    "match": "matching.api", "load_pair": "matching.api", "make_matcher": "matching.api",
    "evaluate_pair": "matching.metrics",
    # studies from Python
    "load_study": "study.api", "run_study": "study.api", "open_results": "study.api",
    "StudyResults": "study.api", "StudyError": "study.schema",
    # depth, point clouds and sequences
    "Calibration": "matching.calibration", "read_calibration": "matching.calibration",
    "disparity_to_depth": "matching.depth", "point_cloud": "matching.pointcloud",
    "write_ply": "matching.pointcloud", "match_sequence": "matching.sequence",
}

__all__ = ["hookimpl", "__version__", *_PUBLIC]


def __getattr__(name):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'fusionstereo' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
