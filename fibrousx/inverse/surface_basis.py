"""The field control in a surface basis (``fibrousx invert --control field
--basis laplace-beltrami [--modes K]``): the cell-surface displacement as
m = Σ_j c_j φ_j on the control DOFs of :class:`.field.Controls`, φ_j the
first eigenvectors of the surface Laplace–Beltrami problem, componentwise,

    A φ = μ M φ,   A = ∫_Γ ∇_Γφ : ∇_Γψ dΓ,   M = ∫_Γ φ · ψ dΓ,

restricted to the control DOFs (dΓ the model's volume element, 2π r ds in
the axisymmetric model; DOFs that a symmetry plane or the axis also
constrains are not controls, so the modes vanish there as m does).  A is
the Hessian of today's Tikhonov term ½∫_Γ|∇_Γ m|² (:class:`.field.FieldModel`),
and the modes are M-orthonormal (Φᵀ M Φ = I), so that in the basis

    ½ α ∫_Γ |∇_Γ m|² dΓ = ½ α Σ_j μ_j c_j²,    ‖m‖²_{L²(Γ)} = Σ_j c_j²,

and α means what it means for the full field control.  The eigenproblem is
small (the surface's DOFs): A and M are assembled, gathered to rank 0 and
solved there, once per mesh, by scipy.linalg.eigh (dense) up to
:data:`DENSE_LIMIT` control DOFs per component and by ARPACK beyond
(scipy.sparse.linalg.eigsh in shift-invert mode for the lowest modes only;
a grid Laplacian of 3 025 DOFs, 2 cores shared with a test run: dense 43 s,
ARPACK 0.30 s for its 50 modes; 19 881 DOFs, 414 modes: ARPACK 90 s, dense
would need 6 GB); rank 0 broadcasts the modes.

K, the modes per displacement component: by default those of wavelength
2π/√μ_j at least the mean bead spacing s = (V/N)^{1/3} (V the volume of the
beads' convex hull, N the beads), at least :data:`MIN_MODES`: on a sphere of
radius R the modes of degree l ≤ 2πR/s, the detail the beads can resolve.
After the fit the same α is fitted again with 2K modes (the truncation
check, in results.json: the relative L²(Γ) change of m, which the
M-orthonormal nested bases give as |c_2K − (c_K, 0)| / |c_K|).

The reduced problem, the 3K amplitudes (2K in the axisymmetric model) and
the drift (t, ω), is a nonlinear least-squares problem,

    J = ½ |F(c, t, ω)|²,   F = ((Q S u(Φc) + t + ω × x − d)/σ,  √(α μ) c),

solved by scipy.optimize.least_squares (trust-region reflective, 'trf',
exact trust-region subproblem by SVD of the dense Jacobian): Gauss–Newton
in a trust region, Levenberg–Marquardt-like.  Its Jacobian ∂F/∂c_j is one
tangent-linear solve per mode (:meth:`.field.FieldModel.tangent`), all with
the Jacobian of the PDE assembled once per iterate and its factorisation
reused (``tangent_solver="direct"``: MUMPS LU through PETSc, factorised
once per iterate; ``"iterative"``: the Newton solver's own KSP, CG + GAMG in
3D, its preconditioner built once per iterate); the drift's columns are
:func:`fibrousx.inverse.model.rigid_jacobian`.  A trial point is reached by
Newton from the last converged state (tangent predictor), without load
stepping; one whose forward solve fails gets a non-finite residual, on
which least_squares shrinks its trust region (more than
:data:`~.field.MAX_FAILED_TRIALS` in a row end the fit at the last
accepted iterate, reported as not converged: seen with beads that do not
move, where the forward solves' relative tests cannot be met).
"""

from __future__ import annotations

import functools
import math

import dolfinx.fem.petsc
import numpy as np
import ufl
from petsc4py import PETSc

from fibrousx import compat
from fibrousx.inverse.field import MAX_FAILED_TRIALS
from fibrousx.inverse.model import ForwardFailure, InverseError, rigid_jacobian

