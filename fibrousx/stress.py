"""Stresses and tangents derived from a material's strain energy.

P = ∂W/∂F (``ufl.diff``), σ = P Fᵀ / J (Eq. 3), A = ∂P/∂F.  Material
parameters enter the forms as :class:`dolfinx.fem.Constant` (see
:func:`with_constants`), so changing a parameter never recompiles a form.
"""

from __future__ import annotations

import dataclasses
import numbers

import ufl


def first_piola(material, kin):
    """First Piola–Kirchhoff stress P = ∂W/∂F."""
    return ufl.diff(material.strain_energy(kin), kin.F)


def cauchy(material, kin):
    """Cauchy stress σ = P Fᵀ / J (Eq. 3)."""
    return first_piola(material, kin) * kin.F.T / kin.J


def first_elasticity(material, kin):
    """A_iJkL = ∂P_iJ/∂F_kL, the tangent that Newton's method uses."""
    return ufl.diff(first_piola(material, kin), kin.F)


def with_constants(material, domain):
    """A copy of ``material`` whose real parameters are dolfinx Constants.

    Returns (symbolic material, {name: Constant}).  The copy bypasses
    validation: the numeric material it comes from was validated.
    """
    import dolfinx.fem
    from petsc4py import PETSc

    constants = {}
    sym = object.__new__(type(material))
    for f in dataclasses.fields(material):
        value = getattr(material, f.name)
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            value = constants[f.name] = dolfinx.fem.Constant(domain, PETSc.ScalarType(value))
        object.__setattr__(sym, f.name, value)
    return sym, constants


def update_constants(constants, material):
    """Set the Constants of :func:`with_constants` to ``material``'s values."""
    for name, c in constants.items():
        c.value = getattr(material, name)
