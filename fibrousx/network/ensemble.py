"""Statistical error bars of network measures: seeds and windows (issue 13 §2).

Each seed draws an independent random network (App. A), so the values
x₁ … x_n of a measure over the seeds of one window are independent samples
of its distribution at that window size.  :class:`Statistic` gives their
mean x̄, its standard error s/√n (s the sample standard deviation, n − 1
in its denominator) and, as the error bar, the half-width of the 95 %
confidence interval of the mean, t · s/√n with Student's coverage factor
t = t₀.₉₇₅(n − 1) (12.7, 4.30, 3.18, 2.78, 2.57 for n = 2 … 6): a normal
interval would assume the standard deviation known, and 3–6 seeds estimate
it poorly.  Not a bootstrap interval: with so few seeds the bootstrap
distribution of the mean has a handful of distinct values and its
percentile interval undercovers (it behaves like a normal interval with n
in place of n − 1 in s).

A measure that changes with the window beyond that scatter describes the
window, not the gel: :class:`Windows` holds the statistic at each window
size, takes the claim's value and error bar from the largest window, and
compares its mean with the smallest window's (Welch's two-sample interval:
the difference ± t₀.₉₇₅(ν) · √(SE₁² + SE₂²), ν by Welch–Satterthwaite).
A difference outside that interval marks the windows as not
representative (``representative`` False): a systematic error the seeds'
error bar does not contain, reported beside it, not folded into it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence

import numpy as np

#: The confidence of the error bars (two-sided).
CONFIDENCE = 0.95


def coverage(dof: float) -> float:
    """Student's t quantile (1 + :data:`CONFIDENCE`)/2 at ``dof`` degrees of freedom."""
    from scipy.stats import t

    return float(t.ppf(0.5 + CONFIDENCE / 2, dof))


def _number(x) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


@dataclasses.dataclass
class Statistic:
    """A measure over the seeds of one window (module docstring)."""

    values: list[float | None]      # by seed, in the order of the seeds (None: undefined for that seed)
    n: int                          # the seeds with a value
    mean: float | None
    standard_error: float | None    # s/√n (None for n < 2)
    coverage: float | None          # t₀.₉₇₅(n − 1)
    error: float | None             # coverage × standard error: half-width of the 95 % interval of the mean

    @classmethod
    def of(cls, values: Iterable[float | None]) -> Statistic:
        """The statistic of ``values`` (None or NaN: a seed where the
        measure is undefined, e.g. a curve that never reaches a level)."""
        values = [_number(v) for v in values]
        x = np.array([v for v in values if v is not None])
        if len(x) < 2:
            return cls(values, len(x), float(x[0]) if len(x) else None, None, None, None)
        se = float(np.std(x, ddof=1) / math.sqrt(len(x)))
        k = coverage(len(x) - 1)
        return cls(values, len(x), float(np.mean(x)), se, k, k * se)


@dataclasses.dataclass
class Windows:
    """A measure at each window size: the claim's value and error bar from
    the largest window's seeds, and the window trend beside them."""

    windows: dict[str, Statistic]   # by window size (µm, "%g"), smallest first
    mean: float | None              # of the largest window
    standard_error: float | None
    n: int
    error: float | None             # the largest window's 95 % half-width (Statistic.error)
    trend: float | None             # mean at the largest window − mean at the smallest
    trend_error: float | None       # 95 % half-width of that difference (Welch)
    representative: bool | None     # |trend| ≤ trend_error (None: fewer than two windows with two seeds)

    @classmethod
    def of(cls, by_window: dict[float, Sequence[float | None]]) -> Windows:
        """From {window size: values by seed}."""
        stats = {f"{w:g}": Statistic.of(v) for w, v in sorted(by_window.items())}
        small, large = stats[min(stats, key=float)], stats[max(stats, key=float)]
        trend = trend_error = representative = None
        if len(stats) > 1 and small.standard_error is not None and large.standard_error is not None:
            assert small.mean is not None and large.mean is not None  # n ≥ 2: a mean and its error
            trend = large.mean - small.mean
            a, b = small.standard_error ** 2, large.standard_error ** 2
            if a + b > 0:  # Welch–Satterthwaite degrees of freedom
                dof = (a + b) ** 2 / (a**2 / (small.n - 1) + b**2 / (large.n - 1))
                trend_error = coverage(dof) * math.sqrt(a + b)
            else:
                trend_error = 0.0
            representative = bool(abs(trend) <= trend_error)
        return cls(stats, large.mean, large.standard_error, large.n, large.error, trend, trend_error,
                   representative)