#: The surface bases of ``--basis`` (the first: none, the field control on every control DOF).
BASES = ("none", "laplace-beltrami")
#: The linear solvers of the tangent-linear solves.
TANGENT_SOLVERS = ("direct", "iterative")
#: Fewest modes per component of the default rule.
MIN_MODES = 3
#: least_squares' tolerances: the relative decrease of J, the step relative to
#: x, the gradient (on the spheroid of the tests J then stands to 1e-9 after 4
#: Gauss–Newton iterations, where 1e-10 took 7, the last 3 without change).
FTOL, XTOL, GTOL = 1e-8, 1e-8, 1e-10


def check_modes(basis, modes):
    """Refuse a bad ``--basis`` / ``--modes`` in one sentence (no solve)."""
    if basis not in BASES:
        raise InverseError(f"--basis {basis}: choose from {', '.join(BASES)}")
    if modes is not None:
        if basis == "none":
            raise InverseError(f"--modes {modes}: the modes belong to a surface basis: add --basis "
                               "laplace-beltrami")
        if isinstance(modes, bool) or not isinstance(modes, int) or modes < 1:
            raise InverseError(f"--modes {modes}: give a whole number ≥ 1 of modes per displacement component")


def bead_spacing(x) -> float:
    """The mean bead spacing (V/N)^{1/3}, V the volume of the convex hull of
    the bead positions ``x`` (n, 3); beads in one plane (a confocal slice,
    a substrate's top layer: a hull thinner than 1e-6 of its extent) give
    (A/N)^{1/2}, A the area of their hull in that plane; beads on a line are
    refused (give ``--modes``)."""
    from scipy.spatial import ConvexHull, QhullError

    x = np.asarray(x, dtype=float)
    centred = x - x.mean(axis=0)
    _, extent, axes = np.linalg.svd(centred, full_matrices=False)
    for dim in (3, 2):
        if extent[dim - 1] > 1e-6 * extent[0]:
            try:
                size = ConvexHull(centred @ axes[:dim].T).volume
            except QhullError:
                continue
            return float((size / len(x)) ** (1.0 / dim))
    raise InverseError("the beads lie on a line: their spacing, which sets the number of surface modes, is "
                       "undefined; give --modes K")


#: The control DOFs per component up to which the eigenproblem is solved
#: dense (every mode; 1.5 s at 1 024 DOFs); beyond, only the lowest modes, by ARPACK.
DENSE_LIMIT = 1000


def lowest_modes(A, M, count=None, cutoff=None):
    """(μ, φ) ascending, M-orthonormal, of A φ = μ M φ (scipy sparse, A
    positive semidefinite, M positive definite): the ``count`` lowest, or
    (``cutoff``) those with μ ≤ cutoff and as many again above them (the
    truncation check's 2K).  Dense up to :data:`DENSE_LIMIT` DOFs or where
    all but one are asked for; else ARPACK in shift-invert mode about a
    shift below 0 (A is singular: a constant mode), asking for more modes
    until one above the cutoff is found."""
    import scipy.linalg
    import scipy.sparse.linalg

    n = A.shape[0]

    def dense():
        mu, phi = scipy.linalg.eigh(A.toarray(), M.toarray())
        return mu, phi

    if n <= DENSE_LIMIT:
        mu, phi = dense()
    else:
        shift = -0.01 * A.diagonal().sum() / M.diagonal().sum()
        k = count if count is not None else 4 * MIN_MODES
        while True:
            if k >= n - 1:  # ARPACK needs k < n
                mu, phi = dense()
                break
            mu, phi = scipy.sparse.linalg.eigsh(A, k=k, M=M, sigma=shift, which="LM")
            order = np.argsort(mu)
            mu, phi = mu[order], phi[:, order]
            if count is not None:
                break
            below = int(np.sum(mu <= cutoff))
            if below < k and 2 * max(below, MIN_MODES) <= k:
                break
            k = max(2 * k, 2 * max(below, MIN_MODES) + 1)
    return np.maximum(mu, 0.0), phi  # a constant mode's round-off


