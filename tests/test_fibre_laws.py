"""The 1-D fibre laws: Eq. 4 and B6 against the energy, continuity at the
joints (NOTES 1), and UFL = numpy."""

import numpy as np
import pytest

from fibrousx.fibre_laws import Exponential, SmoothedPiecewise

LAWS = [
    SmoothedPiecewise(E_f=3.0, lambda_c=1.1, lambda_t=0.1, m=30.0, n=5.0),
    SmoothedPiecewise(E_f=1.0, lambda_c=1.04, lambda_t=0.01, m=1.4, n=5.0),
    SmoothedPiecewise(E_f=2.0, lambda_c=1.02, lambda_t=0.255, m=0.0, n=1.0),
]


def eq4(law, lam):
    """Eq. 4 transcribed branch by branch, as printed."""
    l1, l2, n, m, E = law.lambda_1, law.lambda_2, law.n, law.m, law.E_f
    if lam < l1:
        return 0.0
    if lam < l2:
        return E * (l2 - l1) * ((lam - l1) / (l2 - l1)) ** (n + 1) / (n + 1)
    return E * ((l2 - l1) / (n + 1) + ((1 + lam - l2) ** (m + 1) - 1) / (m + 1))


def eqB6(law, lam):
    l1, l2, n, m, E = law.lambda_1, law.lambda_2, law.n, law.m, law.E_f
    if lam < l1:
        return 0.0
    if lam < l2:
        return E * ((lam - l1) / (l2 - l1)) ** n
    return E * (1 + lam - l2) ** m


def eqB5_printed(law, lam):
    """Eq. B5 exactly as printed, with its factor 8 in the transition branch."""
    l1, l2, lc, lt, n, m, E = law.lambda_1, law.lambda_2, law.lambda_c, law.lambda_t, law.n, law.m, law.E_f
    if lam < l1:
        return 0.0
    if lam < l2:
        return E * ((lam - l1) / lt) ** n * (lam - l1) ** 2 / (8 * (1 + n) * (2 + n))
    return E * (-1 / (2 + 3 * m + m**2) - lam / (1 + m) + (1 + lam - l2) ** (2 + m) / ((1 + m) * (2 + m))
                + l2 / (1 + m) + (lam - l2) * (l2 - l1) / (1 + n) + 4 * (l2 - lc) ** 2 / (2 + 3 * n + n**2))


