"""Experiments x conditions x pairs x replicates -> runs, each with an id made of its content.

Two design rows that set the same values (a Taguchi array's and a CCD's centre, or the five
centre points of a CCD under a deterministic matcher) are one run: computed once, looked up by
every row that asks for it.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from ..plugin.errors import FusionStereoError
from .schema import Experiment, Study, StudyError, canonical


@dataclass
class Run:
    id: str
    experiment: str
    phase: str             # "design" or "validation"
    row: int               # design row (1-based) or validation point (1-based)
    kind: str              # factorial, axial, center, orthogonal, sample, validation
    factors: dict          # factor -> value as run (natural units)
    coded: dict
    condition: str
    pair: str
    replicate: int
    seed: int
    method: dict           # {"plugin": name, "params": {...}}
    keep_map: bool = False
    stage: str = "design"  # an adaptive design's stage (search, first-order, path, augmented)
    block: int = 1
    group: str = field(default="", repr=False)
    versions: dict = field(default_factory=dict, repr=False)   # distribution -> version


def _digest(obj) -> str:
    return hashlib.sha1(canonical(obj).encode()).hexdigest()[:16]


def run_identity(study: Study, method: dict, pair: str, condition: str, seed: int,
                 registry) -> tuple[str, str]:
    """(run id, group id): the group holds runs that share work (for the fusion matcher, the
    segmentation and the scores), as the matcher's ``shared_work`` says."""
    base = {"dataset": study.dataset, "pair": pair, "condition": condition, "seed": seed,
            "thresholds": study.thresholds}
    if condition in study.condition_specs:
        base["condition_spec"] = study.condition_specs[condition]
    rid = _digest({**base, "matcher": method["plugin"], "params": method["params"]})
    shared = getattr(registry.get("matcher", method["plugin"]), "shared_work", None)
    upstream = shared(method["params"]) if shared is not None else None
    if upstream is None:
        return rid, rid
    return rid, _digest({**base, "matcher": method["plugin"], "upstream": upstream})


def plugin_versions(study: Study, method: dict, registry) -> dict[str, str]:
    """{distribution: version} of the plugins a run uses: its matcher (and the stages it is
    made of, as the matcher's ``plugins_used`` says), the dataset, and fusionstereo itself
    (whose conditions and metrics every run uses). Not part of the run id, so that a run
    computed with other versions is found in the store and known to be stale."""
    used = {("matcher", method["plugin"])}
    more = getattr(registry.get("matcher", method["plugin"]), "plugins_used", None)
    if more is not None:
        used |= set(more(method["params"], registry))
    dataset = study.dataset.get("plugin") if isinstance(study.dataset, dict) else None
    if dataset:
        used.add(("dataset", dataset))
    out = {"fusionstereo": _core_version()}
    for kind, name in sorted(used):
        info = registry.info(kind, name)
        out[info.distribution] = info.version
    return out


def _core_version() -> str:
    from .. import __version__   # deferred: the package root imports nothing eagerly
    return __version__


def bind(study: Study, exp: Experiment, values: dict, registry, label: str) -> tuple[dict, dict]:
    """(method parameters with the factor values set, the values as they will run).

    Each stage a factor lands in is validated here, once per run; an error names the run
    (``label``) and its values.
    """
    params = study.method["params"]
    actual = {}
    for f in exp.factors:
        b = exp.bindings[f.name]
        v = values[f.name]
        v = v if f.categorical else float(v)
        actual[f.name] = b.coerce(v)
        params = b.apply(params, v)
    try:
        for f in exp.factors:
            exp.bindings[f.name].validate(params, registry)
    except FusionStereoError as exc:
        raise StudyError(f"{study.path}: experiment {exp.name!r} {label} ({describe_settings(values)}): "
                         f"{exc}") from None
    return params, actual


