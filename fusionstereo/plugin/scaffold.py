"""``fusionstereo new-plugin KIND NAME``: a plugin package that works and tests itself."""
from __future__ import annotations

import re
from pathlib import Path

from .errors import InputError, ParameterError

TEMPLATES = {
    "cost": '''\
class {cls}(TermCost):
    """Mean absolute difference of grey levels as exp(-m / scale). Replace with your cost."""

    name = "{name}"
    summary = "describe your cost in one line"
    invariances = frozenset()          # declare only what the kit can prove
    n_terms = 1
    parameters = {{"scale": Param(float, 0.1, "mean difference at which the score is 1/e", min=1e-6)}}

    def features(self, image):
        return grey(image)[None]

    def terms(self, fl, fr, d, out):
        W = fl.shape[2]
        x0, x1 = max(0, d), min(W, W + d)
        out[0, :, x0:x1] = np.abs(fl[0, :, x0:x1] - fr[0, :, x0 - d:x1 - d])

    def finish(self, sums, n):
        return np.exp(-(sums[0] / n) / self.scale)


@hookimpl
def register_costs(register):
    register({cls})
''',
    "segmenter": '''\
class {cls}(Segmenter):
    """Horizontal bands of equal height. Replace with your segmenter."""

    name = "{name}"
    summary = "describe your segmenter in one line"
    parameters = {{"n_segments": N_SEGMENTS}}

    def labels(self, image):
        H = image.shape[0]
        return np.repeat((np.arange(H) * self.n_segments // H)[:, None], image.shape[1], axis=1)


@hookimpl
def register_segmenters(register):
    register({cls})
''',
    "condition": '''\
class {cls}(Condition):
    """A gain in linear radiance. Replace with your radiometric model."""

    name = "{name}"
    summary = "describe your condition in one line"
    parameters = {{"gain": Param(float, 1.0, "radiance factor", min=1e-6)}}

    def apply(self, image, context):
        return quantise(encode(decode(image, "srgb") * self.gain, "srgb"), 8)


@hookimpl
def register_conditions(register):
    register({cls})
''',
    "equaliser": '''\
class {cls}(Equaliser):
    """The right view's contrast scaled to the left one's. Replace with your equaliser."""

    name = "{name}"
    summary = "describe your equaliser in one line"
    parameters = {{"tolerance": Param(float, 0.05, "relative contrast difference left as it is",
                                     min=0.0)}}

    def equalise(self, left, right):
        sl, sr = float(left.std()), float(right.std())
        if sr == 0 or abs(sl / sr - 1) <= self.tolerance:
            return None                 # the pair as it is
        m = float(right.mean())
        return left, np.clip(m + (right - m) * (sl / sr), 0, 1).astype(np.float32)


@hookimpl
def register_equalisers(register):
    register({cls})
''',
}
IMPORTS = {
    "cost": "from fusionstereo import Param, TermCost, grey, hookimpl\n",
    "segmenter": "from fusionstereo import N_SEGMENTS, Segmenter, hookimpl\n",
    "condition": "from fusionstereo import Condition, Param, decode, encode, hookimpl, quantise\n",
    "equaliser": "from fusionstereo import Equaliser, Param, hookimpl\n",
}
TESTS = {
    "cost": '''\
def test_contract_and_invariances(fusionstereo_check):
    fusionstereo_check("cost", {cls}())
''',
    "segmenter": '''\
def test_contract(fusionstereo_check):
    fusionstereo_check("segmenter", {cls}(n_segments=40))
''',
    "condition": '''\
def test_gain_one_is_identity_up_to_quantisation():
    import numpy as np
    from fusionstereo import ConditionContext
    img = np.random.default_rng(0).random((20, 30, 3)).astype(np.float32)
    out = {cls}(gain=1.0).apply(img, ConditionContext())
    assert np.abs(out - img).max() <= 0.5 / 255 + 1e-6
''',
    "equaliser": '''\
def test_contract(fusionstereo_check):
    fusionstereo_check("equaliser", {cls}())
''',
}


def new_plugin(kind: str, name: str, folder: str | Path) -> Path:
    if kind not in TEMPLATES:
        raise ParameterError(f"new-plugin: kind {kind!r}; one of {', '.join(TEMPLATES)}")
    if not re.fullmatch(r"[a-z][a-z0-9-]*", name):
        raise ParameterError(f"new-plugin: name {name!r}: lower-case letters, digits and '-'")
    dist = f"fusionstereo-{name}"
    module = "fusionstereo_" + name.replace("-", "_")
    cls = "".join(part.capitalize() for part in name.split("-"))
    root = Path(folder) / dist
    if root.exists():
        raise InputError(f"new-plugin: {root} exists; nothing written")
    (root / module).mkdir(parents=True)
    (root / "tests").mkdir()
    (root / "pyproject.toml").write_text(f'''[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "{dist}"
version = "0.1.0"
description = "A fusionstereo {kind} plugin: {name}"
requires-python = ">=3.11"
dependencies = ["fusionstereo"]

[project.entry-points.fusionstereo]
{module} = "{module}"

[tool.setuptools]
packages = ["{module}"]
''')
    (root / module / "__init__.py").write_text(
        f'"""The {name} {kind} plugin."""\nimport numpy as np\n\n'
        + IMPORTS[kind] + "\n\n" + TEMPLATES[kind].format(cls=cls, name=name))
    (root / "tests" / f"test_{module}.py").write_text(
        f"from {module} import {cls}\n\n\n" + TESTS[kind].format(cls=cls))
    (root / "README.md").write_text(f"""# {dist}

A fusionstereo {kind} plugin, `{name}`.

    pip install -e .              # registers it through the fusionstereo entry point
    fusionstereo plugins --kind {kind}
    pytest                         # the fusionstereo_check fixture runs the contract checks
""")
    return root
