"""The field control of the inverse problem: the cell-surface displacement
m itself (the Dirichlet data on the cell interface Γ), with a rigid drift
of the bead stage (t, ω; :func:`fibrousx.inverse.model.rigid_motion`) as
nuisance parameters, and the gradient of the regularised misfit with
respect to both, by the adjoint of the discrete equations.

    J(m, t, ω) = ½ Σ_k |(Q_k S u(m)_k + t + ω × x_k − d_k) / σ_k|² + ½ α ∫_Γ |∇_Γ m|² dΓ

(dΓ = 2π r ds in the axisymmetric model; ∇_Γ m = ∇m (I − n⊗n), which on a
facet depends on the facet's DOFs only, so the term is a function of the
interface data alone).  Split the DOFs into free (f) and constrained (c)
ones, u_c = m on Γ.  At a converged state R_f(u) = 0, so
du_f/dm = −K_ff⁻¹ K_fc with K the Jacobian, and

    dJ/dm = (Sᵀ r)_c − K_cf λ_f,   K_ff λ_f = (Sᵀ r)_f,

r the weighted bead residuals pulled back to the model's components: λ
solves the adjoint system with the constrained Jacobian (the one the Newton
solver assembles with the Dirichlet conditions: identity on the constrained
rows and columns, zero right-hand side there; K is symmetric), and the
gradient is the direct term of the beads in cells touching Γ minus the
adjoint's reaction (K λ)_c on the constrained DOFs, assembled as the action
of the unconstrained Jacobian form on λ.  The regularisation adds α times
its own derivative; the drift's gradient is Σ_k (∂(t + ω × x_k)/∂(t, ω))ᵀ r_k.
The gradient is with respect to the DOF values of m on Γ (the ℓ² one); the
Riesz representative in the surface-mass inner product solves
M_Γ G = dJ/dm (:meth:`FieldModel.riesz`), so that an optimiser's steps do
not depend on the surface mesh.  Interface DOFs that another condition also
constrains (the symmetry axis, planes) are not controls.

:func:`fit_field` minimises J at one α with L-BFGS-B in lumped-mass scaled
variables (:class:`ScaledMisfit`), on one global vector (:class:`Controls`:
each rank's owned control DOFs gathered in rank order, the same iteration on
every rank); :mod:`.gauss_newton` does so by Gauss–Newton with the
tangent-linear and adjoint solves of :meth:`FieldModel.tangent` and
:meth:`FieldModel.adjoint`; :mod:`.surface_basis` fits m in the
surface's Laplace–Beltrami modes (the default of ``fibrousx invert``) by
Gauss–Newton with one tangent-linear solve per mode; :mod:`.regularisation`
chooses α.
"""

from __future__ import annotations

import functools

import dolfinx
import dolfinx.fem
import dolfinx.fem.petsc
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from fibrousx import compat
from fibrousx.forms import volume_element
from fibrousx.inverse.model import DRIFT, ROTATION, BeadModel, ForwardFailure, rigid_jacobian, rigid_motion


