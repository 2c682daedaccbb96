"""The paper's statistics, made safe for small and degenerate samples.

Puente-Castro et al. test each distribution of best total actions for normality (Shapiro-Wilk),
compare the distributions of one map and swarm size with Kruskal-Wallis, then compare pairs with
Tukey's HSD, all at alpha = 0.1. Five seeds per distribution make degenerate samples common (a
seed that never covered the map drops out; every seed can land on the same count), and scipy
answers those with warnings, NaN or exceptions. Each function here returns a :class:`TestResult`
instead: the statistic and p-value, or ``None`` for both with a one-line ``note`` saying why the
test does not apply.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations

ALPHA = 0.1  # the paper's significance level

Values = Sequence[float]


@dataclass(frozen=True)
class TestResult:
    """One test's outcome; ``statistic`` and ``p_value`` are None when ``note`` says n/a."""

    statistic: float | None
    p_value: float | None
    note: str = ""

    def significant(self, alpha: float = ALPHA) -> bool | None:
        """``p < alpha``, or None where the test did not apply."""
        return None if self.p_value is None else self.p_value < alpha


def _scipy_stats():
    # scipy.stats takes about a second to import; the report's modules import this one for ALPHA
    # and TestResult, so it loads only when a test actually runs (``--help`` stays instant)
    from scipy import stats

    return stats


def _na(note: str) -> TestResult:
    return TestResult(None, None, f"n/a: {note}")


def _all_equal(values: Values) -> bool:
    return len(set(values)) <= 1


def _finite(result: TestResult, what: str) -> TestResult:
    # scipy can still return NaN on inputs the checks above let through; never report a NaN
    if any(v is None or not math.isfinite(v) for v in (result.statistic, result.p_value)):
        return _na(f"{what} is undefined for these values")
    return result


def shapiro_wilk(values: Values) -> TestResult:
    """Shapiro-Wilk normality test of one distribution (n >= 3, not all equal)."""
    values = [float(v) for v in values]
    if len(values) < 3:
        return _na(f"needs at least 3 values, got {len(values)}")
    if _all_equal(values):
        return _na("all values are equal")
    sps = _scipy_stats()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the small-sample accuracy warning; n is reported beside it
        res = sps.shapiro(values)
    return _finite(TestResult(float(res.statistic), float(res.pvalue)), "the W statistic")


def kruskal_wallis(groups: Mapping[str, Values]) -> TestResult:
    """Kruskal-Wallis H test across the non-empty groups (at least 2, not all values equal)."""
    samples = {name: [float(v) for v in vals] for name, vals in groups.items() if len(vals) > 0}
    if len(samples) < 2:
        return _na(f"needs at least 2 non-empty groups, got {len(samples)}")
    if _all_equal([v for vals in samples.values() for v in vals]):
        return _na("all values are equal")
    sps = _scipy_stats()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = sps.kruskal(*samples.values())
    return _finite(TestResult(float(res.statistic), float(res.pvalue)), "the H statistic")


def tukey_hsd(groups: Mapping[str, Values]) -> dict[tuple[str, str], TestResult]:
    """Tukey's HSD for every pair of groups, in the order of ``groups``.

    The statistic of pair ``(a, b)`` is ``mean(a) - mean(b)``. Groups with fewer than 2 values
    have no variance estimate and take no part; their pairs are n/a, as are all pairs when fewer
    than 2 groups remain or when every remaining group is constant (zero pooled variance).
    """
    names = list(groups)
    usable = {n: [float(v) for v in groups[n]] for n in names if len(groups[n]) >= 2}
    out: dict[tuple[str, str], TestResult] = {}
    pooled_zero = bool(usable) and all(_all_equal(v) for v in usable.values())
    result = None
    if len(usable) >= 2 and not pooled_zero:
        sps = _scipy_stats()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = sps.tukey_hsd(*usable.values())
    order = list(usable)
    for a, b in combinations(names, 2):
        if a not in usable or b not in usable:
            small = [n for n in (a, b) if n not in usable]
            out[(a, b)] = _na(f"fewer than 2 values in {' and '.join(small)}")
        elif result is None:
            why = "every group's values are constant" if pooled_zero else "needs at least 2 groups"
            out[(a, b)] = _na(why)
        else:
            i, j = order.index(a), order.index(b)
            out[(a, b)] = _finite(
                TestResult(float(result.statistic[i, j]), float(result.pvalue[i, j])), "Tukey's statistic"
            )
    return out


# ---------------------------------------------------------------------------- from summary statistics
# The paper publishes mean ± std over 5 seeds and nothing else, so its side of any comparison can
# only be tested from those summary statistics; the reproduction's side goes through the same
# functions (from its seeds' mean, sample std and n) so that both sides are tested alike.


def welch_from_stats(mean_a: float, std_a: float | None, n_a: int, mean_b: float, std_b: float | None, n_b: int):
    """Welch's two-sided t-test of ``a`` against ``b`` from means, sample stds and sizes.

    The statistic is positive when ``mean_a > mean_b``. Needs n >= 2 and a known std on both
    sides and not both stds zero.
    """
    if n_a < 2 or n_b < 2 or std_a is None or std_b is None:
        return _na(f"needs at least 2 values on each side, got {n_a} and {n_b}")
    if std_a == 0 and std_b == 0:
        return _na("both standard deviations are zero")
    sps = _scipy_stats()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = sps.ttest_ind_from_stats(mean_a, std_a, n_a, mean_b, std_b, n_b, equal_var=False)
    return _finite(TestResult(float(res.statistic), float(res.pvalue)), "Welch's t")


def variance_ratio_from_stats(std_a: float | None, n_a: int, std_b: float | None, n_b: int) -> TestResult:
    """The two-sided F-test of equal variances: statistic ``std_a² / std_b²`` on (n_a - 1, n_b - 1)
    degrees of freedom; p is twice the smaller tail."""
    if n_a < 2 or n_b < 2 or std_a is None or std_b is None:
        return _na(f"needs at least 2 values on each side, got {n_a} and {n_b}")
    if std_b == 0:
        return _na("the second standard deviation is zero")
    sps = _scipy_stats()
    f = (std_a / std_b) ** 2
    p = min(1.0, 2 * min(float(sps.f.sf(f, n_a - 1, n_b - 1)), float(sps.f.cdf(f, n_a - 1, n_b - 1))))
    return _finite(TestResult(float(f), p), "the variance ratio")


def spearman(a: Values, b: Values) -> TestResult:
    """Spearman's rank correlation of paired values (n >= 3, neither side constant)."""
    a, b = [float(v) for v in a], [float(v) for v in b]
    if len(a) != len(b):
        raise ValueError("spearman needs paired values")
    if len(a) < 3:
        return _na(f"needs at least 3 pairs, got {len(a)}")
    if _all_equal(a) or _all_equal(b):
        return _na("one side is constant")
    sps = _scipy_stats()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = sps.spearmanr(a, b)
    return _finite(TestResult(float(res.statistic), float(res.pvalue)), "Spearman's rho")


def sign_test(k: int, n: int) -> TestResult:
    """One-sided binomial sign test: are ``k`` successes of ``n`` more than chance (p = 1/2)?
    The statistic is ``k / n``."""
    if n < 1:
        return _na("no comparisons")
    sps = _scipy_stats()
    return TestResult(k / n, float(sps.binomtest(k, n, 0.5, alternative="greater").pvalue))