def default_modes(mu, spacing) -> int:
    """The modes of wavelength 2π/√μ at least ``spacing`` (module docstring),
    at least :data:`MIN_MODES`."""
    return max(MIN_MODES, int(np.sum(np.asarray(mu) <= (2 * math.pi / spacing) ** 2)))


def _on_controls(model, controls, form):
    """The matrix of the compiled bilinear ``form`` on the control DOFs
    (global Controls order) as a scipy CSR matrix on rank 0 (None elsewhere)."""
    import scipy.sparse

    sub = model.on_controls(form)
    indptr, indices, data = sub.getValuesCSR()
    sub.destroy()
    parts = controls.comm.gather((indptr, indices, data), root=0)
    if controls.comm.rank != 0:
        return None
    return scipy.sparse.vstack([scipy.sparse.csr_matrix(p[::-1], shape=(len(p[0]) - 1, controls.size))
                                for p in parts]).tocsr()


class SurfaceBasis:
    """The Laplace–Beltrami modes of a :class:`.field.FieldModel`'s control
    DOFs (module docstring): ``modes`` per displacement component (None:
    the default rule), and twice as many for the truncation check."""

    def __init__(self, model, controls, modes=None):
        self.model, self.controls, self.requested = model, controls, modes
        comm = controls.comm
        self.spacing = bead_spacing(model.x / model.R) if modes is None else None
        A = _on_controls(model, controls, compat.form(model.stiffness_form))
        M = _on_controls(model, controls, model._mass)
        component = controls.coordinates()[:, 3].astype(int)
        from fibrousx.run import agree

        def solve():
            found = []
            for k in np.unique(component):
                idx = np.flatnonzero(component == k)
                mu, phi = lowest_modes(A[idx][:, idx], M[idx][:, idx], count=modes and min(2 * modes, len(idx)),
                                       cutoff=None if modes else (2 * math.pi / self.spacing) ** 2)
                K = min(modes or default_modes(mu, self.spacing), len(idx))
                keep = min(2 * K, len(idx))
                full = np.zeros((controls.size, keep))
                full[idx] = phi[:, :keep]
                found.append((int(k), K, mu[:keep], full))
            return found

        # on rank 0, broadcast; a failure there (memory, a singular mass) ends every rank
        found = agree(comm, solve, root_only=True)
        self.components = [k for k, *_ in found]
        self.per_component = [K for _, K, *_ in found]
        self.available = [len(mu) for _, _, mu, _ in found]
        self._values = [mu for *_, mu, _ in found]
        self._vectors = [phi for *_, phi in found]

    def select(self, doubled=False):
        """(Φ (global control DOFs × modes), μ) of the K modes per component
        (``doubled``: 2K, at most all), component by component, each in
        ascending μ: the K-mode basis is the first columns of each
        component's block of the 2K one."""
        take = [len(mu) if doubled else K for K, mu in zip(self.per_component, self._values)]
        return (np.hstack([phi[:, :n] for phi, n in zip(self._vectors, take)]),
                np.concatenate([mu[:n] for mu, n in zip(self._values, take)]))

    def coefficients(self, m, doubled=False):
        """c = Φᵀ M m of a DOF array m: its M-orthogonal projection onto the basis."""
        phi, _ = self.select(doubled)
        return phi.T @ self.mass_times(self.controls.gather(m))

    @functools.cached_property
    def _mass_action(self):
        f = dolfinx.fem.Function(self.model.problem.V)
        return f, compat.form(ufl.action(self.model._mass_form, f))

    def mass_times(self, values):
        """M v for a global control vector v (the surface mass on the control
        DOFs, assembled as the mass form's action)."""
        f, form = self._mass_action
        f.x.array[:] = self.controls.scatter(values, np.zeros(len(f.x.array)))
        return self.controls.gather(self.model._vector(form))

    def field(self, c, doubled=False):
        """m = Φ c as a DOF array (zero off the control DOFs)."""
        phi, _ = self.select(doubled)
        return self.controls.scatter(phi @ c, np.zeros_like(self.model.g.x.array))

    def summary(self) -> dict:
        """The basis for results.json."""
        _, mu = self.select()
        return {"type": "laplace-beltrami", "modes_per_component": dict(zip(map(str, self.components),
                                                                            self.per_component)),
                "modes": int(sum(self.per_component)), "requested_modes": self.requested,
                "bead_spacing": self.spacing,
                "shortest_wavelength": float(2 * math.pi / math.sqrt(mu.max())) if mu.max() > 0 else None,
                "rule": f"modes of wavelength 2π/√μ ≥ the bead spacing (V_hull/N)^(1/3), or (A_hull/N)^(1/2) for "
                        f"beads in one plane, at least {MIN_MODES} per component, unless --modes"}