def relative_error(got, want):
    """Largest |got − want| relative to the largest |want|."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    return np.abs(got - want).max() / np.abs(want).max()


@pytest.mark.parametrize("law", LAWS)
def test_derivatives_are_eq4_and_B6(law):
    """Measured ≤ 4.6e-15 (Eq. 4) and ≤ 6.3e-14 (B6) over the three laws;
    tolerance 2e-13."""
    lam = np.linspace(0.8, 1.5, 701)
    assert relative_error(law.df(lam), [eq4(law, x) for x in lam]) < 2e-13
    assert relative_error(law.d2f(lam), [eqB6(law, x) for x in lam]) < 2e-13


@pytest.mark.parametrize("law", LAWS)
def test_energy_integrates_to_eq4(law):
    """Central differences (h = 1e-6) of f and f' against f' and f''.
    Measured ≤ 1.7e-10 and ≤ 1.4e-8 (round-off ε f/h, and h² times the
    fourth derivative, large in the narrow transition); tolerances 5e-10 and
    4e-8."""
    h = 1e-6
    lam = np.linspace(0.8, 1.5, 357)
    assert relative_error((law.f(lam + h) - law.f(lam - h)) / (2 * h), law.df(lam)) < 5e-10
    assert relative_error((law.df(lam + h) - law.df(lam - h)) / (2 * h), law.d2f(lam)) < 4e-8


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("joint", ["lambda_1", "lambda_2"])
def test_continuity_at_joints(law, joint):
    """f, f', f'' across λ1 and λ2 (at x(1 ± 1e-13)): what remains is the
    slope times the step, measured ≤ 2.9e-14, 2.3e-13, 5.3e-11 E_f over the
    three laws (tolerances 1e-13, 1e-12, 1.5e-10 E_f; a misprinted branch
    jumps by O(E_f)); f'' = 0 at λ1 and E_f at λ2 (measured to ≤ 1.1e-13 E_f,
    tolerance 3e-13 E_f)."""
    x = getattr(law, joint)
    below, above = x * (1 - 1e-13), x * (1 + 1e-13)
    for fun, tolerance in ((law.f, 1e-13), (law.df, 1e-12), (law.d2f, 1.5e-10)):
        assert abs(fun(above) - fun(below)) < tolerance * law.E_f
    expected_d2f = 0.0 if joint == "lambda_1" else law.E_f
    assert law.d2f(x) == pytest.approx(expected_d2f, abs=3e-13 * law.E_f)


def test_printed_B5_is_a_misprint():
    """As printed, B5's transition branch (factor 8) makes f jump at λ2; ours
    agrees with it below λ1 and above λ2 (measured to 1.0e-14, tolerance
    3e-14) and is continuous; the printed one jumps by 0.875 f(λ2)
    (asserted > 0.3 f(λ2))."""
    law = LAWS[0]
    l2 = law.lambda_2
    jump = eqB5_printed(law, l2 * (1 + 1e-12)) - eqB5_printed(law, l2 * (1 - 1e-12))
    assert abs(jump) > 0.3 * law.f(l2)
    for lam in (0.9, 1.2, 1.4):
        assert law.f(lam) == pytest.approx(eqB5_printed(law, lam), rel=3e-14, abs=1e-300)


def test_sharp_kink():
    law = SmoothedPiecewise(E_f=2.0, lambda_c=1.0, lambda_t=0.0, m=0.0, n=5.0)
    lam = np.array([0.9, 1.0, 1.1, 1.3])
    assert np.allclose(law.df(lam), [0, 0, 0.2, 0.6])
    assert np.allclose(law.f(lam), [0, 0, 0.01, 0.09])
    assert np.allclose(law.d2f(lam), [0, 0, 2, 2])


def test_exponential_D5_D7():
    """Central differences of D5 and D6 against D6 and D7 away from λ = 1,
    where f'' jumps: measured 4.2e-11 and 6.9e-11, tolerances 1.5e-10 and
    2e-10; f''(1⁺) = 4 C_k1 (measured to 3e-12, tolerance 1e-11)."""
    law = Exponential(C_k1=0.7, C_k2=5.0)
    lam = np.linspace(0.7, 1.3, 301)
    h = 1e-6
    inner = lam[np.abs(lam - 1) > 1e-3]  # f'' jumps at λ = 1
    assert relative_error((law.f(inner + h) - law.f(inner - h)) / (2 * h), law.df(inner)) < 1.5e-10
    assert relative_error((law.df(inner + h) - law.df(inner - h)) / (2 * h), law.d2f(inner)) < 2e-10
    assert np.all(law.f(lam[lam < 1]) == 0)
    assert law.d2f(1 + 1e-12) == pytest.approx(4 * law.C_k1, rel=1e-11)


@pytest.mark.parametrize("law", [*LAWS, Exponential(C_k1=0.7, C_k2=5.0)])
def test_ufl_and_numpy_agree(law):
    """The same law object builds UFL; its UFL derivatives are Eq. 4 and B6
    (measured ≤ 3.3e-15 relative, tolerance 1e-14)."""
    import ufl
    from ufl.algorithms import expand_derivatives

    for value in (0.95, 1.05, 1.09, 1.1, 1.12, 1.3):
        x = ufl.variable(ufl.as_ufl(value))
        f = law.f(x)
        df = expand_derivatives(ufl.diff(f, x))
        d2f = expand_derivatives(ufl.diff(ufl.diff(f, x), x))
        assert float(f) == pytest.approx(law.f(value), rel=1e-14, abs=1e-300)
        assert float(df) == pytest.approx(law.df(value), rel=1e-14, abs=1e-300)
        assert float(d2f) == pytest.approx(law.d2f(value), rel=1e-14, abs=1e-300)
