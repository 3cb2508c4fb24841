"""The intervals of a campaign's tables: an estimate with its 95 % interval, from scipy.

- **Proportions** (success, detection, restricted-zone violation, FRR, reject
  rate): the Wilson score interval of k successes in n trials,
  ``scipy.stats.binomtest(k, n).proportion_ci(0.95, method="wilson")``. It is
  asymmetric and stays inside [0, 1], so tables print it as
  ``0.44 [0.32, 0.50]``, never as ± a half-width.
- **Means** of counts and times (fallbacks per rollout, ms per step, seconds
  per rollout): Student's t interval with n − 1 degrees of freedom around the
  sample mean, scale the standard error (sample standard deviation, ddof = 1,
  over √n), ``scipy.stats.t.interval``. Symmetric, printed ``5.43 ± 1.21``.
  One value, or values all equal, give a zero-width interval (not NaN): there
  is no spread to estimate.

Nothing is resampled, so a report is a function of its records alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from scipy import stats

from rtaa.errors import ConfigError

__all__ = ["CONFIDENCE", "Estimate", "mean_interval", "proportion"]

CONFIDENCE = 0.95
"""The confidence level of every interval."""

EMPTY = "—"
"""How a table prints an estimate over no data."""


@dataclass(frozen=True)
class Estimate:
    """A value with its 95 % interval, over `n` observations (n = 0: no estimate)."""

    value: float | None
    """The point estimate: k / n for a proportion, the sample mean for a mean; None: n = 0."""
    low: float | None
    """The interval's lower end (None when n = 0)."""
    high: float | None
    """The interval's upper end (None when n = 0)."""
    n: int
    """Trials of a proportion, or values of a mean."""
    interval: Literal["wilson", "t"]
    """Which interval: Wilson score (proportions) or Student's t (means)."""
    k: int | None = None
    """The successes of a proportion; None for a mean."""

    def text(self, digits: int = 2) -> str:
        """As a table prints it: ``0.44 [0.32, 0.50]`` (Wilson), ``5.43 ± 1.21`` (t), ``—``."""
        if self.value is None or self.low is None or self.high is None:
            return EMPTY
        f = f"{{:.{digits}f}}"
        if self.interval == "wilson":
            return f"{f.format(self.value)} [{f.format(self.low)}, {f.format(self.high)}]"
        return f"{f.format(self.value)} ± {f.format(self.high - self.value)}"


def proportion(k: int, n: int) -> Estimate:
    """k / n with its Wilson interval; an empty estimate when n = 0 (`ConfigError` unless
    0 ≤ k ≤ n)."""
    if not 0 <= k <= n:
        raise ConfigError(f"a proportion needs 0 ≤ k ≤ n, found k={k}, n={n}")
    if n == 0:
        return Estimate(None, None, None, 0, "wilson", 0)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=CONFIDENCE, method="wilson")
    return Estimate(k / n, float(ci.low), float(ci.high), n, "wilson", k)


def mean_interval(values: Sequence[float]) -> Estimate:
    """The mean of `values` with its t interval; zero width for one value or no spread,
    empty for none."""
    n = len(values)
    if n == 0:
        return Estimate(None, None, None, 0, "t")
    mean = math.fsum(values) / n
    if n == 1 or min(values) == max(values):
        return Estimate(mean, mean, mean, n, "t")
    sem = float(stats.sem(values))  # ddof=1
    low, high = stats.t.interval(CONFIDENCE, n - 1, loc=mean, scale=sem)
    return Estimate(mean, float(low), float(high), n, "t")
