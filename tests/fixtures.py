"""Factories for study files, the paper's pipeline, rule-base files and synthetic pairs, so
that a test states only how its set-up differs from a small base one.

Layers of overrides (dicts, then keywords) are deep-merged into the base in turn: a table
merges key by key, ``DROP`` removes a key, a table whose ``plugin`` differs from the base's
replaces it (another plugin takes other parameters), and anything else replaces.
``experiment`` given as one table merges into the base's single experiment; given as a list,
it replaces the list.
"""
import copy
import importlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fusionstereo.matching.tomlwrite import dumps, toml_value
from fusionstereo.plugin.registry import get_registry

ROOT = Path(__file__).resolve().parents[1]


class _Drop:
    """Removes the key it is given for; the same object through deep copies."""

    def __deepcopy__(self, memo):
        return self

    def __repr__(self):
        return "DROP"


DROP = _Drop()

BASE_STUDY = {
    "study": {"name": "study", "seed": 0},
    "data": {
        "dataset": {"plugin": "synthetic", "width": 64, "height": 48, "max_disparity": 6,
                    "seeds": [0]},
        "conditions": ["11-11"],
    },
    # its stages alone, not laid over the default pipeline's (SGM and refiners: slower)
    "pipeline": {"replace": True, "support": {"mode": "pixels", "radius": 1}, "costs": {"sad": {}}},
    "executor": {"plugin": "serial"},
    "experiment": [{
        "name": "e",
        "design": {"plugin": "full-factorial"},
        "factors": {"radius": {"path": "pipeline.support.radius", "levels": [1, 2]}},
        "responses": {"error": {"metric": "bad-pixel", "threshold": 1.0, "goal": "minimize"}},
        "analyses": ["main-effects"],
    }],
}

# a layer: grid segments, SAD and census mixed by the mix fuser's weight
SEGMENTS_MIX = {"pipeline": {
    "support": {"mode": "segments", "radius": DROP},
    "segmenter": {"plugin": "grid", "n_segments": 60},
    "costs": {"sad": {}, "census": {}},
    "fuser": {"plugin": "mix", "inputs": {"score": ["census", "sad"]}, "weight": 0.5},
}}

# the paper's method: SLIC segments, dc1 = NCC and dc2 = a mix of NMI and gradient SAD, rated
# by the radiometric-36 rule base
PAPER_PIPELINE = {
    "segmenter": {"plugin": "slic", "n_segments": 200},
    "costs": {"ncc": {}, "nmi": {"bins": 16}, "gsad": {"plugin": "gradient-sad"}},
    "fuser": {"plugin": "mix", "inputs": {"dc1": ["ncc"], "dc2": ["nmi", "gsad"]}, "weight": 0.5},
    "selector": {"plugin": "fuzzy", "rulebase": "radiometric-36"},
}


