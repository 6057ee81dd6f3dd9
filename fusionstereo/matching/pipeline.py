"""One match: condition -> segment -> equalise -> score (each cost) -> fuse -> select -> refine.

A pipeline is described by a table (the ``[pipeline]`` table of a study or config file)::

    support   = { mode = "segments" | "pixels", radius = 4, bounded = true, min_overlap = 0.5 }
    segmenter = { plugin = "...", ...parameters }          # optional in pixel mode
    equaliser = { plugin = "...", ... }       # optional: the views the costs see (a list: in order)
    costs     = { name = { plugin = "...", ...parameters } } # plugin defaults to the name
    fuser     = { plugin = "...", ... }                      # optional: each cost its own input
    selector  = { plugin = "...", ... }                      # default: argmax
    refiners  = [ { plugin = "...", ... }, ... ]             # applied in order

``Pipeline`` takes such a table whole (an absent stage is no stage); what a user writes is
first laid over the default stage by stage by :func:`compose`. Segmentations and scores are
cached by plugin, parameters and inputs, so pipelines that differ only after scoring reuse them.
"""
from __future__ import annotations

import copy
import os
import time

import numpy as np

from ..plugin.errors import ParameterError
from ..plugin.params import Param, did_you_mean, resolve
from ..plugin.registry import Registry, get_registry, split_table
from . import buffers
from .cache import StageCache, default_cache, make_key
from .confidence import measures as confidence_measures
from .types import DisparityMap, FuseContext, RefineContext, Scores, Segmentation, StereoPair, Support, array_key

SUPPORT_PARAMS = {
    "mode": Param(str, "segments", "'segments': one score per segment; 'pixels': a window "
                  "around each pixel", choices=("segments", "pixels")),
    "radius": Param(int, 4, "pixel mode: window radius (side 2 r + 1)", min=0, max=64),
    "bounded": Param(bool, True, "pixel mode: cut the window to the pixel's segment"),
    "min_overlap": Param(float, 0.5, "least fraction of a region inside the right image for "
                         "its score to be defined", min=0.0, max=1.0),
}
KEYS = ("support", "segmenter", "equaliser", "costs", "fuser", "selector", "refiners")
# keys a table may hold beside the stages, not filled in from the default (an absent one
# takes its own defaults): the confidence's rule base (docs/confidence.md)
OPTIONS = ("confidence",)


def compose(table: dict, default: dict, where: str = "pipeline") -> dict:
    """The pipeline a user's table describes, every key of KEYS present (None: no such stage).

    It starts from ``default`` stage by stage: a stage the table names replaces the default's
    whole (a ``fuser`` table is the whole fuser, never merged into the default's), a stage it
    does not name keeps the default's, ``refiners = []`` means none, and ``replace = true``
    starts from nothing (then an absent stage is no stage). Neither argument is changed.
    """
    if not isinstance(table, dict):
        raise ParameterError(f"{where}: expected a table, got {type(table).__name__}")
    table = copy.deepcopy(table)
    replace = table.pop("replace", False)
    if not isinstance(replace, bool):
        raise ParameterError(f"{where}.replace: expected true or false, got {replace!r}")
    out = {k: None for k in KEYS} if replace else {k: copy.deepcopy(default.get(k)) for k in KEYS}
    out.update(table)
    return out


def describe(spec: dict) -> dict:
    """A resolved pipeline (``validate_pipeline``'s result) as tables: every stage's plugin and
    parameters with defaults filled in, None for a stage that is absent: what a run writes as
    the pipeline that ran."""
    def table(named):
        return None if named is None else {"plugin": named[0], **named[1]}

    out = {"support": dict(spec["support"]), "segmenter": table(spec["segmenter"]),
           "equaliser": ([table(named) for named in spec["equaliser"]]
                         if isinstance(spec["equaliser"], list) else table(spec["equaliser"])),
           "costs": {label: table(named) for label, named in spec["costs"].items()},
           "fuser": table(spec["fuser"]), "selector": table(spec["selector"]),
           "refiners": [table(named) for named in spec["refiners"]]}
    if spec.get("confidence") is not None:
        out["confidence"] = dict(spec["confidence"])
    return out


