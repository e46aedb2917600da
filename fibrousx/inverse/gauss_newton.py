"""Gauss–Newton–Krylov for the field control (:mod:`.field`): the
regularised misfit J(m, t, ω) minimised with the Gauss–Newton Hessian in
a trust region (``fibrousx invert --control field --method gauss-newton``).

With y = W (J_m v + B e) (W = diag σ⁻², J_m = Q S du/dm the bead
displacements' derivative with respect to the interface data, B the drift's
:func:`fibrousx.inverse.model.rigid_jacobian`), the Gauss–Newton Hessian of
J applied to a direction (v, e) of the interface data and the drift is

    H (v, e) = (J_mᵀ y + α L v,  Bᵀ y),

L the Hessian of ½∫_Γ|∇_Γ m|² (the regulariser is quadratic: L v is its
gradient at v).  J_m v is one tangent-linear solve, K_ff w_f = −K_fc v with
w = v on Γ (:meth:`FieldModel.tangent`), and J_mᵀ y one adjoint solve
(:meth:`FieldModel.adjoint`), both with the Jacobian K assembled once at the
iterate's converged state and the preconditioner (GAMG) or factorisation
(LU) that the first solve with it builds: a product costs two linear
solves and no matrix assembly.

The outer iteration is scipy's ``trust-krylov`` (``scipy.optimize.minimize``
with ``hessp``): trlib's GLTR solves the trust-region subproblem by CG
(Lanczos past negative curvature, which the Gauss–Newton Hessian does not
have) in the variables z of :class:`.field.ScaledMisfit`, i.e. in the
lumped surface-mass inner product, to the forcing tolerance
‖r‖ ≤ min(½, ‖g‖) ‖g‖; J is divided by the norm of its first gradient, so
that the forcing term is min(½, ‖g‖/‖g₀‖), an Eisenstat–Walker-like choice
(superlinear, quadratic once the trust region is inactive, and free of the
misfit's units).  Each proposed step costs one nonlinear forward solve
(Newton from the iterate's converged state, started from the tangent
predictor) with its adjoint gradient; a step that decreases J by less than
0.15 of the quadratic model's prediction (or whose forward solve fails) is
refused and the trust radius quartered: the backtracking on the objective.
After a refused step the iterate's state is restored (no solve) and its
Jacobian assembled again.  The fit stops when ‖g‖ ≤ :data:`GTOL` ‖g₀‖ or
when an accepted step decreases J by less than :data:`~.field.FTOL` of J
(L-BFGS-B's criterion in :func:`.field.fit_field`); a non-finite step from
the subproblem's solver (seen at a gradient near its floor) ends it at the
last iterate.  Measured against L-BFGS-B (the README): 3–7 times fewer
Jacobian assemblies on the axisymmetric spheroid, where LU solves are
cheap; on the 3D octant at a small α the Gauss–Newton iteration converges
only linearly (the Hessian's neglected term, the residuals times the
second derivative of the bead displacements, matters in the directions the
data hardly determine) and its two GAMG solves per product cost more than
L-BFGS-B's assemblies.
"""

from __future__ import annotations

import numpy as np

from fibrousx.inverse.field import FIRST_STEP, FTOL, ScaledMisfit
from fibrousx.inverse.model import rigid_jacobian

#: The first trust radius, as the surface-L² size of the step (units of R
#: times √area; the drift's translation in R).
FIRST_RADIUS = 0.1
#: Stop when the gradient's norm has fallen to this fraction of its first
#: (the gradient's floor, set by the forward solves' tolerances, measured
#: 1e-7 on the test spheroid).
GTOL = 1e-6


class _BrokeDown(Exception):
    """The subproblem's solver proposed a non-finite step (at a gradient
    near its floor): the iterate stands."""


