"""Statistical error bars of network measures (fibrousx.network.ensemble):
the standard error and the coverage of synthetic samples of known variance
(no solves), the window-trend check, and one small real seed set against a
larger one."""

import math

import numpy as np
import pytest

from fibrousx.network.ensemble import Statistic, Windows, coverage


def test_standard_error_of_a_sample_of_known_variance():
    """N(10, 2²) samples of n = 5: the mean of s²/n over 4000 samples is σ²/n
    (s² is unbiased; measured 0.786 against 0.8, −1.7 %; the sampling error
    of that mean is √(2/(n−1))/√4000 = 1.1 %, tolerance 3 %), and the 95 %
    interval t₀.₉₇₅(4)·s/√n covers the true mean in 95 % of them (measured
    0.9493; tolerance 0.01, three binomial σ = 0.0034: a normal interval,
    1.96·s/√n, covers 0.873 and fails)."""
    rng = np.random.default_rng(7)
    sigma, n = 2.0, 5
    stats = [Statistic.of(rng.normal(10.0, sigma, n)) for _ in range(4000)]
    assert np.mean([s.standard_error**2 for s in stats]) == pytest.approx(sigma**2 / n, rel=0.03)
    covered = np.mean([abs(s.mean - 10.0) <= s.error for s in stats])
    assert covered == pytest.approx(0.95, abs=0.01)
    assert all(s.n == n and s.coverage == pytest.approx(2.7764451, rel=1e-6) for s in stats[:3])  # t-table, 4 dof


def test_a_statistic_of_few_or_undefined_values():
    """Undefined seeds (None, NaN) are left out of n; one value gives a mean
    and no error bar; values are kept by seed."""
    s = Statistic.of([1.0, None, 3.0, float("nan")])
    assert (s.n, s.mean, s.standard_error) == (2, 2.0, pytest.approx(1.0))  # s = √2, s/√2 = 1
    assert s.error == pytest.approx(12.706205, rel=1e-6)  # t₀.₉₇₅(1)
    assert s.values == [1.0, None, 3.0, None]
    one = Statistic.of([4.0, None])
    assert (one.n, one.mean, one.standard_error, one.error) == (1, 4.0, None, None)
    assert Statistic.of([None]).mean is None


def test_window_trend_beyond_the_scatter_is_not_representative():
    """A shift of the mean by 5 standard errors between windows is flagged,
    a shift of 0 is not; the claim's value and error bar are the largest
    window's (Welch–Satterthwaite: equal n and variances give 2n − 2 dof)."""
    base = np.array([-1.5, -0.5, 0.5, 1.5])  # s = 1.29, SE = 0.645
    se = float(np.std(base, ddof=1) / 2)
    same = Windows.of({300.0: 10 + base, 150.0: 10 + base[::-1]})
    assert list(same.windows) == ["150", "300"]
    assert same.trend == 0 and same.representative is True
    assert same.trend_error == pytest.approx(coverage(6) * math.sqrt(2) * se, rel=1e-12)
    shifted = Windows.of({150.0: 10 + base, 300.0: 10 + 5 * se + base})
    assert shifted.trend == pytest.approx(5 * se) and shifted.trend_error < 5 * se and not shifted.representative
    assert (shifted.mean, shifted.error, shifted.n) == (pytest.approx(10 + 5 * se), shifted.windows["300"].error, 4)
    single = Windows.of({150.0: [1.0, 2.0]})
    assert single.representative is None and single.mean == 1.5
