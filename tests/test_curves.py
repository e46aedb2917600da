"""Homogeneous uniaxial tension and simple shear (Fig. 1c–d)."""

import numpy as np
import pytest

from fibrousx import curves, pointwise
from fibrousx.materials import FibrousWang, LinearElastic, NeoHookean
from fibrousx.studies.fig1 import critical_strain, knee


def test_uniaxial_lateral_faces_are_traction_free():
    mat = FibrousWang.fig1c()
    c = curves.uniaxial(mat, np.linspace(0, 0.3, 13))
    F = np.array([np.diag([1 + e, t, t]) for e, t in zip(c.strain, c.lateral_stretch)])
    sigma = pointwise.cauchy_stress(mat, F)
    assert np.abs(sigma[:, 1, 1]).max() < 1e-10 * mat.E_b
    assert np.abs(sigma[:, 2, 2]).max() < 1e-10 * mat.E_b
    assert np.allclose(c.cauchy, sigma[:, 0, 0])
    # nominal = Cauchy × (lateral area ratio t²)
    assert np.allclose(c.nominal, c.cauchy * c.lateral_stretch**2, rtol=1e-10)


@pytest.mark.parametrize("cls", [NeoHookean, LinearElastic])
def test_uniaxial_small_strain_modulus_and_poisson_ratio(cls):
    mat = cls(E_b=2.0, nu=0.3)
    c = curves.uniaxial(mat, [1e-6])
    assert c.nominal[0] / 1e-6 == pytest.approx(2.0, rel=1e-5)
    assert (1 - c.lateral_stretch[0]) / 1e-6 == pytest.approx(0.3, rel=1e-5)


def test_neo_hookean_simple_shear_is_mu_gamma():
    """Simple shear is isochoric, so σ12 = μγ exactly for W_b (Eq. 1)."""
    mat = NeoHookean(E_b=2.0, nu=0.3)
    gamma = np.linspace(0, 0.5, 6)
    c = curves.simple_shear(mat, gamma)
    assert np.allclose(c.cauchy, mat.shear_modulus * gamma, rtol=1e-12, atol=1e-15)


def test_fig1_knees():
    """The fibres add stiffness only beyond the critical stretch."""
    for mat, modes, factor in ((FibrousWang.fig1c(), ("uniaxial",), 10), (FibrousWang.fig1d(), ("uniaxial", "shear"), 2)):
        for mode in modes:
            strain = np.linspace(0, 0.5, 201)
            c = curves.curve(mat, mode, strain)
            k = knee(c, mat.lambda_c)
            assert k["stiffening"] > factor, (mode, k)
            # below the knee the curve is the bulk one
            bulk = curves.curve(NeoHookean(E_b=mat.E_b, nu=mat.nu), mode, strain)
            below = strain < critical_strain(mode, mat.fibre_law.lambda_1)
            assert np.allclose(c.nominal[below], bulk.nominal[below], rtol=1e-10, atol=1e-14)


def test_shear_critical_strain():
    lc = 1.05
    g = critical_strain("shear", lc)
    assert g / 2 + np.sqrt(1 + g**2 / 4) == pytest.approx(lc)


def test_bad_mode_and_strain():
    mat = NeoHookean(E_b=1.0, nu=0.3)
    with pytest.raises(ValueError, match="unknown test mode 'biaxial'"):
        curves.curve(mat, "biaxial", [0.1])
    with pytest.raises(ValueError, match="> -1"):
        curves.uniaxial(mat, [-1.0])
    with pytest.raises(ValueError, match="measure"):
        curves.uniaxial(mat, [0.1]).stress("true")
