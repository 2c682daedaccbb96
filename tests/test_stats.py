"""The paper's tests on small and degenerate samples: numbers where scipy has them, n/a otherwise."""

import math

import pytest
from scipy import stats as sps

from uavswarm.analysis.stats import ALPHA, kruskal_wallis, shapiro_wilk, tukey_hsd


def test_shapiro_matches_scipy_and_refuses_degenerate_samples():
    values = [40, 44, 41, 52, 47]
    res = shapiro_wilk(values)
    ref = sps.shapiro(values)
    assert res.statistic == pytest.approx(ref.statistic, abs=1e-12) and res.p_value == pytest.approx(ref.pvalue)
    assert res.significant() == (ref.pvalue < ALPHA) and res.note == ""
    for bad, why in (([1, 2], "at least 3 values"), ([], "at least 3 values"), ([5, 5, 5, 5], "all values are equal")):
        r = shapiro_wilk(bad)
        assert r.statistic is None and r.p_value is None and r.significant() is None
        assert r.note.startswith("n/a:") and why in r.note


def kruskal_by_formula(groups):
    """H with the tie correction, from midranks (Kruskal & Wallis 1952)."""
    pooled = sorted(v for g in groups for v in g)
    N = len(pooled)
    rank = {}
    for v in set(pooled):
        first = pooled.index(v) + 1
        count = pooled.count(v)
        rank[v] = first + (count - 1) / 2
    h = 12 / (N * (N + 1)) * sum(sum(rank[v] for v in g) ** 2 / len(g) for g in groups) - 3 * (N + 1)
    ties = sum(pooled.count(v) ** 3 - pooled.count(v) for v in set(pooled))
    return h / (1 - ties / (N**3 - N))


def test_kruskal_matches_the_formula_and_drops_empty_groups():
    groups = {"a": [40, 44, 41, 52, 47], "b": [60, 58, 65, 61], "c": [55, 55, 55, 55, 55], "d": []}
    res = kruskal_wallis(groups)
    h = kruskal_by_formula([g for g in groups.values() if g])
    assert res.statistic == pytest.approx(h, rel=1e-12)
    assert res.p_value == pytest.approx(sps.chi2.sf(h, df=2), rel=1e-9)
    assert kruskal_wallis({"a": [1, 2, 3], "b": []}).note == "n/a: needs at least 2 non-empty groups, got 1"
    assert kruskal_wallis({"a": [7, 7], "b": [7]}).note == "n/a: all values are equal"


def test_tukey_pairs_match_scipy_and_small_groups_are_na():
    groups = {"a": [40, 44, 41, 52, 47], "b": [60, 58, 65, 61], "c": [39], "d": [70, 75, 71, 80, 68]}
    res = tukey_hsd(groups)
    assert list(res) == [("a", "b"), ("a", "c"), ("a", "d"), ("b", "c"), ("b", "d"), ("c", "d")]
    ref = sps.tukey_hsd(groups["a"], groups["b"], groups["d"])
    for (a, b), (i, j) in {("a", "b"): (0, 1), ("a", "d"): (0, 2), ("b", "d"): (1, 2)}.items():
        assert res[(a, b)].statistic == pytest.approx(ref.statistic[i, j])
        assert res[(a, b)].p_value == pytest.approx(ref.pvalue[i, j])
    assert res[("a", "b")].statistic == pytest.approx(sum(groups["a"]) / 5 - sum(groups["b"]) / 4)
    for pair in (("a", "c"), ("b", "c"), ("c", "d")):
        assert res[pair].p_value is None and "fewer than 2 values in c" in res[pair].note
    constant = tukey_hsd({"a": [3, 3], "b": [5, 5]})
    assert constant[("a", "b")].note == "n/a: every group's values are constant"
    lone = tukey_hsd({"a": [3, 4], "b": [5]})
    assert lone[("a", "b")].p_value is None


def test_no_nan_ever_escapes():
    for res in [
        shapiro_wilk([1, 1, 2]),
        kruskal_wallis({"a": [1], "b": [2]}),
        *tukey_hsd({"a": [1, 1], "b": [1, 2]}).values(),
    ]:
        for v in (res.statistic, res.p_value):
            assert v is None or math.isfinite(v)