class FieldModel(BeadModel):
    """Bead displacements as a function of the interface data m (a DOF array
    of the displacement space, of which the control DOFs count) and of the
    stage drift (t, and ω with ``rotation``), with the adjoint gradient of
    the regularised misfit of module docstring; ``x`` in the case's length
    unit, bead data passed to the methods in units of R (the model's)."""

    def __init__(self, case, x, alpha=0.0, rotation=False, **kw):
        super().__init__(case, x, rotation=rotation, **kw)
        problem = self.problem
        owned = problem.V.dofmap.index_map.size_local * problem.V.dofmap.index_map_bs
        interface = np.zeros(len(problem.u.x.array), dtype=bool)
        interface[problem.bcs[0].dof_indices()[0]] = True
        for bc in problem.bcs[1:]:
            interface[bc.dof_indices()[0]] = False
        self.control = interface  # local DOFs (ghosts too) that m sets
        self.owned = owned
        self.nuisance = (*DRIFT, *(ROTATION if rotation else ()))
        mesh = problem.mesh.mesh
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=problem.mesh.facet_tags)(problem.mesh.tag("cell"))
        n = ufl.FacetNormal(mesh)
        weight = volume_element(mesh, problem.axisymmetric)
        self.alpha = float(alpha)
        g = self.g
        P = ufl.Identity(mesh.geometry.dim) - ufl.outer(n, n)
        regulariser = 0.5 * ufl.inner(ufl.grad(g) * P, ufl.grad(g) * P) * weight * ds
        self._regulariser = compat.form(regulariser)
        self._regulariser_gradient = compat.form(ufl.derivative(regulariser, g, ufl.TestFunction(problem.V)))
        #: the regulariser's Hessian ∫_Γ ∇_Γφ:∇_Γψ dΓ (the surface Laplace–Beltrami stiffness, componentwise)
        self.stiffness_form = ufl.derivative(ufl.derivative(regulariser, g, ufl.TestFunction(problem.V)), g,
                                             ufl.TrialFunction(problem.V))
        #: the KSP of the tangent-linear and adjoint solves (None: the Newton solver's own)
        self.linear_solver = None
        self._lam = dolfinx.fem.Function(problem.V)
        self._jacobian_current = False  # solver.A is the Jacobian at the converged state
        jacobian = ufl.derivative(ufl.derivative(problem.energy, problem.u, ufl.TestFunction(problem.V)),
                                  problem.u, ufl.TrialFunction(problem.V))
        self._reaction = compat.form(ufl.action(jacobian, self._lam))
        self._mass_form = ufl.inner(ufl.TrialFunction(problem.V), ufl.TestFunction(problem.V)) * weight * ds
        self._mass = compat.form(self._mass_form)

    # the Dirichlet data is m itself
    def _apply(self, p):
        self.g.x.array[:] = p["m"]

    def _rest(self, p):
        return {"m": np.zeros_like(p["m"])}

    def _describe(self, p):
        largest = self.problem.mesh.mesh.comm.allreduce(np.abs(p["m"][self.control]).max(initial=0.0), op=MPI.MAX)
        return f"a cell-surface displacement of largest component {largest:.4g} (units of R)"

    def _predict(self, p):
        """u ← u + w, K w = 0 with w = Δm on Γ: one linear solve with the
        Jacobian of the last converged state (:meth:`linearise`: assembled
        there unless :meth:`gradient` did, e.g. after a failed solve)."""
        self.linearise()
        solver = self.problem.solver
        b, w = solver.b.duplicate(), solver.b.duplicate()
        self._lifting(p["m"] - self._p["m"], b)
        ksp = self.linear_solver or solver.snes.getKSP()
        ksp.solve(b, w)
        self.counts["linear_solves"] += 1
        if ksp.getConvergedReason() > 0:
            f = dolfinx.fem.Function(self.problem.V)
            w.copy(f.x.petsc_vec)
            f.x.scatter_forward()
            self.problem.u.x.array[:] = self._u + f.x.array
        b.destroy()
        w.destroy()

    def _accept(self, p):
        super()._accept(p)
        self._jacobian_current = False

    def affine(self, contraction):
        """The interface data of an affine contraction (a starting point)."""
        return contraction.epsilon_a * self.G["epsilon_a"] + contraction.epsilon_b * self.G["epsilon_b"]

    def _vector(self, form):
        b = dolfinx.fem.petsc.assemble_vector(form)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        f = dolfinx.fem.Function(self.problem.V)
        b.copy(f.x.petsc_vec)
        f.x.scatter_forward()
        b.destroy()
        return f.x.array.copy()

    def predicted(self, m, drift=None):
        """The model's bead displacements (n, 3, units of R) at the interface
        data m and the drift (t, ω) (None: none)."""
        self.reach({"m": m})
        u = self.map.displacement(self.sampler.values(self.problem.u))
        if drift is None or not len(drift):
            return u
        drift = np.asarray(drift, dtype=float)
        return u + rigid_motion(self.x / self.R, drift[:3], drift[3:] if len(drift) > 3 else None)

    def regularisation(self, m):
        """½ ∫_Γ |∇_Γ m|² dΓ (units of R², α's multiplicand; no forward solve)."""
        saved = self.g.x.array.copy()
        self.g.x.array[:] = m
        try:
            return self.problem.mesh.mesh.comm.allreduce(dolfinx.fem.assemble_scalar(self._regulariser))
        finally:
            self.g.x.array[:] = saved

    def terms(self, m, beads, drift=None):
        """(½ χ², ½ ∫_Γ |∇_Γ m|², r/σ² (n, 3)) at (m, drift): χ² = Σ |r/σ|²
        with r the bead residuals (``beads`` in units of R)."""
        weight = 1.0 if beads.sigma is None else 1.0 / beads.sigma
        r = (self.predicted(m, drift) - beads.u) * weight
        return 0.5 * float(np.sum(r * r)), self.regularisation(m), r * weight

    def misfit(self, m, beads, drift=None):
        """J (module docstring) and r/σ² (n, 3)."""
        data, reg, r = self.terms(m, beads, drift)
        return data + self.alpha * reg, r

    def reach(self, p):
        """:meth:`BeadModel.reach`; a failed solve leaves the Jacobian of
        some iterate in the solver's matrix, so that it must be assembled
        again at the converged state (:meth:`linearise`)."""
        try:
            super().reach(p)
        except ForwardFailure:
            self._jacobian_current = False
            raise

    def restore(self, m, u):
        """The model back at a converged state it held (interface data m,
        displacement DOF array u), without a solve."""
        self._apply({"m": m})
        self.problem.u.x.array[:] = u
        self._accept({"m": np.array(m)})

    def holds(self, m) -> bool:
        """Whether the model's converged state is at the interface data m."""
        same = self._p is not None and np.array_equal(self._p["m"], m)
        return self.problem.mesh.mesh.comm.allreduce(same, op=MPI.LAND)

    def linearise(self):
        """Assemble the constrained Jacobian K at the converged state into
        the solver's matrix, unless it is there already: the tangent-linear
        and adjoint solves that follow (:meth:`tangent`, :meth:`adjoint`)
        reuse it and the preconditioner (or factorisation) the first of them
        builds."""
        if self._jacobian_current:
            return
        problem, solver = self.problem, self.problem.solver
        solver.A.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix(solver.A, solver.J, bcs=problem.bcs)
        solver.A.assemble()
        self.counts["jacobian_assemblies"] += 1
        self._jacobian_current = True

    def _solve(self, b, x, kind):
        """x ← K⁻¹ b with :attr:`linear_solver` (by default the Newton
        solver's KSP) and the matrix :meth:`linearise` assembled (counted as a
        linear solve of ``kind``)."""
        ksp = self.linear_solver or self.problem.solver.snes.getKSP()
        ksp.solve(b, x)
        self.counts["linear_solves"] += 1
        self.counts[kind] = self.counts.get(kind, 0) + 1
        if ksp.getConvergedReason() <= 0:
            raise ForwardFailure(f"the {kind.replace('_', ' ')[:-1]} did not converge (KSP reason "
                                 f"{ksp.getConvergedReason()})")

    def tangent(self, v):
        """(du/dm) v at the beads (n, 3, units of R) for interface data v: the
        tangent-linear solve K w = 0 with w = v on Γ (zero on the other
        constraints) at the linearised state."""
        self.linearise()
        solver = self.problem.solver
        b, w = solver.b.duplicate(), solver.b.duplicate()
        self._lifting(v, b)
        self._solve(b, w, "tangent_solves")
        f = dolfinx.fem.Function(self.problem.V)
        w.copy(f.x.petsc_vec)
        f.x.scatter_forward()
        b.destroy()
        w.destroy()
        return self.map.displacement(self.sampler.values(f))

    def adjoint(self, r):
        """(du/dm)ᵀ applied to the bead vector r (n, 3, r/σ² of
        :meth:`terms` for the misfit's gradient): (Sᵀ r)_c − (K λ)_c with
        K_ff λ_f = (Sᵀ r)_f (module docstring), a DOF array nonzero on the
        control DOFs only."""
        self.linearise()
        problem, solver = self.problem, self.problem.solver
        direct = self.sampler.transpose(np.einsum("nij,ni->nj", self.map.Q, r))
        b = solver.b.duplicate()
        direct.petsc_vec.copy(b)
        compat.set_bc(b, problem.bcs, None, 0.0)  # zero on every constrained DOF
        lam = self._lam
        self._solve(b, lam.x.petsc_vec, "adjoint_solves")
        b.destroy()
        lam.x.scatter_forward()
        out = direct.array - self._vector(self._reaction)
        out[~self.control] = 0.0
        return out

    def regulariser_gradient(self, m):
        """d(½ ∫_Γ |∇_Γ m|²)/dm, linear in m (a DOF array, no solve): also
        the regulariser's Hessian applied to m."""
        saved = self.g.x.array.copy()
        self.g.x.array[:] = m
        try:
            out = self._vector(self._regulariser_gradient)
        finally:
            self.g.x.array[:] = saved
        out[~self.control] = 0.0
        return out

    def gradient(self, m, beads, drift=None):
        """dJ/dm, a DOF array nonzero on the control DOFs only (module docstring)."""
        _, r = self.misfit(m, beads, drift)
        return self.adjoint(r) + self.alpha * self.regulariser_gradient(m)

    def drift_gradient(self, r):
        """dJ/d(t, ω) from r/σ² of :meth:`terms` (module docstring)."""
        return np.einsum("nik,ni->k", rigid_jacobian(self.x / self.R, len(self.nuisance) > 3), r)

    def on_controls(self, form):
        """The PETSc matrix of the compiled bilinear ``form`` restricted to
        this rank's owned control DOFs (rows and columns, global numbering)."""
        A = dolfinx.fem.petsc.assemble_matrix(form)
        A.assemble()
        dofs = np.flatnonzero(self.control[: self.owned]).astype(np.int32)
        start = self.problem.V.dofmap.index_map.local_range[0] * self.problem.V.dofmap.index_map_bs
        rows = PETSc.IS().createGeneral(dofs + start, comm=self.problem.mesh.mesh.comm)
        sub = A.createSubMatrix(rows, rows)
        for obj in (rows, A):
            obj.destroy()
        return sub

    def riesz(self, grad):
        """The representative G of ``grad`` in the surface-mass inner product:
        M_Γ G = grad on the control DOFs (CG, Jacobi)."""
        dofs = np.flatnonzero(self.control[: self.owned])
        Mg = self.on_controls(self._mass)
        rhs = Mg.createVecLeft()
        rhs.array[:] = grad[dofs]
        G = rhs.duplicate()
        ksp = PETSc.KSP().create(self.problem.mesh.mesh.comm)
        ksp.setOperators(Mg)
        ksp.setType("cg")
        ksp.getPC().setType("jacobi")
        ksp.setTolerances(rtol=1e-12)
        ksp.solve(rhs, G)
        out = np.zeros_like(grad)
        out[dofs] = G.array
        f = dolfinx.fem.Function(self.problem.V)
        f.x.array[:] = out
        f.x.scatter_forward()
        for obj in (ksp, G, rhs, Mg):
            obj.destroy()
        return f.x.array.copy()

    @functools.cached_property
    def _lumped_mass(self):
        M = dolfinx.fem.petsc.assemble_matrix(self._mass)
        M.assemble()
        d = M.createVecLeft()
        M.getDiagonal(d)
        f = dolfinx.fem.Function(self.problem.V)
        d.copy(f.x.petsc_vec)
        f.x.scatter_forward()
        M.destroy()
        d.destroy()
        ones = dolfinx.fem.Function(self.problem.V)
        ones.x.array[:] = 1.0
        rows = self._vector(compat.form(ufl.action(self._mass_form, ones)))
        mine = self.control[: self.owned]
        comm = self.problem.mesh.mesh.comm
        total, diagonal = (comm.allreduce(float(a[: self.owned][mine].sum())) for a in (rows, f.x.array))
        return f.x.array * (total / diagonal)

    def lumped_mass(self):
        """The surface mass M_Γ lumped by scaling its diagonal (Hinton, Rock
        and Zienkiewicz) to the total of its row sums over the control DOFs:
        positive on quadratic triangles too, whose vertex row sums vanish
        (assembled once per model)."""
        return self._lumped_mass.copy()