def describe_settings(values: dict, digits: int = 6) -> str:
    """Factor settings as text, "alpha=0.5, segments=700" (floats to ``digits`` significant)."""
    return ", ".join(f"{k}={v:.{digits}g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in values.items())


def expand_runs(study: Study, exp: Experiment, rows: list[dict], phase: str, kinds: list[str],
                coded: list[dict], registry, keep_rows=(), conditions=None, start: int = 1,
                stages=None, blocks=None) -> list[Run]:
    runs = []
    conditions = conditions or study.conditions
    stages = stages or ["design"] * len(rows)
    blocks = blocks or [1] * len(rows)
    for r, (values, kind, cod) in enumerate(zip(rows, kinds, coded), start=start):
        label = "run" if phase == "design" else "validation point"
        params, actual = bind(study, exp, values, registry, f"{label} {r}")
        versions = plugin_versions(study, {"plugin": study.method["plugin"], "params": params},
                                   registry)
        for cond in conditions:
            for pair in study.pairs:
                for rep in range(exp.seeds):
                    seed = study.seed + rep
                    method = {"plugin": study.method["plugin"], "params": params}
                    rid, gid = run_identity(study, method, pair, cond, seed, registry)
                    runs.append(Run(rid, exp.name, phase, r, kind, actual, cod, cond, pair, rep, seed,
                                    method, keep_map=(phase != "design" or r in keep_rows),
                                    stage=stages[r - start], block=blocks[r - start],
                                    group=gid, versions=versions))
    return runs


def design_runs(study: Study, exp: Experiment, registry) -> list[Run]:
    try:
        table = exp.design.build(exp.factors, seed=study.seed)
    except FusionStereoError as exc:
        raise StudyError(f"{study.path}: experiment {exp.name!r}.design: {exc}") from None
    if len(table) == 0:
        raise StudyError(f"{study.path}: experiment {exp.name!r}: the design has no runs")
    names = [f.name for f in exp.factors]
    coded = [{n: float(table.coded[i, j]) for j, n in enumerate(names)} for i in range(len(table))]
    centre = [i + 1 for i in range(len(table)) if np.allclose(table.coded[i], 0)]
    keep = centre[:1] or [1]
    # the maps of each level of a categorical factor, at the kept row's other settings where
    # the design has them (the report draws a figure per level)
    for j, f in enumerate(exp.factors):
        if f.categorical:
            like = np.delete(table.coded, j, axis=1)
            for level in range(len(f.levels)):
                rows = [i for i in range(len(table)) if round(table.coded[i, j]) == level]
                rows.sort(key=lambda i: not np.allclose(like[i], like[keep[0] - 1]))
                keep += [rows[0] + 1] if rows else []
    return expand_runs(study, exp, table.natural, "design", list(table.kinds), coded, registry,
                       keep_rows=keep)


def all_design_runs(study: Study, reg) -> dict[str, list[Run]]:
    """Every fixed design's runs, validated (a run out of a parameter's range is refused).
    An adaptive design's runs come batch by batch (``study/adaptive.py``): here only the
    centre of its factors is bound, so that a wrong path fails before anything runs."""
    out = {}
    for e in study.experiments:
        if e.adaptive:
            bind(study, e, centre_settings(e), reg, "the factors' centre")
            check_search(study, e)
            out[e.name] = []
        else:
            out[e.name] = design_runs(study, e, reg)
    return out


def goals_of(exp: Experiment) -> dict:
    return {name: r.goal_spec() for name, r in exp.responses.items()}


def check_search(study: Study, exp: Experiment) -> None:
    """An adaptive design's own checks of its parameters against the factors (the settings
    it tries first, say) before anything is written: the search it would start, discarded."""
    try:
        exp.design.search(exp.factors, goals_of(exp), seed=study.seed)
    except FusionStereoError as exc:
        raise StudyError(f"{study.path}: experiment {exp.name!r}.design: {exc}") from None


def centre_settings(exp: Experiment) -> dict:
    return {f.name: f.levels[0] if f.categorical else f.center for f in exp.factors}


def coded_settings(exp: Experiment, settings: dict) -> dict:
    return {f.name: (float(f.to_coded(settings[f.name])[0]) if f.categorical else
                     float(f.to_coded(float(settings[f.name]))))
            for f in exp.factors}


def validation_runs(study: Study, exp: Experiment, points: list[dict], reg, conditions=None,
                    phase: str = "validation") -> list[Run]:
    coded = [coded_settings(exp, p) for p in points]
    return expand_runs(study, exp, points, phase, [phase] * len(points), coded,
                       reg, conditions=conditions)
