"""Kinematics: deformation gradient, its invariants and principal stretches.

One :class:`Kinematics` serves 3D and axisymmetric problems.  In the
axisymmetric setting the coordinates are (r, z) and F is the 3×3 tensor with
the in-plane block in rows/columns 0–1 and the hoop stretch 1 + u_r/r at
(2, 2); the hoop stretch is simply one more principal stretch, so no material
law knows which setting it is in.

Principal stretches (Eq. 2) are the square roots of the eigenvalues of C.
Closed-form eigenvalues are not differentiable where eigenvalues coincide
(F = I, uniaxial and spherically symmetric states): the square roots in them
have an infinite slope at zero.  We regularise the discriminant,

    2×2 block:  μ± = tr/2 ± sqrt(((C00 − C11)/2)² + C01² + ε²),
    3×3:        j2 → j2 + ε² in the trigonometric (Cardano) formula,

with ε = :data:`EPSILON` (in units of C).  This keeps values and both
derivatives finite everywhere.  For the 2×2 block the regularised eigenvalues
split by 2ε at a coincidence, symmetrically, so Σ f(λ_a) and its gradient
are changed by O(ε²) only, and its automatic Hessian is the divided difference
(f'(λ+) − f'(λ−))/(λ+ − λ−): the correct equal-stretch limit (App. B, Eq. B4)
up to O(ε²).  The errors measured for both formulas are in
``tests/test_tangent.py`` and the README.
"""

from __future__ import annotations

import math

import numpy as np
import ufl
from ufl.variable import Variable

#: Regularisation of the eigenvalue discriminant (units of C).
EPSILON = 1e-6


def deformation_gradient(u, axisymmetric: bool = False):
    """F = I + ∇u (3D) or its axisymmetric (r, z, θ) form, as a 3×3 UFL tensor."""
    if not axisymmetric:
        return ufl.Identity(3) + ufl.grad(u)
    x = ufl.SpatialCoordinate(u.ufl_function_space().mesh)
    g = ufl.grad(u)
    return ufl.as_matrix(
        [
            [1 + g[0, 0], g[0, 1], 0],
            [g[1, 0], 1 + g[1, 1], 0],
            [0, 0, 1 + u[0] / x[0]],
        ]
    )


def eigenvalues_sym2(a, b, c):
    """Eigenvalues (larger first) of [[a, b], [b, c]], regularised."""
    eps = EPSILON
    mean = (a + c) / 2
    rad = ufl.sqrt(((a - c) / 2) ** 2 + b**2 + eps**2)
    return mean + rad, mean - rad


def eigenvalues_sym3(A):
    """Eigenvalues (descending) of a symmetric 3×3 UFL tensor, regularised.

    Trigonometric solution of the characteristic cubic: with q = tr A / 3,
    B = A − qI, j2 = tr(B²)/2 and cos 3θ = (3√3/2) det B / j2^(3/2), the
    eigenvalues are q + 2 √(j2/3) cos(θ − 2πk/3).  Replacing j2 by j2 + ε²
    keeps |cos 3θ| < 1 strictly, so acos and the square root stay smooth.
    """
    eps = EPSILON
    q = ufl.tr(A) / 3
    B = A - q * ufl.Identity(3)
    j2 = ufl.tr(B * B) / 2 + eps**2
    r = 1.5 * math.sqrt(3.0) * ufl.det(B) / j2**1.5
    theta = ufl.acos(r) / 3
    rho = 2 * ufl.sqrt(j2 / 3)
    return tuple(q + rho * ufl.cos(theta - 2 * math.pi * k / 3) for k in range(3))


class Kinematics:
    """A deformation: F (a UFL variable, so stresses are ``ufl.diff(W, F)``)
    and everything a strain energy needs from it."""

    def __init__(self, F, axisymmetric: bool = False):
        self.F = F if isinstance(F, Variable) else ufl.variable(F)
        self.axisymmetric = axisymmetric

    @property
    def C(self):
        """Right Cauchy–Green tensor C = FᵀF."""
        return self.F.T * self.F

    @property
    def J(self):
        return ufl.det(self.F)

    @property
    def I1_bar(self):
        """First invariant of the modified tensor C̄ = J^(-2/3) C."""
        return self.J ** (-2.0 / 3.0) * ufl.tr(self.C)

    def principal_stretches(self):
        """λ_a = √(eigenvalues of C), Eq. 2 (largest in-plane first)."""
        C = self.C
        if self.axisymmetric:
            mu = (*eigenvalues_sym2(C[0, 0], C[0, 1], C[1, 1]), C[2, 2])
        else:
            mu = eigenvalues_sym3(C)
        return tuple(ufl.sqrt(m) for m in mu)


def principal_stretches_numpy(F):
    """Principal stretches of F (..., 3, 3) by numpy's symmetric eigensolver."""
    F = np.asarray(F, dtype=float)
    C = np.swapaxes(F, -1, -2) @ F
    return np.sqrt(np.linalg.eigvalsh(C))[..., ::-1]