class Controls:
    """The control DOFs of a :class:`FieldModel` as one global vector: each
    rank's owned control DOFs in rank order (the same vector on every rank),
    and the way back to each rank's DOF array (ghosts from their owners)."""

    def __init__(self, model):
        self.model = model
        self.comm = model.problem.mesh.mesh.comm
        self.local = np.flatnonzero(model.control[: model.owned])
        sizes = self.comm.allgather(len(self.local))
        self.offset = int(sum(sizes[: self.comm.rank]))
        self.size = int(sum(sizes))

    def gather(self, array) -> np.ndarray:
        """The control entries of a DOF array, global."""
        return np.concatenate(self.comm.allgather(np.asarray(array)[self.local]))

    def scatter(self, values, base) -> np.ndarray:
        """``base`` (a DOF array) with its control entries set from the global
        ``values``, ghosts included."""
        f = dolfinx.fem.Function(self.model.problem.V)
        f.x.array[:] = base
        f.x.array[self.local] = values[self.offset:self.offset + len(self.local)]
        f.x.scatter_forward()
        return f.x.array.copy()

    def coordinates(self) -> np.ndarray:
        """(x, y, z, component) of each global control DOF: the key that
        matches a checkpoint to the mesh on any number of ranks."""
        V = self.model.problem.V
        bs = V.dofmap.index_map_bs
        x = V.tabulate_dof_coordinates()
        return np.concatenate(self.comm.allgather(
            np.column_stack([x[self.local // bs], self.local % bs]).reshape(-1, 4)))


#: The surface-L² size (units of R times √area) of L-BFGS's first step, which
#: scipy makes of unit length in its variables; the drift's translation (R)
#: and rotation (rad) have the same unit step.
FIRST_STEP = 0.02
#: Bound on each component of the cell-surface displacement, in units of R
#: (the line search's trial steps stay where the forward solve can go).
MAX_DISPLACEMENT = 0.5
#: A trial point of the line search is reached by Newton from the last
#: converged state, without load stepping; one whose forward solve fails gets the
#: value TRIAL_PENALTY (|J| + 1) at the last point evaluated, so that the
#: line search steps back; more than MAX_FAILED_TRIALS in a row end the fit.
TRIAL_PENALTY, MAX_FAILED_TRIALS = 1e3, 5
#: L-BFGS-B's stopping tolerances (relative decrease of J; largest projected
#: gradient component in the scaled variables).
FTOL, GTOL = 1e-10, 1e-8


class ScaledMisfit:
    """J(m, t, ω) (module docstring) at the model's α as a function of the
    optimiser's variables z = (√w m, t, ω) / :data:`FIRST_STEP` on the
    control DOFs (w the lumped surface mass of each, :class:`Controls`:
    one global vector, the same on every rank), so that the Euclidean
    gradient in z is the lumped Riesz gradient and an iteration does not
    depend on the surface mesh's spacing: the glue between the model and a
    scipy optimiser (:func:`fit_field`,
    :func:`fibrousx.inverse.gauss_newton.fit_gauss_newton`).  Starts from
    ``m0`` (a DOF array; by default the case's affine contraction) and
    ``drift0`` (zero); the first point is reached by load stepping, a
    trial point by Newton from the last converged state, and a trial whose
    forward solve fails gets the value :data:`TRIAL_PENALTY` (|J| + 1) at
    the last point evaluated, so that the optimiser steps back (more than
    :data:`MAX_FAILED_TRIALS` in a row end the fit)."""

    def __init__(self, model, beads, m0=None, drift0=None, controls=None, log=None, on_iteration=None):
        self.model, self.beads, self.log, self.on_iteration = model, beads, log, on_iteration
        self.controls = controls = controls or Controls(model)
        self.nd = nd = len(model.nuisance)
        self.scale = np.concatenate([np.sqrt(controls.gather(model.lumped_mass())), np.ones(nd)]) / FIRST_STEP
        self.base = model.affine(model.case.contraction) if m0 is None else np.array(m0, dtype=float)
        self.drift0 = np.zeros(nd) if drift0 is None else np.asarray(drift0, dtype=float)
        self.history, self.evaluations, self.failed = [], 0, 0
        self.last: dict = {}

    def split(self, z):
        """(m as a DOF array, the drift) at z."""
        x = z / self.scale
        return self.controls.scatter(x[:self.controls.size], self.base), x[self.controls.size:]

    def start(self):
        """z at the start (each component of m within ±:data:`MAX_DISPLACEMENT`)."""
        m = np.clip(self.controls.gather(self.base), -MAX_DISPLACEMENT, MAX_DISPLACEMENT)
        return np.concatenate([m, self.drift0]) * self.scale

    def objective(self, z):
        """(J, dJ/dz) at z: one forward solve (none if the model is there),
        one Jacobian assembly and one adjoint solve."""
        if np.array_equal(z, self.last.get("z")):
            return self.last["terms"][0], self.last["grad"]
        model = self.model
        m, d = self.split(z)
        model.load_stepping = "grad" not in self.last  # the first point is reached by load stepping, trials are not
        try:
            data, reg, r = model.terms(m, self.beads, d)
        except ForwardFailure as exc:
            self.failed += 1
            if "grad" not in self.last or self.failed > MAX_FAILED_TRIALS:
                raise
            model.counts["failed_trials"] = model.counts.get("failed_trials", 0) + 1
            if self.log:
                self.log(f"a trial step failed ({exc}); the optimiser steps back")
            return TRIAL_PENALTY * (abs(self.last["terms"][0]) + 1.0), self.last["grad"]
        finally:
            model.load_stepping = True
        self.failed = 0
        grad = np.concatenate([self.controls.gather(model.gradient(m, self.beads, d)),
                               model.drift_gradient(r)]) / self.scale
        self.evaluations += 1
        self.last.update(z=z.copy(), terms=(data + model.alpha * reg, data, reg), grad=grad)
        return data + model.alpha * reg, grad

    def callback(self, z):
        """Record the iterate z (J in the history, ``on_iteration``, the log)."""
        if not np.array_equal(z, self.last.get("z")):
            self.objective(z)
        value, data, reg = self.last["terms"]
        self.history.append(float(value))
        if self.on_iteration:
            self.on_iteration(len(self.history), *self.split(z), value, data, reg)
        if self.log:
            self.log(f"α = {self.model.alpha:.4g}, iteration {len(self.history)}: J = {value:.6g} "
                     f"(½χ² = {data:.6g}, ½∫|∇m|² = {reg:.4g})")

    def result(self, sol) -> dict:
        """What :func:`fit_field` returns, from scipy's result ``sol``."""
        m, d = self.split(sol.x)
        data, reg, _ = self.model.terms(m, self.beads, d)
        return {"m": m, "drift": d, "data": data, "regularisation": reg, "misfit_history": self.history,
                "iterations": int(sol.nit), "evaluations": self.evaluations, "success": bool(sol.success),
                "message": str(sol.message), "counts": dict(self.model.counts)}


def fit_field(model, beads, m0=None, drift0=None, max_iterations=200, log=None, on_iteration=None,
              controls=None) -> dict:
    """Minimise J(m, t, ω) (module docstring) at the model's α over the
    control DOFs and the drift with L-BFGS-B (scipy) in the variables of
    :class:`ScaledMisfit` (starting point, failed trials), each component
    of m within ±:data:`MAX_DISPLACEMENT`; ``on_iteration(k, m, drift, J,
    ½χ², ½∫|∇_Γ m|²)`` after each iteration.  Returns m, the drift, ½χ²,
    ½∫|∇_Γ m|², the misfit history (J per iteration) and the counts."""
    from scipy.optimize import minimize

    misfit = ScaledMisfit(model, beads, m0, drift0, controls, log, on_iteration)
    scale, n = misfit.scale, misfit.controls.size
    box = [(-MAX_DISPLACEMENT * w, MAX_DISPLACEMENT * w) for w in scale[:n]] + [(None, None)] * misfit.nd
    sol = minimize(misfit.objective, misfit.start(), jac=True, method="L-BFGS-B", bounds=box,
                   callback=misfit.callback, options={"maxiter": max_iterations, "ftol": FTOL, "gtol": GTOL})
    return misfit.result(sol)