def validate_pipeline(config: dict, registry: Registry, where: str = "pipeline") -> dict:
    """Check a pipeline table without instantiating a stage.

    Returns the table resolved: ``support`` as values, each stage as ``(plugin name, parameter
    values)`` with defaults filled in (``segmenter``, ``fuser`` None when absent; ``costs`` a
    dict by label; ``refiners`` a list). Raises ParameterError or PluginNotFound naming the
    key path (``pipeline.costs.census.window_height``).
    """
    if not isinstance(config, dict):
        raise ParameterError(f"{where}: expected a table, got {type(config).__name__}")
    for key in config:
        if key not in KEYS + OPTIONS:
            raise ParameterError(f"{where}: unknown key {key!r}{did_you_mean(key, KEYS + OPTIONS)};"
                                 f" keys: {', '.join(KEYS + OPTIONS)}")

    def stage(kind, table, at):
        name, params = split_table(table, at)
        return name, registry.resolve(kind, name, params, at)[1]

    out = {"support": resolve(SUPPORT_PARAMS, dict(config.get("support") or {}), f"{where}.support")}
    seg = config.get("segmenter")
    out["segmenter"] = None if seg is None else stage("segmenter", seg, f"{where}.segmenter")
    if out["support"]["mode"] == "segments" and out["segmenter"] is None:
        raise ParameterError(f"{where}: support mode 'segments' needs a segmenter")
    eq = config.get("equaliser")
    if isinstance(eq, list):        # several, each on the views the one before it gave
        out["equaliser"] = [stage("equaliser", t, f"{where}.equaliser[{i}]") for i, t in enumerate(eq)]
    else:
        out["equaliser"] = None if eq is None else stage("equaliser", eq, f"{where}.equaliser")
    costs = config.get("costs")
    if not isinstance(costs, dict) or not costs:
        raise ParameterError(f"{where}.costs: expected a table of one or more costs")
    out["costs"] = {}
    for label, table in costs.items():
        table = dict(table or {}) if isinstance(table, dict) else table
        if isinstance(table, dict):
            table.setdefault("plugin", label)
        out["costs"][label] = stage("cost", table, f"{where}.costs.{label}")
    fuser = config.get("fuser")
    out["fuser"] = None if fuser is None else stage("fuser", fuser, f"{where}.fuser")
    out["selector"] = stage("selector", config.get("selector") or {"plugin": "argmax"},
                            f"{where}.selector")
    refiners = config.get("refiners") or []
    if not isinstance(refiners, list):
        raise ParameterError(f"{where}.refiners: expected a list of tables")
    out["refiners"] = [stage("refiner", t, f"{where}.refiners[{i}]") for i, t in enumerate(refiners)]
    confidence = config.get("confidence")
    if confidence is not None and not isinstance(confidence, dict):
        raise ParameterError(f"{where}.confidence: expected a table (docs/confidence.md), got "
                             f"{confidence!r}")
    out["confidence"] = confidence
    return out


def _segmentation_problem(seg, shape) -> str | None:
    """What makes ``seg`` (read from a cache) not a segmentation of an image of ``shape``."""
    labels = seg.labels
    if labels.shape != tuple(shape) or labels.dtype != np.int32:
        return f"labels {labels.dtype} {list(labels.shape)}, the image is {list(shape)} (int32 expected)"
    if not isinstance(seg.n, int) or labels.size and (labels.min() < 0 or labels.max() >= seg.n):
        return f"labels outside 0..{seg.n}"
    return None


