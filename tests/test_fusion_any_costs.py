"""The fuzzy fuser follows the pipeline's costs: a rule base cut to the costs present, a COST
template for the others, the exact per-cost rating path, and the views' confidences."""
import copy

import numpy as np
import pytest

from fusionstereo import FuseContext, ParameterError, Scores, Support, fuzzy
from fusionstereo.fuzzy import rated
from fusionstereo_plugins.fuser import confidence, following

FOUR = ["census", "zncc", "nmi", "gradient-sad"]


def _random_weights(system, rng):
    """A copy of ``system`` with random rule weights (its rules may be the cached rule
    base's own, which the default pipeline reads)."""
    system = copy.deepcopy(system)
    for rule in system.rules:
        rule.weight = float(rng.uniform(0.05, 1.0))
    return system


@pytest.mark.parametrize("costs", [FOUR, ["census", "sad"], ["sad"], ["zncc", "nmi", "gradient-sad"]])
def test_rated_path_is_the_exact_path(costs):
    """For the learned rule base over any costs (random rule weights), the per-cost path
    equals evaluate_exact to float32 rounding, NaN where an input is NaN."""
    rng = np.random.default_rng(len(costs))
    system, _ = following.following(fuzzy.load("fusion-learned"), costs, "test")
    system = _random_weights(system, rng)
    D, N = 9, 400
    planes = [rng.random((1 if confidence.is_confidence(v.name) else D, N)).astype(np.float32)
              for v in system.inputs]
    per_region = tuple(p.shape[0] == 1 for p in planes)
    first = per_region.index(False)
    planes[first][3, 17] = np.nan
    assert rated.unsupported(system, per_region) is None
    got = rated.rate(system, planes)
    want = system.evaluate_exact(*[np.broadcast_to(p, (D, N)) for p in planes])
    assert np.isnan(got[3, 17]) and np.isnan(want[3, 17])
    # float32 sums of the abs form: ten-odd terms of a few units each
    assert np.nanmax(np.abs(got - want)) < 1e-5


@pytest.mark.parametrize("defuzz", ["wtaver", "wtsum"])
def test_rated_path_per_region_confidences(defuzz):
    """Confidences that differ per region (one row of rule constants each, a NaN one among
    them) and terms that are no partition of unity (the rules' total firing varies with the
    score): the per-cost path still equals evaluate_exact, NaN where any input is NaN."""
    rng = np.random.default_rng(7)
    system, _ = following.following(fuzzy.load("fusion-learned"), ["census", "zncc"], "test")
    system = _random_weights(system, rng)
    system.defuzz = defuzz
    census = system.inputs[[v.name for v in system.inputs].index("census")]
    census.terms[2].params = [0.2, 0.6, 0.9]            # Strong no longer meets its neighbours
    D, N = 7, 300
    planes = [rng.random((1 if confidence.is_confidence(v.name) else D, N)).astype(np.float32)
              for v in system.inputs]
    noise = [v.name for v in system.inputs].index("noise")
    planes[noise][0, 11] = np.nan
    per_region = tuple(p.shape[0] == 1 for p in planes)
    assert rated.unsupported(system, per_region) is None
    got = rated.rate(system, planes)
    want = system.evaluate_exact(*[np.broadcast_to(p, (D, N)) for p in planes])
    nan = np.isnan(want)
    nan[:, 11] = True
    assert np.array_equal(np.isnan(got), nan)
    assert np.nanmax(np.abs(got - want)) < 1e-5


def test_following_cuts_and_copies():
    base = fuzzy.load("fusion-learned")
    two, unrated = following.following(base, ["census", "sad"], "test")
    names = [v.name for v in two.inputs]
    assert unrated == ["sad"] and names == ["census", "noise", "blur", "blocking", "streak", "distinct:census", "sad"]
    # census keeps its rules, sad gets the template's, the other costs' are gone
    def count(system, name):
        i = [v.name for v in system.inputs].index(name)
        return sum(1 for r in system.rules if r.antecedent[i])
    reads = [tuple(names[i] for i, t in enumerate(r.antecedent) if t and names[i] in ("census", "sad"))
             for r in two.rules]
    assert reads.count(("census",)) == count(base, "census") > 0
    assert reads.count(("sad",)) == count(base, "COST") > 0
    assert len(reads) == count(base, "census") + count(base, "COST")
    same, none = following.following(fuzzy.load("fusion-texture"), ["census", "zncc", "texture"], "t")
    assert none == [] and same is fuzzy.load("fusion-texture")


