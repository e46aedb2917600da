"""Geometrically exact plane beams (Reissner 1972; Simo & Vu-Quoc 1986) in UFL.

Unknowns along the reference centreline: the displacement u (2 components)
and the cross-section rotation θ.  With the unit tangent t₀ and normal
n₀ = e₃ × t₀ of the straight reference fibre, the centreline derivative
r' = t₀ + du/ds and the rotation Λ(θ), the material strains are

    ε = t₀ · Λᵀ r' − 1   (stretching),   γ = n₀ · Λᵀ r'   (shear),   κ = dθ/ds,

and the stored energy per unit length is ½ (EA ε² + k G A γ² + EI κ²), a linear
elastic (Timoshenko) section in the material strains, valid for any rotation.
Flipping t₀ leaves every term unchanged, so element orientation does not matter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import ufl

from fibrousx import validation
from fibrousx.network.sizing import NetworkError


@dataclass(frozen=True, kw_only=True)
class BeamSection:
    """A solid circular fibre of radius ``r`` (µm) and Young's modulus ``E``
    (kPa), Poisson's ratio ``nu``; shear factor k = 6(1 + ν)/(7 + 6ν) (Cowper)."""

    E: float = validation.param(float, 0, lo_open=True, doc="Young's modulus, kPa")
    r: float = validation.param(float, 0, lo_open=True, doc="radius, µm")
    nu: float = validation.param(float, -1, 0.5, lo_open=True, hi_open=True, default=0.3, doc="Poisson's ratio")

    def __post_init__(self):
        validation.validate(self, NetworkError, owner="fibre")

    @property
    def area(self) -> float:
        return math.pi * self.r**2

    @property
    def inertia(self) -> float:
        return math.pi * self.r**4 / 4

    @property
    def shear_factor(self) -> float:
        return 6 * (1 + self.nu) / (7 + 6 * self.nu)

    @property
    def EA(self) -> float:
        return self.E * self.area

    @property
    def GA(self) -> float:
        """Shear rigidity k G A."""
        return self.shear_factor * self.E / (2 * (1 + self.nu)) * self.area

    @property
    def EI(self) -> float:
        return self.E * self.inertia


def rotation(theta):
    """Λ(θ), the plane rotation by θ."""
    c, s = ufl.cos(theta), ufl.sin(theta)
    return ufl.as_matrix([[c, -s], [s, c]])


def tangent(mesh):
    """Unit tangent t₀ of the reference centreline (an interval mesh in 2D)."""
    J = ufl.Jacobian(mesh)
    t = ufl.as_vector([J[0, 0], J[1, 0]])
    return t / ufl.sqrt(ufl.dot(t, t))


def strains(u, theta, t0):
    """(ε, γ, κ) of the displacement u and rotation θ (module docstring)."""
    n0 = ufl.as_vector([-t0[1], t0[0]])
    dds = lambda f: ufl.grad(f) * t0 if len(f.ufl_shape) else ufl.dot(ufl.grad(f), t0)  # noqa: E731
    m = rotation(theta).T * (t0 + dds(u))
    return ufl.dot(m, t0) - 1, ufl.dot(m, n0), dds(theta)


def energy_densities(EA, GA, EI, eps, gamma, kappa) -> dict:
    """Stretching ½EAε², shear ½kGAγ² and bending ½EIκ² per unit reference
    length; the stored energy density is their sum."""
    return {"stretching": 0.5 * EA * eps**2, "shear": 0.5 * GA * gamma**2, "bending": 0.5 * EI * kappa**2}
