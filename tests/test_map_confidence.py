"""The per-map features and the choice of studies/map-confidence.py, on generated maps."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("map_confidence", ROOT / "studies" / "map-confidence.py")
mc = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(mc)


def test_deviation_and_distance_to_a_failure_on_a_plane():
    d = np.full((21, 40), 5.0, np.float32)
    right = np.full_like(d, 5.0)
    d[10, 20] = 7.0                         # a spike, which its right view does not confirm
    dev, dist, share = mc.own_features(d, right)
    assert dev[10, 20] == pytest.approx(2.0 / mc.MEDIAN_RANGE)
    assert dev[5, 30] == 0.0
    assert dist[10, 20] == 0.0              # the failure itself
    assert dist[10, 23] == pytest.approx(3.0 / mc.FAILURE_RANGE, abs=0.05)
    assert share[10, 20] == pytest.approx(48 / 49, abs=1e-6)
    assert (dist[:, :5] == 0).all()         # x - d outside the right view: no check passes


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=4, max_size=4), st.floats(0, 0.5))
def test_the_fused_map_is_kept_unless_beaten_by_the_margin(p, margin):
    stack = np.arange(4, dtype=np.float32)[:, None, None] * np.ones((4, 1, 1), np.float32)
    got = mc.choose(stack, np.array(p, np.float32)[:, None, None], margin)[0, 0]
    best = int(np.argmax(p[1:])) + 1
    expected = best if p[best] > p[0] + margin else 0
    assert got == expected or np.isclose(p[best], p[0] + margin)


def test_where_the_maps_agree_the_fused_one_stays():
    stack = np.zeros((4, 2, 3), np.float32)
    stack[2, 1, 2] = 6.0                    # one pixel where zncc's map stands apart
    seen = []

    def model(X):
        seen.append(X.shape)
        return np.tile(np.array([0.1, 0.2, 0.9, 0.3], np.float32)[:, None], (1, X.shape[1]))

    p = mc.predict(model, np.zeros((4, 2, 3, 5), np.float32), stack)
    assert seen == [(4, 1, 5)]
    assert p[2, 1, 2] == pytest.approx(0.9) and (p[0][stack[2] == 0] == 1).all()
    assert mc.choose(stack, p, 0.0)[1, 2] == 6.0 and (mc.choose(stack, p, 0.0)[stack[2] == 0] == 0).all()


def test_features_of_generated_maps():
    rng = np.random.default_rng(0)
    h, w = 12, 30
    gt = np.full((h, w), 4.0, np.float32)
    cell = {"gt": gt, "left": rng.random((h, w)).astype(np.float16),
            "views": np.array([0.1, 0.2, 0.3, 0.4])}
    for k, name in enumerate(mc.MAPS):
        cell[name] = gt + (3.0 if name == "zncc" else 0.0)
        cell[f"{name}-right"] = cell[name].astype(np.float16)
        for m in mc.MEASURES:
            cell[f"{name}-{m}"] = np.full((h, w), 0.5, np.float16)
    X, stack = mc.features(cell)
    assert X.shape == (4, h, w, len(mc.FEATURES))
    col = {n: i for i, n in enumerate(mc.FEATURES)}
    for k, name in enumerate(mc.MAPS):
        assert (X[k, ..., col[f"agrees-{name}"]] == 1).all()
        assert (X[k, ..., col["map"]] == k).all()
    z = mc.MAPS.index("zncc")
    assert (X[z, ..., col["agreement"]] == 0).all() and (X[0, ..., col["agreement"]] == pytest.approx(2 / 3))
    assert (X[..., col["view-streak"]] == np.float32(0.4)).all()
    ok = mc.right_of(stack, gt)
    assert ok[z].sum() == 0 and ok[0].all()
