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


#: A larger seed set, measured once (seeds 101–130 at the same window,
#: concentration and discretisation; seed 114's network does not percolate,
#: 28–29 values): {measure: (mean, 95 % half-width)}, with the test's measures.
LARGER_SET = {"aligned_fibre_angle_deg": (51.98, 2.91), "aligned_length_fraction": (0.330, 0.055),
              "order_parameter": (0.336, 0.056), "stretching_dominated_strain": (0.136, 0.063),
              "stress_at_max_strain_kPa": (0.00857, 0.0021)}


def _measure(test, name):
    return getattr(test.after, name) if hasattr(test.after, name) else getattr(test, name)


#: |small-set mean − larger-set mean| per measure: (measured, tolerance).  The
#: tolerance is 3× the measured distance, or the small set's own 95 %
#: half-width where that is tighter (the angle: 8.6°, 2.3× measured; the
#: stretching-dominated strain: 0.155, 2.1×).
DISTANCE = {"aligned_fibre_angle_deg": (3.8, 8.6), "aligned_length_fraction": (0.049, 0.15),
            "order_parameter": (0.010, 0.03), "stretching_dominated_strain": (0.075, 0.155),
            "stress_at_max_strain_kPa": (0.0025, 0.0075)}


def test_a_small_seed_set_brackets_a_larger_one():
    """Four 120 µm windows of the 3 mg/ml gel (seeds 1–4), simple shear to
    50 %: every measure scatters over the seeds (standard error > 0), each
    stated 95 % interval contains the mean of the larger set
    (:data:`LARGER_SET`), and the means lie as close to the larger set's as
    measured (:data:`DISTANCE`: the half-widths of four seeds are so wide
    that containment alone could hardly fail).  Measured (seeds 1–4):
    aligned fibres' angle 48.2 ± 8.6° (n = 3: seed 1 has no fibre above
    1 %), length fraction 0.281 ± 0.305, order parameter 0.346 ± 0.117,
    stretching-dominated strain 0.061 ± 0.155 (n = 3), stress at 50 %
    0.0111 ± 0.0123 kPa; distances to the larger set's means 3.8°, 0.049,
    0.010, 0.075, 0.0025, i.e. 0.44, 0.16, 0.09, 0.48, 0.20 of the
    half-widths.  The order parameter and the length fraction also lie
    within the larger set's own intervals (0.010 of 0.056, 0.049 of 0.055).
    ~8 s niced, under load."""
    from fibrousx.network.ensemble import Statistic
    from fibrousx.studies import networks

    tests = []
    for seed in (1, 2, 3, 4):
        net, section, conc = networks.build(3.0, 120.0, seed)
        tests.append(networks.Test.of(networks.run_test(net, section, conc, "shear", 3, quiet=True)[1]))
    for name, (mean, half_width) in LARGER_SET.items():
        s = Statistic.of([_measure(t, name) for t in tests])
        print(f"{name}: {s.mean:.3g} ± {s.error:.3g} (n = {s.n}); larger set {mean:.3g} ± {half_width:.2g}")
        assert s.n >= 3 and s.standard_error > 0, name
        assert abs(s.mean - mean) <= s.error, name
        assert abs(s.mean - mean) <= DISTANCE[name][1], (name, abs(s.mean - mean))
        if name in ("order_parameter", "aligned_length_fraction"):
            assert abs(s.mean - mean) <= half_width, name


def test_sizes_need_two_seeds_and_fit_windows_among_the_windows():
    from fibrousx.case import CaseError
    from fibrousx.studies.networks import SIZES, Sizes

    assert Sizes.of(SIZES["quick"], "sizes.quick").window == max(SIZES["quick"]["windows"])
    for change in ({"seeds": [1]}, {"fit_windows": [99.0]}):
        with pytest.raises(CaseError, match=r"networks.toml \[sizes.quick\]: give at least two seeds"):
            Sizes.of({**SIZES["quick"], **change}, "sizes.quick")
