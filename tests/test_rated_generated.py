"""The per-cost path of ``fuzzy.rated`` on generated rule bases of its shape: zero-order
Sugeno rules that read one score each through a piecewise-linear term, joined by the product
to confidences (the pair's own, one value for all regions, or one value per region; NOT and
hedges on them), against ``evaluate_exact``."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fusionstereo.fuzzy import FuzzySystem, Rule, Term, Variable, rated

D, N = 5, 240


# the corners terms are drawn on: a few inside the range (so that the kernel's widths, and
# so its compiled forms, stay few) and some outside it
CORNERS = (-0.3, -0.05, 0.1, 0.35, 0.6, 0.85, 1.05, 1.3)


def _term(draw, name):
    kind = draw(st.sampled_from(["trimf", "trapmf", "linsmf", "linzmf"]))
    size = {"trimf": 3, "trapmf": 4}.get(kind, 2)
    at = sorted(draw(st.lists(st.sampled_from(CORNERS), min_size=size, max_size=size,
                              unique=True)))
    return Term(name, kind, at)


@st.composite
def rule_bases(draw):
    """(system, per_region, which confidences are the pair's): one or three scores of 1 to 3
    terms, 0 to 3 confidences of 2 terms, each the pair's or per region, and 2 to 14 rules."""
    n_scores = draw(st.sampled_from([1, 3]))
    n_conf = draw(st.integers(0, 3))
    scores = [Variable(f"cost{i}", (0.0, 1.0), [_term(draw, f"t{k}")
                                                for k in range(draw(st.integers(1, 3)))])
              for i in range(n_scores)]
    confs = [Variable(f"conf{i}", (0.0, 1.0), [Term("Low", "linzmf", [0.2, 0.6]),
                                              Term("High", "trapmf", [0.1, 0.5, 0.8, 1.1])])
             for i in range(n_conf)]
    values = draw(st.lists(st.floats(-1.0, 2.0), min_size=1, max_size=5))
    output = Variable("score", (-1.0, 2.0), [Term(f"o{k}", "constant", [v])
                                             for k, v in enumerate(values)])
    inputs = scores + confs
    rules = []
    for _ in range(draw(st.integers(2, 14))):
        ante = [0] * len(inputs)
        hedges = [1.0] * (len(inputs) + 1)
        i = draw(st.integers(-1, n_scores - 1))          # -1: a rule on confidences alone
        if i >= 0:
            ante[i] = draw(st.integers(1, len(scores[i].terms)))
        for c in range(n_conf):
            pick = draw(st.sampled_from([0, 1, 2, -1, -2]))
            ante[n_scores + c] = pick
            if pick:
                hedges[n_scores + c] = draw(st.sampled_from([1.0, 2.0, 0.5]))
        if not any(ante):
            ante[0] = 1
        rules.append(Rule(ante, [draw(st.integers(1, len(values)))],
                          weight=draw(st.floats(0.05, 1.0)), hedges=hedges))
    system = FuzzySystem("generated", inputs, [output], rules, kind="sugeno", and_method="prod",
                         defuzz=draw(st.sampled_from(["wtaver", "wtsum"])), no_fire="midpoint")
    per_region = tuple([False] * n_scores + [True] * n_conf)
    pair = draw(st.lists(st.booleans(), min_size=n_conf, max_size=n_conf))
    return system, per_region, pair


@settings(max_examples=40, deadline=None)
@given(case=rule_bases(), seed=st.integers(0, 2 ** 16))
def test_generated_rule_bases_rate_as_the_exact_path(case, seed):
    """Any weights, terms, number of costs and confidences, the pair's or per region: the
    same numbers as evaluate_exact (float32 rounding of sums of a few units), NaN where an
    input is NaN."""
    system, per_region, pair = case
    assert rated.unsupported(system, per_region) is None
    rng = np.random.default_rng(seed)
    planes = []
    for i, r in enumerate(per_region):
        if not r:
            p = rng.uniform(-0.1, 1.1, (D, N)).astype(np.float32)  # out of range: clipped
            p[rng.integers(D), rng.integers(N)] = np.nan
        elif pair[i - per_region.index(True)]:
            p = np.full((1, N), rng.random(), np.float32)
        else:
            p = rng.random((1, N)).astype(np.float32)
            p[0, rng.integers(N)] = np.nan
        planes.append(p)
    got = rated.rate(system, planes)
    want = system.evaluate_exact(*[np.broadcast_to(p, (D, N)) for p in planes])
    want = want[0] if isinstance(want, tuple) else want
    assert np.array_equal(np.isnan(got), np.isnan(want))
    scale = max(1.0, float(np.nanmax(np.abs(want), initial=0.0)))
    # where the rules' total firing nearly vanishes the ratio magnifies rounding: compare
    # where it is at least a thousandth of the rules' weights
    firing = system.firing(system.prepare([np.broadcast_to(p, (D, N)).ravel() for p in planes])[0])
    fired = (firing.sum(axis=0) > 1e-3).reshape(D, N)
    assert np.nanmax(np.abs(got - want)[fired], initial=0.0) <= 2e-5 * scale


def test_a_score_term_that_jumps_is_left_to_the_tables():
    """A linzmf whose corners meet steps from 1 to 0: the knots' linear pieces would smooth it
    over, so the per-cost path declines it (the fuser's tables or exact path serve)."""
    step = Variable("cost0", (0.0, 1.0), [Term("Low", "linzmf", [0.4, 0.4 + 1e-4])])
    out = Variable("score", (0.0, 1.0), [Term("o", "constant", [1.0])])
    system = FuzzySystem("step", [step], [out], [Rule([1], [1])], kind="sugeno",
                         and_method="prod", defuzz="wtsum")
    assert "jumps" in rated.unsupported(system, (False,))
    step.terms[0].params = [0.4, 0.5]
    assert rated.unsupported(system, (False,)) is None
