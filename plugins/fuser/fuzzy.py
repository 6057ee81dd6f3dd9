"""The fuzzy fuser: a rule base rates every (region, disparity) from the costs' scores and
confidence inputs, giving one fused score volume that any selector takes."""
from __future__ import annotations

import sys

import numpy as np

from fusionstereo import Fuser, Param, ParameterError, Scores, fuzzy
from fusionstereo.fuzzy import rated, volume

from . import agreement, confidence, distinct, following
from .mix import NORMALIZE, Mix, minmax

# the default pipeline's rule base, and so this fuser's own default
DEFAULT_RULEBASE = "fusion-learned"
# (rule base, costs) -> (the rule base, kept alive so that its id is not reused; the rule
# base over those costs)
_FOLLOWING: dict = {}


class FuzzyFuser(Fuser):
    """Without ``inputs`` the fuser follows the pipeline's costs: each cost is rated by the
    rule base's rules on it (and on its confidences), a cost the rule base does not name by a
    copy of its ``COST`` rules (with a note), and rules on costs the pipeline lacks are left
    out (``following``). ``inputs`` instead name the rule base's inputs in its order: cost
    labels, or confidences (``texture``, ``saturation``, ``noise``, ``blur``, ``blocking``,
    ``streak``,
    ``margin:COST``, ``peak-ratio:COST``, ``lr:COST``, ``distinct:COST``, ``agree:COST``;
    see docs/conventions.md). A rule base
    whose rules read one score each, joined by the product to confidences, is rated exactly
    at a few multiply-adds per voxel and score (``fuzzy.rated``). Else the first output of the rule base is the fused score: rated
    exactly per voxel when the rule base allows it (Sugeno rules on confidences alone, or
    rules that read one score each through piecewise-linear terms: ``FuzzySystem.rate``),
    else read from a grid table (two score volumes, and at most one confidence:
    ``fuzzy.grid_table``) or the compiled multilinear table (2 or 3 inputs), whichever first is
    within ``tolerance`` of the output range; else its exact path. NaN wherever an input is
    NaN, as the other fusers."""

    name = "fuzzy"
    summary = "a rule base rates each (region, disparity) from scores and confidences"
    uses_views = True
    # told FuseContext.spare, the rated path writes the fused volume over the first score's
    over_scores = True
    parameters = {
        "rulebase": Param(str, DEFAULT_RULEBASE, "rule-base plugin name or .fis/.toml path"),
        "inputs": Param(list, None, "the rule base's inputs in order: cost labels or confidence "
                        "names; none: the pipeline's costs, each by its rating in the rule base "
                        "(a cost it has none for by its COST rules)", nullable=True),
        "output": Param(str, "score", "name of the fused input it produces"),
        "radius": Param(int, 2, "window radius of texture and saturation, pixels", min=1, max=15),
        # 2e-2: SGM quantises the fused scores to 8 bits (steps of 3.9e-3); the grid table
        # of fusion-texture is off by 7e-4 on average (a fifth of a step), by 2 steps at
        # 0.1 % of points and by at most 1.2e-2 at its worst point
        "tolerance": Param(float, 2e-2, "largest table error accepted, as a share of the "
                           "output range", min=0.0, max=1.0),
        "mix": Param(dict, None, "derived inputs as the mix fuser makes them, e.g. "
                     "{dc2 = [\"nmi\", \"gsad\"]} for alpha nmi + (1 - alpha) gsad; "
                     "named in inputs like costs", nullable=True),
        "weight": Param(float, 0.5, "alpha of the two-cost derived inputs", min=0.0, max=1.0),
        "normalize": NORMALIZE,
        **fuzzy.ADJUSTMENTS,
    }

    @classmethod
    def validate_params(cls, params, where, registry):
        # a wrong variable, term or letter is found when the study is checked, not mid-run;
        # so is a rule base written for other inputs than scores in [0, 1]
        fuzzy.check_fit(fuzzy.load_adjusted(params.get("rulebase", DEFAULT_RULEBASE), where=where,
                                            registry=registry, **fuzzy.adjustments(params)), where)

    def system(self):
        return fuzzy.load_adjusted(self.rulebase, where="fuser 'fuzzy'", **fuzzy.adjustments(self.params))

    @staticmethod
    def volumes(shape, n_disparities, support) -> list:
        """The fused volume ``fuse`` asks the scratch pool for (pixel support)."""
        return [((n_disparities, *shape), np.float32)] if support.mode == "pixels" else []

    def fuse(self, scores, context=None):
        system = self.system()
        where = "fuser 'fuzzy'"
        if self.mix:
            derived = Mix(inputs=self.mix, weight=self.weight).fuse(scores)
            scores = {**scores, **{k: Scores(v, None, None) for k, v in derived.items()}}
        if self.inputs is None:
            system = self._following(system, list(scores), where)
            names = [v.name for v in system.inputs]
        else:
            names = self.inputs
            if following.TEMPLATE in (v.name for v in system.inputs) and following.TEMPLATE not in names:
                system, _ = following.following(system, following.rated_costs(system), where)
            if len(names) != len(system.inputs):
                raise ParameterError(
                    f"{where}: rule base {system.name!r} takes {len(system.inputs)} inputs "
                    f"({', '.join(v.name for v in system.inputs)}); inputs names {len(names)}")
        views = []          # the grey views, converted once for all the pair's confidences
        self._shares = None     # the costs' distinctness, measured once a call
        self._ratios = None     # the views' detail ratios, read once a call
        self._agree = None      # the costs' agree:COST, measured once a call
        # the costs' distinct:COST and agree:COST last, and measured only where a rule
        # reading them can fire
        late = [i for i, n in enumerate(names)
                if n.split(":", 1)[0] in (*confidence.PAIR_CURVE, *confidence.COSTS_CURVE)]
        known = {i: self._input(n, scores, context, where, views)
                 for i, n in enumerate(names) if i not in late}
        for i in late:
            known[i] = (self._input(names[i], scores, context, where, views)
                        if distinct.needed(system, i, known)
                        else _pair_plane(0.0, next(iter(scores.values())).values))
        planes = [known[i] for i in range(len(names))]
        per_region = tuple(p.shape[0] == 1 for p in planes)
        # the system's own exact paths first (the same numbers as before for two costs)
        if (not all(per_region) and not rated.unsupported(system, per_region)
                and (any(per_region) or volume.separable_inputs(system, per_region) is None)):
            fused = rated.rate(system, planes, over=context is not None and context.spare)
        else:
            fused = system.rate(*planes, tolerance=self.tolerance)
        lo, hi = system.outputs[0].range
        if (lo, hi) != (0.0, 1.0):      # similarities in [0, 1], whatever the output's range
            fused = ((fused - lo) / (hi - lo)).astype(np.float32)
        return {self.output: minmax(fused) if self.normalize == "minmax" else fused}

    def _following(self, system, costs, where):
        """The rule base over these costs (cached per rule base and costs), with a note for
        each cost it has no rating of its own for."""
        key = (id(system), tuple(costs))
        if key not in _FOLLOWING:
            out, unrated = following.following(system, costs, where)
            if unrated:
                print(f"fusionstereo: {where}: rule base {system.name!r} has no rating for "
                      f"{', '.join(unrated)}; rated by the {following.TEMPLATE} rating",
                      file=sys.stderr, flush=True)
            _FOLLOWING[key] = (system, out)
        return _FOLLOWING[key][1]

    def _pair_confidence(self, name, context, views, measure=None) -> float:
        """A confidence of the whole pair (a view one, or ``measure()``); the strips of one
        pair (one ``context.pair``) measure it once, not once a strip: a cost's on the
        first strip's scores."""
        if context is not None and context.pair is not None:
            held, values = getattr(self, "_strips_pair", (None, None))
            if held is not context.pair:
                held, values = context.pair, {}
                self._strips_pair = (held, values)
            if name in values:
                return values[name]
        if measure is not None:
            value = measure()
        else:
            if not views:     # the pair's: in strips too, the whole views
                views += [confidence.luma(v) for v in context.whole()]
            if name in confidence.BLUR_READINGS and self._ratios is None:
                # blur and streak read the same detail ratios: once a call (a pair)
                self._ratios = self._pair_confidence("detail-ratios", context, views, lambda: tuple(
                    confidence.detail_ratios(v) for v in views))
            value = confidence.view_confidence(name, *views, ratios=self._ratios)
        if context is not None and context.pair is not None:
            values[name] = value
        return value

    def _distinct(self, name, scores, context) -> float:
        """distinct:COST: COST's distinctness over the largest of the pipeline's costs'
        (each cost's measured once per pair, shared by all its distinct inputs)."""
        cost = name.split(":", 1)[1]
        if self._shares is None:
            self._shares = distinct.relative({c: self._pair_confidence(
                f"distinctness:{c}", context, None,
                lambda c=c: distinct.distinctness(scores[c].values, scores[c].disparities))
                for c in scores})
        return self._shares[cost]

    def _input(self, name, scores, context, where, views):
        if name in scores:
            return scores[name].values
        if name in confidence.VIEWS:
            if context is None:
                raise ParameterError(f"{where}: {name} needs the views; call fuse(scores, context)")
            return _pair_plane(self._pair_confidence(name, context, views),
                               next(iter(scores.values())).values)
        if not confidence.is_confidence(name):
            raise ParameterError(f"{where}: input {name!r} is neither a cost ({', '.join(scores)}) "
                                 f"nor a confidence ({', '.join(confidence.names())})")
        if name in confidence.WINDOW:
            if context is None:
                raise ParameterError(f"{where}: {name} needs the views; call fuse(scores, context)")
            plane = context.cut(confidence.window_confidence(name, context.left, self.radius))
            return confidence.per_region(plane, context.support)[None]
        kind, cost = name.split(":", 1)
        if cost not in scores:
            raise ParameterError(f"{where}: {name}: no cost named {cost!r}; costs: {', '.join(scores)}")
        sc = scores[cost]
        if kind in confidence.PAIR_CURVE:
            return _pair_plane(self._distinct(name, scores, context), sc.values)
        if kind in confidence.COSTS_CURVE:
            if self._agree is None:     # every cost's at once: each is over the best's
                self._agree = agreement.relative({c: (s.values, s.disparities)
                                                  for c, s in scores.items()})
            return self._agree[cost][None]
        return confidence.curve_confidence(kind, sc.values, sc.disparities)[None]


def _pair_plane(value: float, volume: np.ndarray) -> np.ndarray:
    """A confidence of the whole pair as the 1 x regions plane of ``volume``'s regions that
    the rating paths take: one float32 seen at every region (a read-only view without
    strides, which ``rated.one_value`` reads as the one value it is, without a pass)."""
    return np.broadcast_to(np.float32(value), (1,) + volume.shape[1:])