def _scores_problem(scores, pair, support) -> str | None:
    """What makes ``scores`` (read from a cache) not the scores of ``pair`` on ``support``."""
    ds = np.arange(pair.disparities[0], pair.disparities[1] + 1)
    regions = ((support.segmentation.n,) if support.mode == "segments" and support.segmentation
               is not None else tuple(pair.shape))
    if scores.mode != support.mode or scores.values.shape != (len(ds), *regions):
        return (f"{scores.mode} scores of shape {list(scores.values.shape)}, "
                f"{support.mode} scores of shape {[len(ds), *regions]} expected")
    if not np.issubdtype(scores.values.dtype, np.floating) or not np.array_equal(scores.disparities, ds):
        return "not float scores over the disparities asked"
    return None


def equalisers(spec: dict) -> list:
    """The (name, parameters) of a validated pipeline's equalisers, in order: none, the one
    table, or each of the list."""
    eq = spec["equaliser"]
    return [] if eq is None else eq if isinstance(eq, list) else [eq]


class Pipeline:
    """A validated pipeline; ``run(pair)`` returns a DisparityMap with per-stage timings."""

    def __init__(self, config: dict, registry: Registry | None = None,
                 cache: StageCache | None = None, where: str = "pipeline", seed: int = 0,
                 volume_bytes: int | None = None, rows: int | None = None, confidence=True):
        self.registry = registry or get_registry()
        self.cache = cache if cache is not None else default_cache()
        self.seed = seed
        # the float score volumes a match may hold at once before it works in strips of rows
        # (FUSIONSTEREO_VOLUME_BYTES, default 2 GiB); ``rows`` forces strips of that height
        self.volume_bytes = volume_bytes or int(os.environ.get("FUSIONSTEREO_VOLUME_BYTES", 2 << 30))
        self.rows = rows
        self.config = copy.deepcopy(config)
        spec = validate_pipeline(config, self.registry, where)
        self.spec = spec
        # (measures, disparities) -> the confidence: the table's own, as the fusion matcher
        # makes it (fuzzy.combine.Combiner), unless one is given; False: none
        if confidence is True:
            make = getattr(self.registry.get("matcher", "fusion"), "confidence_combiner", None)
            confidence = make(config.get("confidence"), self.registry) if make else None
        self.combine = confidence or None
        reg = self.registry

        def build(kind, named):
            name, values = named
            obj = reg.info(kind, name).obj
            return obj(**values) if isinstance(obj, type) else obj

        self.support = spec["support"]
        self.segmenter = None if spec["segmenter"] is None else build("segmenter", spec["segmenter"])
        self.equalisers = [build("equaliser", named) for named in equalisers(spec)]
        self.costs = {label: build("cost", named) for label, named in spec["costs"].items()}
        self.fuser = None if spec["fuser"] is None else build("fuser", spec["fuser"])
        self.selector = build("selector", spec["selector"])
        self.refiners = [build("refiner", named) for named in spec["refiners"]]

    def describe(self) -> dict:
        """Every stage's plugin and parameters (defaults filled in): the pipeline that runs."""
        return describe(self.spec)

    # -- stages -----------------------------------------------------------------------
    def equalise(self, pair: StereoPair) -> StereoPair:
        """The pair the costs score: the equalisers' views, each equaliser in order on the
        views the one before it gave, where they change them; else ``pair`` itself (so its
        key, and the scores cached under it, stay the same)."""
        views = None
        for eq in self.equalisers:
            views = eq.equalise(*(views or (pair.left, pair.right))) or views
        if views is None:
            return pair
        return StereoPair(*views, pair.disparities, name=pair.name)

    def segment(self, image: np.ndarray):
        if self.segmenter is None:
            return None
        def compute():
            return self.segmenter.segment(image)
        if not self.cache.enabled:       # no key to hash the image for
            return compute()
        key = make_key(self.segmenter.cache_token(), array_key(image))
        seg = self.cache.get_or_compute("segment", key, compute,
                                        check=lambda s: _segmentation_problem(s, image.shape[:2]))
        seg.key = key
        return seg

    def score(self, pair: StereoPair, support: Support) -> dict:
        out = {}
        for label, cost in self.costs.items():
            def compute(c=cost):
                return c.score(pair.left, pair.right, pair.disparities, support)
            out[label] = (compute() if not self.cache.enabled else self.cache.get_or_compute(
                "score", make_key(cost.cache_token(), pair.key, support.token()), compute,
                check=lambda s: _scores_problem(s, pair, support)))
        return out

    def fuse(self, scores: dict, context=None) -> dict:
        if self.fuser is None:
            return {k: s.values for k, s in scores.items()}
        if getattr(self.fuser, "uses_views", False):
            return self.fuser.fuse(scores, context)
        return self.fuser.fuse(scores)

    def strip_rows(self, pair: StereoPair, support: Support) -> int | None:
        """Rows per strip when the float score volumes would not fit ``volume_bytes`` (None:
        score the pair whole). Strips need pixel support, costs whose ``row_reach`` is known,
        and a selector that takes its input in strips (``select_strips``)."""
        H, W = pair.shape
        D = pair.disparities[1] - pair.disparities[0] + 1
        reaches = [getattr(c, "row_reach", None) for c in self.costs.values()]
        if (support.mode != "pixels" or None in reaches
                or not hasattr(self.selector, "select_strips")):
            return None
        per_row = 4 * D * W * (len(self.costs) + 1)        # the costs' volumes and the fused one
        if self.rows is None and per_row * H <= self.volume_bytes:
            return None
        # strips of half the budget: the scratch pool keeps a strip's volumes for the next
        # match while SGM holds its costs and sums, and both must fit
        rows = self.rows or max(1, self.volume_bytes // (2 * per_row) - 2 * self.margin(support))
        return None if rows >= H else int(rows)

    def eight_bit(self) -> bool:
        """The one cost writes the selector's 8-bit costs itself (``costs8``, taken by
        ``select_costs``), with no fuser between."""
        return (self.fuser is None and len(self.costs) == 1
                and hasattr(self.selector, "select_costs")
                and hasattr(next(iter(self.costs.values())), "costs8"))

    def costs8(self, pair: StereoPair, support: Support):
        """(8-bit costs, defined mask) of the one cost, when it writes them for this support
        (``eight_bit``): the same costs the selector makes of the float scores, without
        their volume. None otherwise; then the scores go through the stage cache as always."""
        if not self.eight_bit():
            return None
        cost = next(iter(self.costs.values()))
        return cost.costs8(pair.left, pair.right, pair.disparities, support)

    def reserve(self, pair: StereoPair) -> None:
        """Have the scratch pool make ahead, in a thread of its own, the volumes this match
        of ``pair`` will ask for, as its costs, fuser and selector say (``volumes(shape,
        n_disparities, support)``, where a stage has it), while the match starts
        (buffers.reserve). Only a match scored whole through the float volumes: strips
        and the 8-bit path ask for others."""
        support = Support(**self.support)
        if self.eight_bit() or self.strip_rows(pair, support) is not None:
            return
        D = pair.disparities[1] - pair.disparities[0] + 1

        def volumes(stage):
            of = getattr(stage, "volumes", None)
            return [] if of is None else of(pair.shape, D, support)

        wanted = [v for c in self.costs.values() for v in volumes(c)]
        # a fuser that writes over the match's own scores (FuseContext.spare) makes no volume
        fused = ([] if self.owns_scores() and getattr(self.fuser, "over_scores", False)
                 else volumes(self.fuser))
        later = volumes(self.selector)
        # the match's own scores, fused and let go, leave their volumes for the selector's
        # (buffers.empty_volume); all but one, which a fuser may write its output over or
        # hand on as it is
        room = sorted(buffers.volume_bytes(*v) for v in wanted)[1:]
        if not (self.owns_scores() and self.fuser is not None and room and len(later) <= len(room)
                and room[0] >= buffers.MIN_BYTES
                and all(buffers.volume_bytes(*v) <= room[0] for v in later)):
            wanted += later
        buffers.reserve(wanted + fused)

    def owns_scores(self) -> bool:
        """Whether the scores a match makes are its own alone (no cache keeps them)."""
        return not self.cache.enabled or not self.cache.memory

    def margin(self, support: Support) -> int:
        return int(support.radius) + max(int(getattr(c, "row_reach", 0) or 0) for c in self.costs.values())

    def strips(self, pair: StereoPair, support: Support, rows: int, timings: dict,
               seen: StereoPair | None = None):
        """(y0, y1, fused inputs of rows y0..y1) over the pair: each strip scored on its rows
        and ``margin`` more above and below, so that it equals the whole pair's scores. The
        time spent scoring and fusing is added to ``timings``.

        Every strip has the same size: ``rows`` rows (the last one overlaps the one before
        it rather than being shorter), scored on ``rows + 2 margin`` rows (moved inward at
        the top and the bottom of the pair, where the margin would leave it), so that one
        strip's volumes serve all the others and the next match's strips too. ``seen``: the pair the costs score
        (``equalise``), when it is not ``pair``."""
        H = pair.shape[0]
        m = self.margin(support)
        span = min(H, rows + 2 * m)
        whole = (pair.left, pair.right)     # one object for all strips: fusers key on it
        seen = pair if seen is None else seen
        for y0 in range(0, H, rows):
            t0 = time.perf_counter()
            y0 = min(y0, max(0, H - rows))
            y1 = min(H, y0 + rows)
            a = min(max(0, y0 - m), H - span)
            b = a + span
            seg = support.segmentation
            sub = Support(mode=support.mode, radius=support.radius, bounded=support.bounded,
                          min_overlap=support.min_overlap,
                          segmentation=None if seg is None else Segmentation(
                              np.ascontiguousarray(seg.labels[a:b]), seg.n))
            scores = {label: c.score(seen.left[a:b], seen.right[a:b], pair.disparities, sub)
                      for label, c in self.costs.items()}
            # views, not copies: each disparity's rows stay one contiguous block, which the
            # fusers read as it is
            cut = {label: Scores(s.values[:, y0 - a:y1 - a], s.disparities, s.mode)
                   for label, s in scores.items()}
            t1 = time.perf_counter()
            fused = self.fuse(cut, FuseContext(pair.left[a:b], pair.right[a:b], sub, (y0 - a, y1 - a),
                                               whole))
            t2 = time.perf_counter()
            timings["score"] = timings.get("score", 0.0) + t1 - t0
            timings["fuse"] = timings.get("fuse", 0.0) + t2 - t1
            yield y0, y1, fused
            # the strip's volumes are done with: let go of them before the next strip asks
            # for its own, which then reuse them (empty_volume) instead of adding a set
            del scores, cut, fused

    def run(self, pair: StereoPair, refine: bool = True) -> DisparityMap:
        pair.validate()
        buffers.begin_match()
        self.reserve(pair)
        for stage in (self.segmenter, *self.costs.values(), self.fuser, self.selector,
                      *self.refiners):
            # what a stage sets up once a process, started in the background (``warm_up``)
            warm_up = getattr(stage, "warm_up", None)
            if warm_up is not None:
                warm_up()
        timings: dict[str, float] = {}
        t0 = time.perf_counter()

        def lap(stage):
            nonlocal t0
            t = time.perf_counter()
            timings[stage] = timings.get(stage, 0.0) + t - t0
            t0 = t

        seg = self.segment(pair.left)
        lap("segment")
        support = Support(segmentation=seg, **self.support)
        ds = np.arange(pair.disparities[0], pair.disparities[1] + 1)
        rows = self.strip_rows(pair, support)
        seen = self.equalise(pair)
        if self.equalisers:
            lap("equalise")
        eight = self.costs8(seen, support)
        if eight is not None:
            scores, inputs = {}, {}
            lap("score")
            best, extras = self.selector.select_costs(*eight, ds)
            del eight
        elif rows is None:
            scores = self.score(seen, support)
            lap("score")
            # scores no cache holds are the match's own: the fuser may write over one of them,
            # and they are let go once fused (as in strips), for the selector to reuse
            own = self.owns_scores()
            inputs = self.fuse(scores, FuseContext(pair.left, pair.right, support, spare=own))
            if own:
                scores = {}
            lap("fuse")
            best, extras = self.selector.select(inputs, ds)
        else:
            # scores, fused inputs and the selector's own input, strip by strip
            scores, inputs, inner = {}, {}, {}
            best, extras = self.selector.select_strips(self.strips(pair, support, rows, inner, seen),
                                                       ds, pair.shape)
            extras["strip_rows"] = rows
        disp = (best[seg.labels] if support.mode == "segments" else best).astype(np.float32)
        if refine and self.refiners:
            # made inside select's lap: the first Python to run after the selector's sweeps
            # finds the caches cold, and that belongs to select, not to the first refiner
            right_cache = {}
            # the selector's own right-view disparities, read from the same volume, when
            # every cost's scores serve the right view too; else the mirrored pair's match
            from_volume = "right" in extras and all(
                getattr(c, "right_view", True) for c in self.costs.values())

            def right_disparity():
                if "d" not in right_cache:
                    if from_volume:
                        right_cache["d"] = extras["right"]
                    else:
                        flipped = StereoPair(np.ascontiguousarray(pair.right[:, ::-1]),
                                             np.ascontiguousarray(pair.left[:, ::-1]),
                                             pair.disparities, name=pair.name + "-flipped")
                        right_cache["d"] = self.run(flipped, refine=False).values[:, ::-1].copy()
                return right_cache["d"]

            ctx = RefineContext(pair, seg, right_disparity, seed=self.seed,
                                extras={"scores": scores, "inputs": inputs})
        lap("select")
        if rows is not None:
            for stage, seconds in inner.items():
                timings[stage] = seconds
                timings["select"] -= seconds
        if refine and self.refiners:
            for r in self.refiners:
                out = r.refine(disp, ctx)
                # a copy only where the refiner handed back its input or another type: the
                # copy of every refiner's new array was counted in its stage's time
                disp = out.astype(np.float32, copy=out is disp)
                lap(f"refine:{r.name}")
        extras.update(segmentation=seg, n_segments=None if seg is None else seg.n,
                      costs={label: c.name for label, c in self.costs.items()})
        confidence = None
        if self.combine is not None and refine:
            right = extras.get("right", right_cache.get("d") if self.refiners else None)
            confidence = self.confidence(pair, disp, best, seg, support, inputs, extras, right)
            lap("confidence")
        return DisparityMap(disp, timings, extras, confidence)

    def confidence(self, pair, disp, best, seg, support, inputs, extras, right) -> np.ndarray:
        """The combined confidence of ``disp`` from the measures the stages left
        (``matching.confidence.measures``, kept in the extras as ``confidence_measures``):
        the selector's winners ``best``, its uniqueness and rating volume (a fuzzy
        selector's ``ratings``, else its input), ``right``."""
        labels = seg.labels if support.mode == "segments" else None
        volume = extras.get("ratings")
        if volume is None and inputs:
            volume = inputs.get(getattr(self.selector, "input", None) or next(iter(inputs)))
        winner = best[labels] if labels is not None else best
        found = confidence_measures(disp, winner, pair.disparities[0], volume=volume,
                                    uniqueness=extras.get("uniqueness"), right=right,
                                    labels=labels)
        extras["confidence_measures"] = found
        return self.combine(found, disp)

