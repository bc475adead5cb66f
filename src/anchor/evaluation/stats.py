"""Intervals and tests for the report, from :mod:`scipy.stats`: Wilson, Student t, exact McNemar.

All are closed-form, so a report is a pure function of its traces (no resampling seed).

* Proportions (SR, SSR, RR): the Wilson score interval
  (``scipy.stats.binomtest(k, n).proportion_ci(method="wilson")``), which stays inside [0, 1]
  and behaves at p = 0 or 1 and small n, where the normal (Wald) interval collapses.
* Means (steps, time): ``mean ± t_{n-1, 1-α/2} s / sqrt(n)`` with the sample standard deviation s;
  undefined (nan bounds) for n < 2; the report clips the lower end at 0 (counts and durations).
* Paired success/failure of two methods on the same episodes: the exact McNemar test, a
  two-sided binomial test of the discordant pairs against p = 1/2
  (``scipy.stats.binomtest(b, b + c, 0.5)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as _scipy_stats

from anchor.errors import AnchorValueError

__all__ = [
    "MeanEstimate",
    "PairedComparison",
    "Proportion",
    "mcnemar_exact",
    "mean_interval",
    "wilson_interval",
]


def _check_confidence(confidence: float) -> float:
    if not (math.isfinite(confidence) and 0.0 < confidence < 1.0):
        raise AnchorValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    return confidence


@dataclass(frozen=True, slots=True)
class Proportion:
    """A proportion k / n with its Wilson interval."""

    successes: int
    """k."""
    trials: int
    """n (0 when the quantity was never observed)."""
    rate: float | None
    """k / n, ``None`` when n = 0."""
    low: float
    """Lower bound of the interval (0 when n = 0)."""
    high: float
    """Upper bound of the interval (1 when n = 0)."""
    confidence: float = 0.95
    """Nominal coverage."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return {
            "k": self.successes,
            "n": self.trials,
            "rate": self.rate,
            "ci": [self.low, self.high],
            "confidence": self.confidence,
            "method": "wilson",
        }


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> Proportion:
    """The Wilson score interval of ``successes`` out of ``trials``.

    Raises:
        AnchorValueError: Negative counts, ``successes > trials`` or a confidence outside (0, 1).
    """
    k, n = int(successes), int(trials)
    if n < 0 or k < 0 or k > n:
        raise AnchorValueError(f"need 0 <= successes <= trials, got {successes}/{trials}")
    confidence = _check_confidence(confidence)
    if n == 0:
        return Proportion(0, 0, None, 0.0, 1.0, confidence)
    ci = _scipy_stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    p = k / n
    low = 0.0 if k == 0 else max(0.0, float(ci.low))
    high = 1.0 if k == n else min(1.0, float(ci.high))
    return Proportion(k, n, p, low, high, confidence)


@dataclass(frozen=True, slots=True)
class MeanEstimate:
    """A sample mean with its Student-t interval."""

    n: int
    """Sample size."""
    mean: float
    """Sample mean (nan when n = 0)."""
    std: float
    """Sample standard deviation, ddof = 1 (nan when n < 2)."""
    low: float
    """Lower bound (nan when n < 2)."""
    high: float
    """Upper bound (nan when n < 2)."""
    confidence: float = 0.95
    """Nominal coverage."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (nan written as ``None``)."""

        def clean(v: float) -> float | None:
            return None if math.isnan(v) else v

        return {
            "n": self.n,
            "mean": clean(self.mean),
            "std": clean(self.std),
            "ci": [clean(self.low), clean(self.high)],
            "confidence": self.confidence,
            "method": "student_t",
        }


def mean_interval(
    values: Sequence[float], confidence: float = 0.95, *, lower_bound: float | None = None
) -> MeanEstimate:
    """The mean of ``values`` with a two-sided Student-t interval.

    Args:
        values: The sample.
        confidence: Nominal coverage in (0, 1).
        lower_bound: Clip the interval's lower end here (e.g. 0 for counts and durations).

    Raises:
        AnchorValueError: Non-finite values or a confidence outside (0, 1).
    """
    confidence = _check_confidence(confidence)
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(arr)):
        raise AnchorValueError(f"mean_interval needs finite values, got {arr[~np.isfinite(arr)]}")
    n = int(arr.size)
    nan = float("nan")
    if n == 0:
        return MeanEstimate(0, nan, nan, nan, nan, confidence)
    mean = float(arr.mean())
    if n < 2:
        return MeanEstimate(1, mean, nan, nan, nan, confidence)
    std = float(arr.std(ddof=1))
    t = float(_scipy_stats.t.ppf(0.5 + confidence / 2.0, df=n - 1))
    half = t * std / math.sqrt(n)
    low = mean - half if lower_bound is None else max(lower_bound, mean - half)
    return MeanEstimate(n, mean, std, low, mean + half, confidence)


@dataclass(frozen=True, slots=True)
class PairedComparison:
    """Two methods' success on the same episodes, with the exact McNemar test."""

    pairs: int
    """Episodes both methods ran."""
    both: int
    """Pairs both succeeded in."""
    only_a: int
    """Discordant pairs: only method A succeeded (b)."""
    only_b: int
    """Discordant pairs: only method B succeeded (c)."""
    neither: int
    """Pairs neither succeeded in."""
    p_value: float | None
    """Two-sided exact McNemar p-value; ``None`` without discordant pairs (nothing to test)."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return {
            "pairs": self.pairs,
            "both": self.both,
            "only_a": self.only_a,
            "only_b": self.only_b,
            "neither": self.neither,
            "p_value": self.p_value,
            "test": "exact McNemar (two-sided binomial test of discordant pairs, p = 1/2)",
        }


def mcnemar_exact(a: Sequence[bool], b: Sequence[bool]) -> PairedComparison:
    """Exact McNemar test of paired outcomes ``a[i]``, ``b[i]`` (same episode ``i``).

    Raises:
        AnchorValueError: Sequences of different lengths.
    """
    if len(a) != len(b):
        raise AnchorValueError(f"paired outcomes need equal lengths, got {len(a)} and {len(b)}")
    pairs = list(zip((bool(x) for x in a), (bool(y) for y in b), strict=True))
    only_a = sum(1 for x, y in pairs if x and not y)
    only_b = sum(1 for x, y in pairs if y and not x)
    both = sum(1 for x, y in pairs if x and y)
    discordant = only_a + only_b
    p = None
    if discordant:
        p = float(_scipy_stats.binomtest(only_a, discordant, 0.5).pvalue)
    return PairedComparison(len(pairs), both, only_a, only_b, len(pairs) - both - discordant, p)