def merged(base, overrides):
    """``base`` with ``overrides`` deep-merged by the rules of the module docstring (a copy)."""
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        old = out.get(key)
        if value is DROP:
            out.pop(key, None)
        elif key == "experiment" and isinstance(value, dict) and isinstance(old, list):
            out[key] = [merged(old[0], value)]
        elif (isinstance(value, dict) and isinstance(old, dict)
              and value.get("plugin", old.get("plugin")) == old.get("plugin")):
            out[key] = merged(old, value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def layered(base, layers, overrides):
    for layer in (*layers, overrides):
        base = merged(base, layer)
    return base


def study_toml(*layers, **overrides) -> str:
    """The base study with the layers and ``overrides`` merged in, as a study file's text."""
    return dumps(layered(BASE_STUDY, layers, overrides))


def write_study(folder, *layers, filename="study.toml", **overrides) -> Path:
    path = Path(folder) / filename
    path.write_text(study_toml(*layers, **overrides))
    return path


@pytest.fixture
def study_file(tmp_path):
    """``study_file(*layers, filename="study.toml", **overrides) -> Path``: the study
    written in tmp_path."""
    def make(*layers, filename="study.toml", **overrides):
        return write_study(tmp_path, *layers, filename=filename, **overrides)
    return make


def paper_pipeline(*layers, **overrides) -> dict:
    """The paper's pipeline table with the layers and ``overrides`` merged as a study's are."""
    return layered(PAPER_PIPELINE, layers, overrides)


def term(name, mf, *params) -> dict:
    """A term's table in a rule-base file."""
    return {"name": name, "mf": mf, "params": [float(p) for p in params]}


# two terms over [0, 1]: Low falls from 1 at 0 to 0 at 1, High rises from 0 to 1
RAMP = [term("Low", "trimf", -1, 0, 1), term("High", "trimf", 0, 1, 2)]

# a Sugeno system (the format's defaults: product and, weighted average) that rates "score"
# Low (0) or High (1); a test names its own inputs and rules
BASE_RULEBASE = {
    "system": {"name": "rules", "type": "sugeno"},
    "inputs": {},
    "outputs": {"score": [term("Low", "constant", 0), term("High", "constant", 1)]},
}


def _variables(table) -> list:
    """{name: terms} as a rule-base file's variables on [0, 1]: terms are term tables, or
    names of evenly spaced triangles."""
    return [{"name": name, "range": [0.0, 1.0],
             **({"evenly": list(terms)} if all(isinstance(t, str) for t in terms)
                else {"terms": list(terms)})}
            for name, terms in table.items()]


def rulebase_toml(rules, *layers, **overrides) -> str:
    """The base rule base with the layers and ``overrides`` merged in as a study's are (its
    ``inputs`` and ``outputs`` map a variable's name to its terms) and ``rules`` (rule text),
    as a rule-base file's text."""
    doc = layered(BASE_RULEBASE, layers, overrides)
    variables = {key: _variables(doc.pop(key)) for key in ("inputs", "outputs")}
    # the top-level rules come before the tables
    return f"rules = {toml_value(list(rules))}\n\n" + dumps({**doc, **variables})


def write_rulebase(folder, rules, *layers, filename="rules.toml", **overrides) -> Path:
    path = Path(folder) / filename
    path.write_text(rulebase_toml(rules, *layers, **overrides))
    return path


@pytest.fixture
def rulebase_file(tmp_path):
    """``rulebase_file(rules, *layers, filename="rules.toml", **overrides) -> Path``: the
    rule base written in tmp_path."""
    def make(rules, *layers, filename="rules.toml", **overrides):
        return write_rulebase(tmp_path, rules, *layers, filename=filename, **overrides)
    return make


def synthetic_pair(width, height, max_disparity, seed, **params):
    """The synthetic dataset's pair seed-SEED of that size and disparity range; ``params``
    are its others (integer, slanted, texture, ...)."""
    return get_registry().create("dataset", "synthetic", {
        "width": width, "height": height, "max_disparity": max_disparity, "seeds": [seed],
        **params}).load(f"seed-{seed}")


def holed_volume(rng, D, H, W, holes):
    """A D x H x W float32 volume of uniform scores with NaN holes: each score missing with
    probability ``holes``, and whole pixels (every disparity) with ``holes / 3``."""
    v = rng.random((D, H, W)).astype(np.float32)
    v[rng.random(v.shape) < holes] = np.nan
    v[:, rng.random((H, W)) < holes / 3] = np.nan
    return v


def benchmark_module(name):
    """benchmarks/NAME.py, imported (benchmarks/ is no package)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))


def stored_runs(out) -> int:
    """The runs a study's store holds (0 while the store is locked or not yet made)."""
    store = Path(out) / "store.sqlite"
    if not store.is_file():
        return 0
    try:
        with sqlite3.connect(store, timeout=1) as c:
            return c.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def run_and_kill(path, out, after: int, timeout: float = 120) -> int:
    """Run the study in two worker processes, kill its process group with SIGKILL once its
    store holds ``after`` runs, and return how many it holds then."""
    proc = subprocess.Popen([sys.executable, "-m", "fusionstereo.cli", "run", str(path), "--out",
                             str(out), "--quiet", "--executor", "processes", "--workers", "2"],
                            env=dict(os.environ, PYTHONUNBUFFERED="1"), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None and stored_runs(out) < after:
        time.sleep(0.05)
    assert proc.poll() is None, f"the study ended before it could be killed: {proc.stderr.read()}"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return stored_runs(out)