class GaussNewton:
    """The objective, gradient and Gauss–Newton Hessian product of a
    :class:`ScaledMisfit` for scipy's trust-region methods, J scaled by
    1/‖g₀‖ (module docstring); keeps the converged states of the last
    points evaluated to go back to one without a solve."""

    def __init__(self, misfit):
        self.misfit = misfit
        model = misfit.model
        self.weight = 1.0 if misfit.beads.sigma is None else misfit.beads.sigma ** -2.0
        self.drift_jacobian = rigid_jacobian(model.x / model.R, len(model.nuisance) > 3)
        self.states: dict = {}  # z (bytes) → (m, u) of the iterate and of the last point solved
        z0 = misfit.start()
        self.accepted = z0
        self.norm = 1.0
        self.norm = max(float(np.linalg.norm(self.objective(z0)[1])), np.finfo(float).tiny)
        self.previous = misfit.last["terms"][0]

    def objective(self, z):
        """(J/‖g₀‖, its gradient) at z; the converged state is kept."""
        misfit = self.misfit
        if not np.isfinite(z).all():
            raise _BrokeDown
        value, grad = misfit.objective(z)
        if np.array_equal(misfit.last.get("z"), z):  # solved (not a failed trial)
            keep = self.accepted.tobytes()
            self.states = {k: v for k, v in self.states.items() if k == keep}
            self.states[z.tobytes()] = (misfit.split(z)[0], misfit.model.problem.u.x.array.copy())
        return value / self.norm, grad / self.norm

    def at(self, z):
        """The model at z's converged state (kept: no solve)."""
        model = self.misfit.model
        if not model.holds(self.misfit.split(z)[0]):
            model.restore(*self.states[z.tobytes()])

    def hessp(self, z, p):
        """H p in the variables z at z, H the Gauss–Newton Hessian (module
        docstring), scaled as :meth:`objective`: one tangent-linear and one
        adjoint solve with the Jacobian at z's converged state."""
        misfit = self.misfit
        model, controls, scale = misfit.model, misfit.controls, misfit.scale
        self.at(z)
        x = p / scale
        n = controls.size
        v = controls.scatter(x[:n], np.zeros_like(misfit.base))
        y = (model.tangent(v) + np.einsum("nik,k->ni", self.drift_jacobian, x[n:])) * self.weight
        model.counts["hessian_products"] = model.counts.get("hessian_products", 0) + 1
        out = np.concatenate([controls.gather(model.adjoint(y) + model.alpha * model.regulariser_gradient(v)),
                              model.drift_gradient(y)])
        return out / scale / self.norm

    def callback(self, z):
        """After each outer iteration: an accepted step is recorded
        (:meth:`ScaledMisfit.callback`); stops on J's relative decrease."""
        if np.array_equal(z, self.accepted):
            return  # a refused step: the iterate did not move
        self.accepted = z.copy()
        self.misfit.callback(z)
        value = self.misfit.last["terms"][0]
        decrease = (self.previous - value) / max(abs(value), np.finfo(float).tiny)
        self.previous = value
        if self.misfit.log:
            gradient = np.linalg.norm(self.misfit.last["grad"]) / self.norm
            products = self.misfit.model.counts.get("hessian_products", 0)
            self.misfit.log(f"  ‖g‖/‖g₀‖ = {gradient:.3g}, relative decrease {decrease:.3g}, {products} Hessian "
                            "products so far")
        if decrease <= FTOL:
            raise StopIteration


def fit_gauss_newton(model, beads, m0=None, drift0=None, max_iterations=200, log=None, on_iteration=None,
                     controls=None) -> dict:
    """Minimise J(m, t, ω) (:mod:`.field`) at the model's α by Gauss–Newton
    in a trust region (module docstring); the arguments and the result as
    :func:`fibrousx.inverse.field.fit_field`'s (``iterations``: outer
    iterations, refused steps included)."""
    from scipy.optimize import OptimizeResult, minimize

    misfit = ScaledMisfit(model, beads, m0, drift0, controls, log, on_iteration)
    gn = GaussNewton(misfit)
    iterations = [0]

    def callback(z):
        iterations[0] += 1
        gn.callback(z)

    try:
        sol = minimize(gn.objective, gn.accepted, jac=True, hessp=gn.hessp, method="trust-krylov", callback=callback,
                       options={"maxiter": max_iterations, "gtol": GTOL,
                                "initial_trust_radius": FIRST_RADIUS / FIRST_STEP})
    except _BrokeDown:
        sol = OptimizeResult(x=gn.accepted, nit=iterations[0], success=True, message=(
            f"the subproblem's solver broke down at ‖g‖/‖g₀‖ = "
            f"{np.linalg.norm(misfit.last['grad']) / gn.norm:.3g}; the last iterate stands"))
    gn.at(sol.x)
    return misfit.result(sol)
