"""Material-point evaluation of energies, stresses and tangents.

The quantities are compiled from the material's UFL energy by FFCx, exactly
as in the finite-element solves, and evaluated for one deformation gradient
(shape (3, 3)) or a batch (shape (N, 3, 3)).  Each F sits in one cell of an
auxiliary interval mesh as a piecewise-constant tensor field; the parameters
are Constants, so new parameter values never recompile anything.
"""

from __future__ import annotations

import dataclasses
import numbers

import numpy as np

from fibrousx import stress as _stress
from fibrousx.kinematics import Kinematics

_QUANTITIES = {
    "strain_energy": (lambda mat, kin: mat.strain_energy(kin), ()),
    "first_piola": (_stress.first_piola, (3, 3)),
    "cauchy": (_stress.cauchy, (3, 3)),
    "first_elasticity": (_stress.first_elasticity, (3, 3, 3, 3)),
}

_cache: dict = {}


class _Evaluator:
    """A compiled quantity of one material class on a mesh of ``capacity`` cells."""

    def __init__(self, material, quantity, axisymmetric, capacity):
        import basix.ufl
        import dolfinx.fem
        import dolfinx.mesh
        from mpi4py import MPI

        from fibrousx import compat

        build, self.shape = _QUANTITIES[quantity]
        self.capacity = capacity
        self.mesh = dolfinx.mesh.create_unit_interval(MPI.COMM_SELF, capacity)
        element = basix.ufl.element("DG", self.mesh.basix_cell(), 0, shape=(3, 3))
        V = dolfinx.fem.functionspace(self.mesh, element)
        self.F = dolfinx.fem.Function(V)
        self.dofs = V.dofmap.list[:, 0]
        sym, self.constants = _stress.with_constants(material, self.mesh)
        expr = build(sym, Kinematics(self.F, axisymmetric=axisymmetric))
        self.expression = compat.expression(expr, np.array([[0.5]]))

    def __call__(self, material, F):
        _stress.update_constants(self.constants, material)
        values = self.F.x.array.reshape(-1, 9)
        values[:] = np.eye(3).ravel()
        values[self.dofs[: len(F)]] = F.reshape(-1, 9)
        cells = np.arange(len(F), dtype=np.int32)
        out = self.expression.eval(self.mesh, cells)
        return np.asarray(out).reshape((len(F), *self.shape))


def _key(material):
    numeric = tuple(
        f.name
        for f in dataclasses.fields(material)
        if isinstance(getattr(material, f.name), numbers.Real)
    )
    return type(material), numeric


def evaluate(material, F, quantity, axisymmetric=False):
    """``quantity`` ('strain_energy', 'first_piola', 'cauchy',
    'first_elasticity') of ``material`` at F (3, 3) or (N, 3, 3)."""
    F = np.asarray(F, dtype=float)
    single = F.ndim == 2
    if F.shape[-2:] != (3, 3) or F.ndim not in (2, 3):
        raise ValueError(f"F must have shape (3, 3) or (N, 3, 3), got {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ValueError("F contains non-finite values")
    F = F.reshape(-1, 3, 3)
    J = np.linalg.det(F)
    if np.any(J <= 0):
        raise ValueError(f"det F must be positive; got {J.min():g} at index {int(np.argmin(J))}")
    key = (*_key(material), quantity, axisymmetric)
    ev = _cache.get(key)
    if ev is None or ev.capacity < len(F):
        ev = _cache[key] = _Evaluator(material, quantity, axisymmetric, max(len(F), 16))
    out = ev(material, F)
    return out[0] if single else out


def strain_energy(material, F, **kw):
    """W(F) per reference volume."""
    return evaluate(material, F, "strain_energy", **kw)


def first_piola_stress(material, F, **kw):
    """P = ∂W/∂F."""
    return evaluate(material, F, "first_piola", **kw)


def cauchy_stress(material, F, **kw):
    """Cauchy stress σ (Eq. 3) from the material's UFL energy."""
    return evaluate(material, F, "cauchy", **kw)


def first_elasticity(material, F, **kw):
    """A_iJkL = ∂P_iJ/∂F_kL."""
    return evaluate(material, F, "first_elasticity", **kw)
