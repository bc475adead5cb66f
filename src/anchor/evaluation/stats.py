"""Confidence intervals for the report: Wilson for proportions, Student t for means.

Both are closed-form, so a report is a pure function of its traces (no resampling seed).

* Proportions (SR, SSR, RR): the Wilson score interval,
  ``(p + z²/2n ± z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)``, which stays inside [0, 1] and behaves at
  p = 0 or 1 and small n, where the normal (Wald) interval collapses.
* Means (steps, time): ``mean ± t_{n-1, 1-α/2} s / sqrt(n)`` with the sample standard deviation s;
  undefined (nan bounds) for n < 2; the report clips the lower end at 0 (counts and durations).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as _scipy_stats

from anchor.errors import AnchorValueError

__all__ = ["MeanEstimate", "Proportion", "mean_interval", "wilson_interval"]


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
    z = float(_scipy_stats.norm.ppf(0.5 + confidence / 2.0))
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denom
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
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