def direct_solver(model):
    """A KSP that solves with MUMPS's LU factorisation of the solver's matrix
    (refactorised when :meth:`.field.FieldModel.linearise` assembles it)."""
    ksp = PETSc.KSP().create(model.problem.mesh.mesh.comm)
    ksp.setOperators(model.problem.solver.A)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    return ksp


class _Stalled(Exception):
    """More than MAX_FAILED_TRIALS trial points in a row whose forward solve
    failed: the fit ends at the last accepted iterate."""


class ModalMisfit:
    """F(c, t, ω) (module docstring) at the model's α and its Jacobian, for
    scipy.optimize.least_squares; keeps the converged states of the last
    points evaluated (the Jacobian is evaluated at an accepted point, which
    need not be the last one solved)."""

    def __init__(self, model, beads, basis, m0, drift0, doubled=False, log=None, on_iteration=None):
        self.model, self.beads, self.basis, self.doubled = model, beads, basis, doubled
        self.log, self.on_iteration = log, on_iteration
        self.phi, self.mu = basis.select(doubled)
        self.root = np.sqrt(model.alpha * self.mu)
        self.nd = len(model.nuisance)
        self.weight = 1.0 if beads.sigma is None else 1.0 / beads.sigma
        self.drift_jacobian = rigid_jacobian(model.x / model.R, self.nd > 3)
        c0 = basis.coefficients(model.affine(model.case.contraction) if m0 is None else m0, doubled)
        self.x0 = np.concatenate([c0, np.zeros(self.nd) if drift0 is None else np.asarray(drift0, dtype=float)])
        self.states: dict = {}
        self.pinned: tuple | None = None
        self.history, self.evaluations, self.failed = [], 0, 0
        self.first = True

    def split(self, x):
        """(m as a DOF array, the drift) at x."""
        n = self.phi.shape[1]
        return self.basis.controls.scatter(self.phi @ x[:n], np.zeros_like(self.model.g.x.array)), x[n:]

    def residuals(self, x):
        """F at x: one forward solve (none if the model is there)."""
        model = self.model
        m, d = self.split(x)
        model.load_stepping = self.first
        try:
            r = (model.predicted(m, d) - self.beads.u) * self.weight
        except ForwardFailure as exc:
            self.failed += 1
            if self.first:
                raise
            if self.failed > MAX_FAILED_TRIALS:
                raise _Stalled(str(exc)) from None
            model.counts["failed_trials"] = model.counts.get("failed_trials", 0) + 1
            if self.log:
                self.log(f"a trial step failed ({exc}); the trust region shrinks")
            return np.full(self.beads.u.size + self.phi.shape[1], np.inf)
        finally:
            model.load_stepping = True
        self.first, self.failed = False, 0
        self.evaluations += 1
        self.states = {k: v for k, v in list(self.states.items())[-1:]}
        self.states[x.tobytes()] = (m, model.problem.u.x.array.copy())
        return np.concatenate([r.ravel(), self.root * x[:self.phi.shape[1]]])

    def at(self, x):
        """The model at x's converged state: kept (the last two evaluated
        points and the last accepted one: least_squares may end on rejected
        trials), else solved again."""
        m, d = self.split(x)
        if self.model.holds(m):
            return
        key = x.tobytes()
        state = self.states.get(key) or (self.pinned[1] if self.pinned and self.pinned[0] == key else None)
        if state is None:
            self.model.predicted(m, d)
        else:
            self.model.restore(*state)

    def jacobian(self, x):
        """∂F/∂(c, t, ω) at x: one tangent-linear solve per mode with the
        Jacobian of the PDE assembled once (module docstring); records the
        iterate (the history, ``on_iteration``, the log)."""
        model, controls = self.model, self.basis.controls
        self.at(x)
        self.pinned = (x.tobytes(), (self.split(x)[0], model.problem.u.x.array.copy()))
        n = self.phi.shape[1]
        base = np.zeros_like(model.g.x.array)
        columns = [(model.tangent(controls.scatter(self.phi[:, j], base)) * self.weight).ravel() for j in range(n)]
        drift = (self.drift_jacobian * np.asarray(self.weight)[..., None]).reshape(-1, self.nd)
        top = np.column_stack([*columns, drift]) if n else drift
        bottom = np.hstack([np.diag(self.root), np.zeros((n, self.nd))])
        self.record(x)
        self.accepted = x.copy()
        return np.vstack([top, bottom])

    def terms(self, x):
        """(½χ², ½ Σ μ c² = ½∫_Γ|∇_Γ m|²) at x (the model there)."""
        m, d = self.split(x)
        r = (self.model.predicted(m, d) - self.beads.u) * self.weight
        c = x[:self.phi.shape[1]]
        return 0.5 * float(np.sum(r * r)), 0.5 * float(np.sum(self.mu * c * c))

    def record(self, x):
        data, reg = self.terms(x)
        value = data + self.model.alpha * reg
        self.history.append(value)
        k = len(self.history) - 1  # the first Jacobian is at the start: iteration 0, the caller's own
        if self.on_iteration and k > 0:
            self.on_iteration(k, *self.split(x), value, data, reg)
        if self.log:
            self.log(f"α = {self.model.alpha:.4g}, iteration {k}: J = {value:.6g} "
                     f"(½χ² = {data:.6g}, ½∫|∇m|² = {reg:.4g}; {self.phi.shape[1]} modes)")


