"""References for a spherical cell contracting in a spherical shell R ≤ X ≤ L.

- :func:`decay_exponent`, :func:`fit_decay_exponent`: App. C's linear
  solution u ∝ (R/X)^n, n(χ) = ½(√((9+χ)/(1+χ)) + 1) (Eq. C10), on a finite
  shell with u(L) = 0 (the growing solution X^(n−1) of Eq. C8 enters there).
- :func:`solve_radial`: an independent finite-strain solver.  With the
  deformed radius r(X), λ_r = r', λ_θ = λ_φ = r/X, the energy ∫ W X² dX is
  stationary when (d/dX)(X² ∂W/∂λ_r) = 2X ∂W/∂λ_θ (one hoop direction);
  expanded into r'' and solved with scipy's ``solve_bvp``.  It shares only
  the 1-D fibre law with the finite-element code (W_b's derivatives are
  written out here by hand).  It represents the materials whose energy is
  the neo-Hookean W_b plus Σ f(λ_a) of the principal stretches
  (:data:`REPRESENTED`) and refuses the others.
"""

from __future__ import annotations

import math

import numpy as np

from fibrousx.errors import UserError
from fibrousx.materials import FibrousWang, NeoHookean, PrincipalExponential

#: W = neo-Hookean W_b (+ Σ f(λ_a) of the principal stretches).  Not
#: IsochoricExponential (its fibres see J^(-1/3) λ_a) nor LinearElastic.
REPRESENTED = (NeoHookean, FibrousWang, PrincipalExponential)


class MaterialError(UserError):
    """A material the radial reference solver cannot represent."""


def check_material(material):
    """Refuse a material outside :data:`REPRESENTED` (exact types: a subclass
    may change the energy)."""
    if type(material) not in REPRESENTED:
        names = ", ".join(cls.__name__ for cls in REPRESENTED)
        raise MaterialError(f"the radial reference solver cannot represent {type(material).__name__}; "
                            f"it solves {names} only (neo-Hookean bulk plus a law of the principal stretches)")


def decay_exponent(chi: float) -> float:
    """n(χ) of Eq. C10."""
    return 0.5 * (math.sqrt((9 + chi) / (1 + chi)) + 1)


def shell_profile(X, n, L, R=1.0):
    """u(X)/u(R) for u = A(X^(-n) − L^(-(2n−1)) X^(n−1)), the solution of Eq. C8
    (or E5, n = 2) with u(L) = 0."""
    g = lambda x: x ** (-n) - L ** (-(2 * n - 1)) * x ** (n - 1)  # noqa: E731
    return g(np.asarray(X) / R) / g(1.0) if R == 1.0 else g(np.asarray(X)) / g(R)


def fit_decay_exponent(X, u_over_u0, L, R=1.0):
    """Least-squares n of :func:`shell_profile` to a profile."""
    from scipy.optimize import least_squares

    sol = least_squares(lambda p: np.log(shell_profile(X, p[0], L, R)) - np.log(u_over_u0), [1.5],
                        bounds=([0.5], [4.0]), xtol=1e-14, ftol=1e-14)
    return float(sol.x[0])


def principal_stress(material, lam):
    """∂W/∂λ_a for principal stretches lam (…, 3): neo-Hookean bulk plus
    Σ f(λ_a) (FibrousWang, PrincipalExponential) or none (NeoHookean)."""
    check_material(material)
    lam = np.asarray(lam, dtype=float)
    mu, kappa = material.shear_modulus, material.bulk_modulus
    J = np.prod(lam, axis=-1)[..., None]
    I = np.sum(lam**2, axis=-1)[..., None]
    dW = mu * J ** (-2 / 3) * (lam - I / (3 * lam)) + kappa * (J - 1) * J / lam
    law = getattr(material, "fibre_law", None)
    if law is not None:
        dW = dW + law.df(lam)
    return dW


class RadialSolution:
    """The radial solution: u(X), λ_r(X) and where λ_r falls to λc."""

    def __init__(self, sol, R, L):
        self._sol, self.R, self.L = sol, R, L

    def u(self, X):
        return self._sol.sol(np.asarray(X, dtype=float))[0] - np.asarray(X, dtype=float)

    def radial_stretch(self, X):
        return self._sol.sol(np.asarray(X, dtype=float))[1]

    def transmission_distance(self, lambda_c):
        """X_t/R: the radius where the radial (largest) stretch drops to λc."""
        from scipy.optimize import brentq

        g = lambda x: self.radial_stretch(x) - lambda_c  # noqa: E731
        if g(self.R) < 0:
            return 0.0
        if g(self.L) >= 0:
            return self.L / self.R
        return brentq(g, self.R, self.L, xtol=1e-12) / self.R


def solve_radial(material, strain, L, R=1.0, tol=1e-9, nodes=400) -> RadialSolution:
    """Finite-strain radial solution of a sphere of radius R contracting by
    u(R) = −strain·R inside a shell fixed at X = L."""
    from scipy.integrate import solve_bvp

    check_material(material)
    h = 1e-6

    def stresses(lr, lt):
        lam = np.stack([lr, lt, lt], axis=-1)
        P = principal_stress(material, lam)
        return P[..., 0], P[..., 1]

    def rhs(X, y):
        r, lr = y
        lt = r / X
        Pr, Pt = stresses(lr, lt)
        Prr = (stresses(lr + h, lt)[0] - stresses(lr - h, lt)[0]) / (2 * h)
        Prt = (stresses(lr, lt + h)[0] - stresses(lr, lt - h)[0]) / (2 * h)
        return np.vstack([lr, (2 * (Pt - Pr) / X - Prt * (lr - lt) / X) / Prr])

    def bc(ya, yb):
        return np.array([ya[0] - R * (1 - strain), yb[0] - L])

    X = R * (L / R) ** np.linspace(0, 1, nodes)
    u0 = -strain * R * (R / X) ** 1.5 * (1 - (X / L) ** 2)
    du = np.gradient(u0, X)
    sol = solve_bvp(rhs, bc, X, np.vstack([X + u0, 1 + du]), tol=tol, max_nodes=200000)
    if not sol.success:
        raise RuntimeError(f"radial reference solver failed: {sol.message}")
    return RadialSolution(sol, R, L)
