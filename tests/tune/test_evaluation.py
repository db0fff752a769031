""":func:`jaxnav.tune.evaluation.paired`: the mission-by-mission comparison of two
weight settings, against the exact binomial sum and hand-built cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxnav.tune.evaluation import paired


def _exact_two_sided(k: int, n: int) -> float:
    """McNemar's exact p from the binomial pmf at 1/2: the mass of every outcome
    no more likely than ``k`` (the definition, summed by hand)."""
    pmf = [math.comb(n, i) / 2**n for i in range(n + 1)]
    return min(1.0, sum(p for p in pmf if p <= pmf[k] * (1 + 1e-9)))


def _outcomes(only_a, only_b, both, neither, seed=0):
    rng = np.random.default_rng(seed)
    sa = np.array([1] * only_a + [0] * only_b + [1] * both + [0] * neither, bool)
    sb = np.array([0] * only_a + [1] * only_b + [1] * both + [0] * neither, bool)
    order = rng.permutation(len(sa))
    t = rng.uniform(20.0, 90.0, len(sa))
    return sa[order], t[order], sb[order], t[order] * rng.uniform(0.8, 1.2, len(sa))


@pytest.mark.parametrize(
    "only_a,only_b", [(0, 0), (1, 0), (3, 1), (2, 9), (10, 10), (0, 7), (25, 12)]
)
def test_discordant_counts_and_mcnemar_p_match_the_binomial_sum(only_a, only_b):
    sa, ta, sb, tb = _outcomes(only_a, only_b, both=40, neither=5)
    r = paired(sa, ta, sb, tb)
    assert (r["only_a"], r["only_b"], r["common"], r["missions"]) == (
        only_a, only_b, 40, only_a + only_b + 45,
    )  # fmt: skip
    n = only_a + only_b
    want = _exact_two_sided(only_a, n) if n else 1.0
    assert r["mcnemar_p"] == pytest.approx(want, rel=1e-9)
    assert r["success_diff"] == pytest.approx((only_a - only_b) / r["missions"])


def test_swapping_the_settings_swaps_the_counts_and_inverts_the_ratio():
    sa, ta, sb, tb = _outcomes(4, 9, both=60, neither=3, seed=1)
    ab, ba = paired(sa, ta, sb, tb), paired(sb, tb, sa, ta)
    assert (ab["only_a"], ab["only_b"]) == (ba["only_b"], ba["only_a"])
    assert ab["mcnemar_p"] == pytest.approx(ba["mcnemar_p"])
    assert ab["time_ratio"] == pytest.approx(1.0 / ba["time_ratio"])


def test_time_ratio_is_over_the_common_successes_and_its_interval_covers_it():
    sa, ta, sb, tb = _outcomes(5, 5, both=80, neither=10, seed=2)
    both = sa & sb
    tb = np.where(both, tb, 1e6)  # a time outside the common successes is not read
    r = paired(sa, ta, sb, tb)
    assert r["time_a"] == pytest.approx(ta[both].mean())
    assert r["time_b"] == pytest.approx(tb[both].mean())
    assert r["time_ratio"] == pytest.approx(ta[both].mean() / tb[both].mean())
    lo, hi = r["time_ratio_ci95"]
    assert lo < r["time_ratio"] < hi
    assert paired(sa, ta, sb, tb) == r  # the same inputs give the same interval


def test_a_uniform_speed_up_has_a_point_interval_and_the_interval_narrows():
    sa, ta, sb, _ = _outcomes(0, 0, both=50, neither=0, seed=3)
    r = paired(sa, 0.9 * ta, sb, ta)
    assert r["time_ratio"] == pytest.approx(0.9)
    assert r["time_ratio_ci95"] == pytest.approx([0.9, 0.9])
    widths = []
    for m in (20, 2000):
        sa, ta, sb, tb = _outcomes(0, 0, both=m, neither=0, seed=4)
        lo, hi = paired(sa, ta, sb, tb)["time_ratio_ci95"]
        widths.append(hi - lo)
    assert widths[1] < widths[0] / 5  # ~ 1/sqrt(100) of it


def test_identical_settings_and_no_common_success():
    sa, ta, _, _ = _outcomes(0, 0, both=30, neither=6, seed=5)
    r = paired(sa, ta, sa, ta)
    assert (r["only_a"], r["only_b"], r["mcnemar_p"]) == (0, 0, 1.0)
    assert r["time_ratio"] == 1.0 and r["time_ratio_ci95"] == [1.0, 1.0]
    none = paired([True, False], [10.0, 0.0], [False, True], [0.0, 12.0])
    assert none["common"] == 0 and none["time_ratio"] is None
    assert none["time_ratio_ci95"] is None and none["mcnemar_p"] == 1.0