def test_a_rule_base_without_template_takes_the_default_rating_or_says_why_not():
    """fusion-rated (zero-order Sugeno, no template): sad enters through cost-rating's rules,
    so that its fused score is the mean of fusion-rated's two ratings. fusion-texture
    (Mamdani) cannot take it: the error names the cost it would ignore."""
    system, unrated = following.following(fuzzy.load("fusion-rated"), ["census", "sad"], "t")
    assert unrated == ["sad"] and [v.name for v in system.inputs] == ["census", "sad"]
    x = np.linspace(0, 1, 11)
    c, s = np.meshgrid(x, x)
    rating = fuzzy.load("cost-rating")
    want = 0.5 * (rating.evaluate_exact(c.ravel()) + rating.evaluate_exact(s.ravel()))
    assert np.allclose(system.evaluate_exact(c.ravel(), s.ravel()), want)
    with pytest.raises(ParameterError, match="sad would be ignored"):
        following.following(fuzzy.load("fusion-texture"), ["census", "sad"], "fuser 'fuzzy'")


def test_four_costs_enter_one_fused_volume(registry):
    """census, zncc, nmi, gradient-sad and the views' confidences, fused by the learned rule
    base: in [0, 1], higher where every cost is higher (the ratings rise), NaN where a cost
    is."""
    rng = np.random.default_rng(3)
    D, H, W = 6, 20, 30
    scores = {c: Scores(rng.random((D, H, W)).astype(np.float32), np.arange(D), "pixels") for c in FOUR}
    scores["zncc"].values[2, 4, 5] = np.nan
    left = rng.random((H, W)).astype(np.float32)
    ctx = FuseContext(left, left.copy(), Support(mode="pixels", radius=1))
    fuser = registry.create("fuser", "fuzzy", {"rulebase": "fusion-learned"})
    out = fuser.fuse(scores, ctx)["score"]
    assert out.shape == (D, H, W) and np.isnan(out[2, 4, 5])
    assert np.nanmin(out) >= 0 and np.nanmax(out) <= 1
    higher = {c: Scores(np.minimum(s.values + 0.05, 1.0), s.disparities, s.mode) for c, s in scores.items()}
    up = fuser.fuse(higher, ctx)["score"]
    assert np.nanmin(up - out) >= -1e-6 and np.nanmean(up - out) > 0.01


def test_noise_confidence_reads_the_added_noise():
    """Immerkaer's estimate recovers the standard deviation of noise added to a smooth view
    (within 10 %), so that 8 steps of added noise read 1 - exp(-2) = 0.86."""
    yy, xx = np.mgrid[0:200, 0:300]
    smooth = (0.5 + 0.3 * np.sin(xx / 40.0) * np.cos(yy / 30.0)).astype(np.float32)
    noisy = smooth + np.random.default_rng(0).normal(0, 8 / 255, smooth.shape).astype(np.float32)
    assert confidence.noise_level(noisy) == pytest.approx(8 / 255, rel=0.1)
    assert confidence.view_confidence("noise", smooth, noisy) == pytest.approx(1 - np.exp(-2), abs=0.05)
    assert confidence.view_confidence("noise", smooth, smooth) == 0.0
    import cv2
    blurred = cv2.GaussianBlur(noisy, (0, 0), 2.0)
    assert confidence.view_confidence("blur", noisy, blurred) > 0.2
    assert confidence.view_confidence("blur", noisy, noisy) == 0.0


def test_blocking_confidence_reads_jpeg_blocks_and_not_noise():
    """JPEG at quality 15 of one view reads as blocking (its 8 x 8 grid's steps), added noise
    or blur of the same view does not, and a pair of equal views reads 0."""
    import cv2
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[0:240, 0:320]
    view = (0.5 + 0.25 * np.sin(xx / 9.0) * np.cos(yy / 13.0)
            + cv2.GaussianBlur(rng.random((240, 320)).astype(np.float32), (0, 0), 1.5) * 0.3)
    view = np.clip(view, 0, 1).astype(np.float32)
    ok, code = cv2.imencode(".jpg", (view * 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 15])
    jpeg = cv2.imdecode(code, cv2.IMREAD_GRAYSCALE).astype(np.float32) / 255
    noisy = np.clip(view + rng.normal(0, 8 / 255, view.shape), 0, 1).astype(np.float32)
    assert confidence.view_confidence("blocking", view, jpeg) > 0.6
    assert confidence.view_confidence("blocking", view, noisy) < 0.2
    assert confidence.view_confidence("blocking", view, cv2.GaussianBlur(view, (0, 0), 2.0)) < 0.2
    assert confidence.view_confidence("blocking", view, view) == 0.0