def fit_modal(model, beads, m0=None, drift0=None, max_iterations=200, log=None, on_iteration=None, controls=None,
              *, basis, doubled=False, tangent_solver="direct") -> dict:
    """Minimise J (module docstring) at the model's α over the modal
    amplitudes and the drift by scipy's least_squares (trf); the arguments
    and the result as :func:`fibrousx.inverse.field.fit_field`'s (``m0``
    projected onto the basis), with the amplitudes (``coefficients``)."""
    from scipy.optimize import OptimizeResult, least_squares

    misfit = ModalMisfit(model, beads, basis, m0, drift0, doubled, log, on_iteration)
    saved = model.linear_solver
    if tangent_solver == "direct":
        model.linear_solver = direct_solver(model)
    try:
        sol = least_squares(misfit.residuals, misfit.x0, jac=misfit.jacobian, method="trf", tr_solver="exact",
                            ftol=FTOL, xtol=XTOL, gtol=GTOL, max_nfev=max_iterations)
    except _Stalled as exc:
        sol = OptimizeResult(x=misfit.accepted, njev=len(misfit.history), status=0, message=(
            f"{MAX_FAILED_TRIALS + 1} trial steps in a row failed (the last: {exc}); the last iterate stands"))
        if log:
            log(sol.message)
    finally:
        if model.linear_solver is not saved:
            model.linear_solver.destroy()
        model.linear_solver = saved
    misfit.at(sol.x)
    m, d = misfit.split(sol.x)
    data, reg = misfit.terms(sol.x)
    return {"m": m, "drift": d, "data": data, "regularisation": reg, "misfit_history": misfit.history,
            "iterations": int(sol.njev), "evaluations": misfit.evaluations, "success": bool(sol.status > 0),
            "message": str(sol.message), "counts": dict(model.counts), "coefficients": sol.x[:misfit.phi.shape[1]]}
