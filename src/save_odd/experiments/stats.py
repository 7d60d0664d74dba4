"""Statistics over replicates: means with Student-t intervals and a paired test."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from save_odd.errors import OptionError

__all__ = ["Interval", "PairedTest", "mean_interval", "paired_test"]


@dataclass(frozen=True)
class Interval:
    """A mean over replicates with its two-sided confidence interval.

    Attributes:
        value: The mean.
        low: Lower end (None with fewer than two replicates).
        high: Upper end (None with fewer than two replicates).
        n: Replicates.
        sd: Sample standard deviation (None with fewer than two replicates).
    """

    value: float
    low: float | None
    high: float | None
    n: int
    sd: float | None

    @property
    def ci(self) -> list[float] | None:
        """``[low, high]``, or None when it is undefined."""
        return None if self.low is None or self.high is None else [self.low, self.high]


@dataclass(frozen=True)
class PairedTest:
    """A paired comparison of two arms over the same replicates (``b - a``).

    Attributes:
        difference: Mean paired difference, with its t interval.
        p_value: Two-sided paired t-test (None with fewer than two pairs).
        wilcoxon_p: Two-sided Wilcoxon signed-rank test, a check that does not assume
            normal differences (None when every difference is zero or too few pairs).
    """

    difference: Interval
    p_value: float | None
    wilcoxon_p: float | None


def mean_interval(values: Sequence[float], confidence: float = 0.95) -> Interval:
    """The mean of ``values`` with its Student-t interval.

    The replicates are independent and identically distributed; each value is already a
    mean over many ship-episodes, so it is close to normal, and the variance is estimated
    from the replicates themselves: hence t with ``n - 1`` degrees of freedom.

    >>> i = mean_interval([1.0, 2.0, 3.0])
    >>> i.value, round(i.low, 4), round(i.high, 4)
    (2.0, -0.4841, 4.4841)
    >>> mean_interval([5.0]).ci is None
    True
    """
    from scipy import stats

    n = len(values)
    if n == 0:
        return Interval(math.nan, None, None, 0, None)
    mean = math.fsum(values) / n
    if n < 2:
        return Interval(mean, None, None, n, None)
    sd = math.sqrt(math.fsum((v - mean) ** 2 for v in values) / (n - 1))
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * sd / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n, sd)


def paired_test(a: Sequence[float], b: Sequence[float], confidence: float = 0.95) -> PairedTest:
    """``b - a`` paired by replicate: its mean and t interval, a paired t-test and Wilcoxon.

    With identical differences (zero spread) the t-test is undefined; the p-value is then 1
    when they are all zero and 0 otherwise.

    Raises:
        OptionError: ``a`` and ``b`` differ in length.

    >>> t = paired_test([1.0, 2.0, 3.0, 4.0], [0.0, 1.5, 2.0, 3.5])
    >>> round(t.difference.value, 3), round(t.p_value, 4)
    (-0.75, 0.0138)
    """
    from scipy import stats

    if len(a) != len(b):
        raise OptionError(f"paired samples differ in length: {len(a)} and {len(b)}")
    diffs = [y - x for x, y in zip(a, b, strict=True)]
    diff = mean_interval(diffs, confidence)
    if len(diffs) < 2:
        return PairedTest(diff, None, None)
    if diff.sd == 0:
        p: float | None = 1.0 if diff.value == 0 else 0.0
    else:
        p = float(stats.ttest_rel(b, a).pvalue)
    w: float | None = None
    if any(d != 0 for d in diffs):
        w = float(stats.wilcoxon(diffs, zero_method="wilcox").pvalue)
    return PairedTest(diff, p, w)
