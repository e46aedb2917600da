"""Newton's method (PETSc SNES) and load stepping with adaptive increments.

:class:`NewtonSolver` knows forms, a solution Function and Dirichlet
conditions, nothing about cells.  PETSc options pass through under a prefix
(default ``fibrousx_``), so ``-fibrousx_ksp_type gmres`` or an options dict
chooses the linear solver; defaults are LU (MUMPS) in 2D and CG + GAMG with
the rigid-body near-nullspace in 3D, for a nonlinear problem to
Eisenstat–Walker forcing terms of at most 1e-2 (inexact Newton).  Given the total energy Π, SNES has it as its
objective, for the line searches that use one (``bt``, ``cp``) and for trust
regions (``newtontr``); the default takes full Newton steps.

Converged means converged: whatever SNES reports (its tests are absolute or
relative to the first residual of a step, and an option can loosen them),
a solve counts as converged only if (:meth:`NewtonSolver.check`) the
residual on the free DOFs is at most :data:`RESIDUAL_TOLERANCE` of the
reaction on the constrained DOFs, and the correction a further Newton step
would make at most :data:`UPDATE_TOLERANCE` of the largest displacement.
Both are ratios of like quantities, so they do not depend on the units of
the problem.  Otherwise the solve counts as diverged (reason
``REFUSED_RESIDUAL`` or ``REFUSED_UPDATE``) and load stepping cuts back.

SNES stops by the same criterion (:meth:`NewtonSolver._converged`, reason
``CONVERGED_RELATIVE_TO_REACTION``): the free residual at most
:data:`RESIDUAL_TOLERANCE` of the reaction, the Dirichlet data met and the
next correction predicted from the last two at most
:data:`UPDATE_TOLERANCE` of the displacement; so an inexact linear solve
(Eisenstat–Walker forcing terms) cannot end SNES at a state the check then
refuses on its residual.  Given ``snes_atol``, ``snes_rtol``, ``snes_stol``
or ``snes_convergence_test``, SNES uses its own tests instead.  The check
stays the final guard (its correction is a linear solve of its own, to the
linear solver's tolerance).
"""

from __future__ import annotations

import itertools
import math
import time
import weakref
from dataclasses import dataclass, field

import dolfinx
import dolfinx.fem.petsc
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from fibrousx import compat, petsc_options
from fibrousx.errors import UserError

_counter = itertools.count()

#: Largest accepted ‖R_free‖₂ / ‖R_D‖₂ (free-DOF residual / reaction); the
#: converged solves of the cell tests reach at most 7.7e-10.
RESIDUAL_TOLERANCE = 1e-8
#: Largest accepted ‖δ‖∞ / ‖u‖∞ (the next Newton correction / displacement);
#: the converged solves of the cell tests reach at most 4.0e-10.
UPDATE_TOLERANCE = 1e-8

_SNES_REASONS = {v: k for k, v in vars(PETSc.SNES.ConvergedReason).items() if isinstance(v, int)}
_KSP_REASONS = {v: k for k, v in vars(PETSc.KSP.ConvergedReason).items() if isinstance(v, int)}
#: SNES's own tests, used instead of the check's criterion when one of these is given.
SNES_TOLERANCES = ("snes_atol", "snes_rtol", "snes_stol", "snes_convergence_test")
CONVERGED_RELATIVE_TO_REACTION = "CONVERGED_RELATIVE_TO_REACTION"


class SolverOptionsError(UserError):
    """PETSc options ([solver.petsc] or -fibrousx_… on the command line) that
    PETSc refuses."""


class ConvergenceError(RuntimeError):
    """Load stepping could not reach the full load."""


class LinearSolveError(RuntimeError):
    """A linear solve outside SNES (the linearised step of
    :meth:`NewtonSolver.linearised` or the step onto the Dirichlet data)
    stopped without converging; the message names the KSP's reason."""


def take_petsc_options(argv, prefix="fibrousx_"):
    """Move ``-fibrousx_<option> [value]`` arguments from ``argv`` into the
    PETSc options database; returns the remaining arguments."""
    rest, db, i = [], PETSc.Options(), 0
    while i < len(argv):
        arg = argv[i]
        if arg.startswith("-" + prefix):
            has_value = i + 1 < len(argv) and not (argv[i + 1].startswith("-") and not _is_number(argv[i + 1]))
            db[arg[1:]] = argv[i + 1] if has_value else ""
            i += 2 if has_value else 1
        else:
            rest.append(arg)
            i += 1
    return rest


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def default_options(gdim: int, linear: bool, given=None) -> dict:
    """The default PETSc options for ``gdim`` and a (non)linear problem,
    beside the ``given`` ones (their SNES and line search types decide
    whether the linear solves are inexact)."""
    given = given or {}
    snes_type = given.get("snes_type") or ("ksponly" if linear else "newtonls")
    opts = {
        "snes_type": snes_type,
        "snes_linesearch_type": "basic",  # full steps; a diverged step is cut back
        "snes_rtol": 1e-10,
        "snes_atol": 1e-10,
        "snes_stol": 1e-10,  # round-off floors the residual on large domains
        "snes_max_it": 30,
        "snes_divergence_tolerance": 1e8,
    }
    if gdim == 2:
        opts.update({"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"})
    else:
        # CG + GAMG; for a nonlinear problem inexact Newton, CG to the
        # Eisenstat–Walker forcing terms capped at 1e-2 (ksp_rtol 1e-8 for the
        # linearised step and the check's correction).  Safe since SNES stops
        # by the check's criterion: at 35 349 DOFs (benchmarks/bench_3d.py) 426
        # CG iterations against 1 440 to 1e-8, 19 Newton iterations for 20,
        # the field the same to 1.3e-12, no state refused.  Before, SNES's
        # relative test (1e-10 of a step's first residual, which the Dirichlet
        # data dominate) stopped at free residuals 2.7e-8–1.3e-7 of the reaction
        # at 318 k DOFs and the check refused five steps in a row.
        opts.update({"ksp_type": "cg", "ksp_rtol": 1e-8, "ksp_max_it": 1000, "pc_type": "gamg",
                     "pc_gamg_coarse_eq_limit": 1000, "mg_levels_ksp_type": "chebyshev",
                     "mg_levels_pc_type": "jacobi", "mg_levels_esteig_ksp_type": "cg"})
        # Only with full Newton steps: a trust region's inexact steps stalled
        # (DIVERGED_TR_DELTA on the committed octant of tests/test_solver_options.py),
        # and the energy backtracking's (bt) did under mpirun -n 2 (DIVERGED_MAX_IT).
        if snes_type == "newtonls" and given.get("snes_linesearch_type", "basic") == "basic":
            opts.update({"snes_ksp_ew": "true", "snes_ksp_ew_rtol0": 1e-2, "snes_ksp_ew_rtolmax": 1e-2})
    return opts


def rigid_body_modes(V):
    """Translations and rotations of a 3D vector space: (PETSc nullspace,
    the dolfinx vectors that own its memory)."""
    x = V.tabulate_dof_coordinates()
    n = V.dofmap.index_map.size_local
    bs = V.dofmap.index_map_bs
    vecs = [dolfinx.la.vector(V.dofmap.index_map, bs) for _ in range(6)]
    basis = [v.array.reshape(-1, bs)[:n] for v in vecs]
    for i in range(3):
        basis[i][:, i] = 1.0
    X = x[:n]
    basis[3][:, 0], basis[3][:, 1] = -X[:, 1], X[:, 0]
    basis[4][:, 0], basis[4][:, 2] = X[:, 2], -X[:, 0]
    basis[5][:, 2], basis[5][:, 1] = X[:, 1], -X[:, 2]
    dolfinx.la.orthonormalize(vecs)
    return PETSc.NullSpace().create(vectors=[v.petsc_vec for v in vecs], comm=V.mesh.comm), vecs


def _forget_options(names):
    db = PETSc.Options()
    for name in names:
        db.delValue(name)


@dataclass
class SolveResult:
    """One solve: ``reason`` is SNES's (e.g. ``"CONVERGED_FNORM_RELATIVE"``),
    or ``"REFUSED_RESIDUAL"`` / ``"REFUSED_UPDATE"`` when SNES reported
    convergence and the check refused it (``message`` says why, with both
    numbers); ``residual`` and ``update`` are the checked ratios;
    ``linear_iterations`` those of SNES's linear solves (all of them, when
    a refused state was iterated on)."""

    converged: bool
    iterations: int
    reason: str
    residual_norms: list = field(default_factory=list)
    residual: float = math.nan
    update: float = math.nan
    message: str = ""
    linear_iterations: int = 0


def _reason_name(reason: int) -> str:
    return _SNES_REASONS.get(reason, str(reason))


class NewtonSolver:
    """SNES on R(u) = 0 with Jacobian J and Dirichlet conditions ``bcs``."""

    def __init__(self, residual, jacobian, u, bcs, *, linear=False, prefix="fibrousx_", options=None,
                 residual_tolerance=RESIDUAL_TOLERANCE, update_tolerance=UPDATE_TOLERANCE, energy=None):
        self.u, self.bcs = u, bcs
        self.residual_tolerance, self.update_tolerance = residual_tolerance, update_tolerance
        self.R, self.J = compat.form(residual), compat.form(jacobian)
        comm = u.function_space.mesh.comm
        self.b = compat.create_vector(self.R)
        self.A = dolfinx.fem.petsc.create_matrix(self.J)
        self.x = self.b.duplicate()
        self._r, self._dx = self.b.duplicate(), self.b.duplicate()  # for the check
        self._R, self._R_at = self.b.duplicate(), self.b.duplicate()  # R(x) without Dirichlet conditions, its x
        self._R_fresh = False
        self._check_failure = ""  # why the check's linear solve failed, if it did
        owned = self.b.getLocalSize()  # local DOF numbers: the owned ones first, then the ghosts
        self._free = np.ones(owned, dtype=bool)  # owned DOFs without a Dirichlet condition
        for bc in bcs:
            dofs = bc.dof_indices()[0]
            self._free[dofs[dofs < owned]] = False
        gdim = u.function_space.mesh.geometry.dim
        if gdim == 3:
            nullspace, self._modes = rigid_body_modes(u.function_space)
            self.A.setNearNullSpace(nullspace)
        # Defaults go under a private prefix, so solvers never see each
        # other's; options the user set under ``prefix`` override them.
        self.prefix = f"{prefix}{next(_counter)}_"
        db = PETSc.Options()
        user = petsc_options.given(prefix)
        defaults = default_options(gdim, linear, {**(options or {}), **user})
        self._options = {**defaults, **(options or {}), **user}
        for k, v in self._options.items():
            db[self.prefix + k] = v
        # The private copies leave the options database with the solver (so
        # PETSc does not report the ones a solver type ignores, and no later
        # solver mistakes them for the user's); the user's own options stay,
        # read once here so PETSc does not call them unused.
        self._cleanup = weakref.finalize(self, _forget_options, [self.prefix + k for k in self._options])
        for k in user:
            db.getString(prefix + k)
        self.snes = PETSc.SNES().create(comm)
        self.snes.setOptionsPrefix(self.prefix)
        self.snes.setFunction(self._residual, self.b)
        self.snes.setJacobian(self._jacobian, self.A)
        self.options_from_command_line = user
        try:  # an unknown solver type or a malformed value: PETSc refuses it here, on every rank alike
            self.snes.setFromOptions()
            self.snes.getKSP().setFromOptions()
        except PETSc.Error as exc:
            self.destroy()
            given = {**(options or {}), **user}
            raise SolverOptionsError(f"PETSc refused the solver options {given or self._options}: "
                                     f"{' '.join(str(exc).split())[:300]}") from None
        self._norms = []
        self.snes.setMonitor(lambda snes, it, norm: self._norms.append(float(norm)))
        self._energy, self._Pi = energy, None  # compiled when a line search first asks for it
        self.kind = kind = self._options["snes_type"]  # SNES's type: "newtonls", "ksponly" (one linear solve), …
        search = self._options.get("snes_linesearch_type")
        self._lift = energy is not None and (kind == "newtontr" or (kind == "newtonls" and search != "basic"))
        if energy is not None:
            self.snes.setObjective(self._objective)
        self._own_test = kind != "ksponly" and not any(k in {**(options or {}), **user} for k in SNES_TOLERANCES)
        if self._own_test:
            self.snes.setConvergenceTest(self._converged)

    def _residual(self, snes, x, b):
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        x.copy(self.u.x.petsc_vec)
        self.u.x.scatter_forward()
        with b.localForm() as bl:
            bl.set(0.0)
        dolfinx.fem.petsc.assemble_vector(b, self.R)
        with b.localForm() as bl, self._R.localForm() as Rl:  # for the convergence test, before the lifting
            bl.copy(Rl)
        x.copy(self._R_at)
        self._R_fresh = True
        dolfinx.fem.petsc.apply_lifting(b, [self.J], bcs=[self.bcs], x0=[x], alpha=-1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        compat.set_bc(b, self.bcs, x, -1.0)

    def _converged(self, snes, it, norms):
        """SNES's convergence test: the check's criterion (module docstring)
        at SNES's iterate x_k after k ≥ 1 Newton steps y_1 … y_k.  The free
        residual relative to the reaction is the check's own number; the
        update test takes the larger of the Dirichlet data's miss ‖x − g‖∞
        on the constrained DOFs and the next correction predicted from the
        last two at Newton's quadratic rate, ‖y_k‖∞ θ² with θ = min(1,
        ‖y_k‖∞ / ‖y_{k−1}‖∞) (‖y_1‖∞ itself after one), both relative to
        max(‖x‖∞, ‖g‖∞).  (Deuflhard's linear-rate estimate ‖y_k‖∞ θ cost
        the 35 349-DOF octant of benchmarks/bench_3d.py 2 Newton iterations
        more than SNES's old tests, 22 for 20, where the check's correction
        was already 7.6e-10.)  Divergence as in
        SNES's own test: a residual norm not finite or above
        ``snes_divergence_tolerance`` times the first."""
        fnorm = norms[2]
        if it == 0:
            self._first_norm, self._last_update = fnorm, None
        if not math.isfinite(fnorm):
            return PETSc.SNES.ConvergedReason.DIVERGED_FNORM_NAN
        dtol = float(self._options["snes_divergence_tolerance"])
        if it > 0 and dtol > 0 and fnorm > dtol * self._first_norm:
            return PETSc.SNES.ConvergedReason.DIVERGED_DTOL
        if it == 0:  # no correction yet to test
            return PETSc.SNES.ConvergedReason.ITERATING
        x = snes.getSolution()
        if not (self._R_fresh and self._R_at.equal(x)):  # a line search's last residual was at another state
            self._residual(snes, x, self._r)
        self._R_fresh = False  # its ghosts are added below, once
        residual = self._free_to_reaction(self._R)
        y = snes.getSolutionUpdate().norm(PETSc.NormType.NORM_INFINITY)
        previous, self._last_update = self._last_update, y
        predicted = y * min(1.0, _ratio(y, previous)) ** 2 if previous is not None else y
        held = ~self._free
        xa, fa = x.array_r, snes.getFunction()[0].array_r  # the function is x − g on the constrained DOFs
        local = [np.max(np.abs(xa), initial=0.0), np.max(np.abs(xa[held] - fa[held]), initial=0.0),
                 np.max(np.abs(fa[held]), initial=0.0)]
        largest = np.empty(3)
        self.u.function_space.mesh.comm.Allreduce(np.array(local), largest, op=MPI.MAX)
        xmax, gmax, miss = largest
        update = _ratio(max(miss, predicted), max(xmax, gmax))
        if residual <= self.residual_tolerance and update <= self.update_tolerance:
            return PETSc.SNES.ConvergedReason.CONVERGED_FNORM_RELATIVE
        return PETSc.SNES.ConvergedReason.ITERATING

    def _reason(self, code) -> str:
        """The name of SNES's reason ``code``."""
        if self._own_test and code == PETSc.SNES.ConvergedReason.CONVERGED_FNORM_RELATIVE:
            return CONVERGED_RELATIVE_TO_REACTION
        return _reason_name(code)

    def _free_to_reaction(self, r) -> float:
        """‖R_free‖₂ / ‖R_D‖₂ of ``r``, the residual assembled without
        Dirichlet conditions (each rank's contributions: their ghosts are
        added here)."""
        r.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        values = r.array_r
        free, held = self.u.function_space.mesh.comm.allreduce(
            np.array([values[self._free] @ values[self._free], values[~self._free] @ values[~self._free]]))
        return _ratio(math.sqrt(free), math.sqrt(held))

    def _objective(self, snes, x):
        """The total energy Π at ``x`` (SNES's objective for line searches)."""
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        x.copy(self.u.x.petsc_vec)
        self.u.x.scatter_forward()
        if self._Pi is None:
            self._Pi = compat.form(self._energy)
        return self.u.function_space.mesh.comm.allreduce(dolfinx.fem.assemble_scalar(self._Pi))

    def _jacobian(self, snes, x, A, P):
        A.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix(A, self.J, bcs=self.bcs)
        A.assemble()

    def solve(self) -> SolveResult:
        """Newton from the current ``u``, then the check of the module
        docstring; a failed or refused solve leaves ``u`` as it was.

        SNES stops by the check's criterion, but its update test is a
        prediction (the check solves for the correction), and under SNES's
        own tests its relative tolerance is relative to the first residual
        of the step, which after a large increment can be 10³ times the
        reaction: SNES may then stop one iteration short of the check.  A
        state SNES calls converged and the check refuses is therefore
        iterated on (SNES again from there, within ``snes_max_it``
        iterations in all) while that takes at least one more iteration,
        rather than thrown away.  A linear solve that fails is a failed
        solve (``DIVERGED_LINEAR_SOLVE``, the message naming the KSP's
        reason)."""
        self._norms = []
        start = self.u.x.array.copy()
        self.u.x.petsc_vec.copy(self.x)
        try:
            iterations = lifted = self._meet_dirichlet_data()
        except LinearSolveError as exc:
            self.u.x.array[:] = start
            return SolveResult(False, 1, "DIVERGED_LINEAR_SOLVE", list(self._norms), message=str(exc))
        max_it = int(self._options["snes_max_it"])
        resumed, linear = False, 0
        while True:
            first = len(self._norms)
            self.snes.solve(None, self.x)
            if resumed:  # SNES's iteration 0 repeats the norm the last solve ended with
                del self._norms[first]
            done = self.snes.getIterationNumber()
            code = self.snes.getConvergedReason()
            linear += self.snes.getLinearSolveIterations()
            result = SolveResult(code > 0 and all(np.isfinite(self._norms)), iterations + done, self._reason(code),
                                 list(self._norms), linear_iterations=linear)
            if result.converged:
                self.x.copy(self.u.x.petsc_vec)
                self.u.x.scatter_forward()
                self._check(result, done + lifted)  # the Jacobian last assembled is at x if that is > 0
            elif code == PETSc.SNES.ConvergedReason.DIVERGED_LINEAR_SOLVE:
                result.message = self._linear_failure(f"Newton iteration {iterations + done + 1}")
            iterations, lifted, resumed = result.iterations, 0, True
            if (result.converged or not result.reason.startswith("REFUSED") or done == 0
                    or iterations >= max_it or self.kind == "ksponly"):
                break
            self.snes.setTolerances(rtol=float(self._options["snes_rtol"]), max_it=max_it - iterations)
        self.snes.setTolerances(rtol=float(self._options["snes_rtol"]), max_it=max_it)
        if not result.converged:  # the residual callback wrote the iterates into u
            self.u.x.array[:] = start  # with its ghosts
        return result

    def _meet_dirichlet_data(self) -> int:
        """For a line search other than ``basic`` or a trust region, given
        the energy: one full Newton step from ``x`` if it misses the Dirichlet
        data g (the first step from a converged state moves g), so that SNES
        starts from an admissible state and compares energies of admissible
        states only (damping a step that moves g inverts elements at the
        cell).  SNES's relative tolerance is rescaled to stay relative to the
        residual before this step.  Returns the number of steps (0 or 1)."""
        if not self._lift:
            return 0
        d = self._dx
        d.set(0.0)
        compat.set_bc(d, self.bcs, self.x, 1.0)  # g − x at the constrained DOFs
        if d.norm(PETSc.NormType.NORM_INFINITY) == 0:
            return 0
        first = self._newton_step("the step onto the Dirichlet data")
        self._residual(self.snes, self.x, self.b)  # SNES's relative test: relative to the first residual still
        self.snes.setTolerances(rtol=float(self._options["snes_rtol"]) * _ratio(first, self.b.norm()))
        return 1

    def _newton_step(self, what) -> float:
        """One full Newton step on ``x`` (a fresh Jacobian, its linear solve
        to ``ksp_rtol``), landing exactly on the Dirichlet data; returns the
        residual norm before it.  Raises
        :class:`LinearSolveError` (naming ``what``) if the linear solve
        stops without converging, leaving ``x`` as it was."""
        self._residual(self.snes, self.x, self.b)
        self._norms.append(self.b.norm())
        self._jacobian(self.snes, self.x, self.A, self.A)
        ksp = self.snes.getKSP()
        ksp.setOperators(self.A)
        self._solve_tightly(self.b, self._dx)
        if ksp.getConvergedReason() < 0:
            raise LinearSolveError(self._linear_failure(what))
        self.x.axpy(-1.0, self._dx)
        compat.set_bc(self.x, self.bcs, None, 1.0)  # exactly g, whatever the linear solver's tolerance
        return self._norms[-1]

    def linearised(self) -> np.ndarray:
        """The state one Newton step from ``u`` at the current load (from a
        stress-free ``u``: the small-strain solution), with its ghosts;
        ``u`` is left as it was.  Raises :class:`LinearSolveError` if the
        linear solve stops without converging."""
        self._norms = []
        start = self.u.x.array.copy()
        self.u.x.petsc_vec.copy(self.x)
        try:
            self._newton_step("the linearised step")
            self.x.copy(self.u.x.petsc_vec)
            self.u.x.scatter_forward()
            step = self.u.x.array.copy()
        finally:
            self.u.x.array[:] = start  # the residual callback wrote x into u
        return step

    def _solve_tightly(self, b, x):
        """The KSP's solve of ``b`` into ``x`` to the linear solver's own
        tolerance (``ksp_rtol``), not to SNES's last Eisenstat–Walker forcing
        term, which stays on for SNES's next solve."""
        ksp = self.snes.getKSP()
        ew = self.snes.getUseEW()
        if ew:
            self.snes.setUseEW(False)
            ksp.setTolerances(rtol=float(self._options.get("ksp_rtol", 1e-8)))
        ksp.solve(b, x)
        self.snes.setUseEW(ew)

    def _linear_failure(self, what) -> str:
        """Why the KSP's last solve failed, in ``what``."""
        ksp = self.snes.getKSP()
        reason = ksp.getConvergedReason()
        return (f"the linear solver ({ksp.getType()}, preconditioner {ksp.getPC().getType()}) stopped with "
                f"{_KSP_REASONS.get(reason, str(reason))} after {ksp.getIterationNumber()} iterations in {what}")

    def check(self, iterations) -> tuple[float, float]:
        """(‖R_free‖₂ / ‖R_D‖₂, ‖δ‖∞ / max(‖u‖∞, ‖g‖∞)) at the current ``u``.

        R is the residual assembled without Dirichlet conditions, R_D its
        entries at the constrained DOFs (the reaction, the force that holds
        them: nonzero unless u is stress-free), R_free the rest.  δ is the
        simplified Newton correction J⁻¹ R(u) with the Jacobian SNES last
        factorised (at u after 0 iterations), Deuflhard's error estimate of
        u, where the last Newton update estimates the error of the iterate
        before it (a linear problem solved in one step has a last update of
        all of u, and no error).  At the constrained DOFs δ = g − u, so a state that
        misses the Dirichlet data g fails.  Norms over the owned DOFs of all
        ranks; a ratio with a zero denominator is 0 if its numerator is 0,
        else inf, as is the correction if its linear solve fails (the
        refusal's message then names the KSP's reason).
        """
        r, dx = self._r, self._dx
        with r.localForm() as local:
            local.set(0.0)
        dolfinx.fem.petsc.assemble_vector(r, self.R)
        residual = self._free_to_reaction(r)
        dx.set(0.0)
        compat.set_bc(dx, self.bcs, None, 1.0)
        scale = max(dx.norm(PETSc.NormType.NORM_INFINITY), self.x.norm(PETSc.NormType.NORM_INFINITY))
        self._residual(self.snes, self.x, r)
        if iterations == 0:
            self._jacobian(self.snes, self.x, self.A, self.A)
        ksp = self.snes.getKSP()
        ksp.setOperators(self.A)  # a composed SNES (ngmres, qn with a Newton npc) factorised J in its npc's KSP
        self._solve_tightly(r, dx)
        failed = ksp.getConvergedReason() < 0
        self._check_failure = self._linear_failure("the check's correction") if failed else ""
        correction = math.inf if failed else dx.norm(PETSc.NormType.NORM_INFINITY)
        return residual, _ratio(correction, scale)

    def _check(self, result, iterations):
        result.residual, result.update = self.check(iterations)
        failed = [name for name, value, tolerance in (("residual", result.residual, self.residual_tolerance),
                                                      ("update", result.update, self.update_tolerance))
                  if not value <= tolerance]
        if failed:
            result.converged = False
            result.reason = f"REFUSED_{failed[0].upper()}"
            checks = " and ".join(failed) + (" checks" if len(failed) > 1 else " check")
            result.message = (f"SNES reported {self._reason(self.snes.getConvergedReason())}, but the {checks} "
                              f"failed: free-DOF residual {result.residual:.3g} of the reaction (tolerance "
                              f"{self.residual_tolerance:g}), next Newton correction {result.update:.3g} of the "
                              f"displacement (tolerance {self.update_tolerance:g})"
                              + (f"; {self._check_failure}" if self._check_failure else ""))

    def destroy(self):
        self._cleanup()
        for obj in (self.snes, self.A, self.b, self.x, self._r, self._dx, self._R, self._R_at):
            obj.destroy()


def _ratio(a, b):
    return a / b if b > 0 else (0.0 if a == 0 else math.inf)


@dataclass
class Step:
    """One load step (a failed attempt too), with its :class:`SolveResult`'s
    reason, checked ratios and message."""

    load: float
    increment: float
    converged: bool
    iterations: int
    reason: str
    seconds: float
    residual_norms: list
    residual: float
    update: float
    message: str
    #: The element degree of the problem that solved it, where that is not
    #: the problem's own (the P1 steps of a nested solve,
    #: :meth:`fibrousx.problem.CellProblem.solve`); None otherwise.
    degree: int | None = None

    @classmethod
    def of(cls, load, increment, result: SolveResult, seconds) -> Step:
        """The step to ``load`` by ``increment`` that ``result`` solved."""
        return cls(load, increment, result.converged, result.iterations, result.reason, seconds,
                   result.residual_norms, result.residual, result.update, result.message)


def continuation(solver, set_load, *, initial_increment=0.25, min_increment=1e-3, max_increment=0.5,
                 growth=1.5, easy_iterations=5, report=None, relax=None, stretch=None, max_stretch_change=None):
    """Raise the load factor from 0 to 1 in adaptive increments.

    ``set_load(t)`` sets the Dirichlet data for load factor t.  Each step
    starts from the secant extrapolation of the last two converged states.  An increment
    grows by ``growth`` after a step that took ≤ ``easy_iterations`` Newton
    iterations, is halved after a divergence (the solver restarts from the last
    converged state), and the run stops with :class:`ConvergenceError` below
    ``min_increment``, unless ``relax(solver)`` (tried once there, at the
    failed load, from the last converged state) gets past it, e.g. across a
    snap-through; its result counts as the step's.  Returns the list of
    :class:`Step` (failed ones too).

    Step control on the largest stretch: given ``stretch()`` (the largest
    principal stretch λ1, Eq. 2, at sample points of the current ``u``, this
    rank's) and ``max_stretch_change`` Δ, the first step is predicted by the
    linearised state (one Newton step from the start at the initial
    increment); if that changes λ1 anywhere by more than Δ, the increment
    is shortened in proportion (not below ``min_increment``) before it is
    attempted, and the step starts from the linearised state scaled to it
    (one Newton iteration of the step).  The linearised state is linear in
    the increment (the load enters linearly), so it is computed once: a
    retry of the first step starts from it scaled to the shorter increment.
    A linearised step whose linear solve fails is a failed attempt (reason
    ``DIVERGED_LINEAR_SOLVE``, the message naming the KSP's reason), cut
    back like any other, and the retries start from the last converged
    state.  After every converged step the
    increment then grows by ``growth`` whatever the iterations, and a step
    that would leave less than half of itself to the full load is
    stretched to it (a last step costs about as many iterations, however
    short).  With Δ the
    distance of the fibres' switch-on from λ = 1, the first step stays below
    it (where the linearised state overshoots into the stiff fibre law,
    Newton needs 17 iterations on the α = 2/3 spheroid; below it, 3) and
    the rest is crossed in a few long steps.  (Bounding every step's secant-predicted
    change as well cost more: at Δ = 0.05, 35 and 64 Newton iterations on
    the sphere and spheroid of benchmarks/bench_newton.py instead of 19 and
    30, since the switch-on front takes about 7 iterations per step,
    however short.)
    """
    u = solver.u
    comm = u.function_space.mesh.comm
    saved = u.x.array.copy()
    previous, t_previous = None, None  # the converged state before ``saved``
    t, dt, steps = 0.0, min(initial_increment, 1.0), []
    controlled = stretch is not None and max_stretch_change is not None
    linear = None  # the first step's linearised change per unit load; False if its linear solve failed
    if controlled:
        at_start = stretch()

    def change(state):
        """Largest change of λ1 from the last converged state to ``state``."""
        u.x.array[:] = state
        local = np.max(np.abs(stretch() - at_start), initial=0.0)
        u.x.array[:] = saved
        return comm.allreduce(local, op=MPI.MAX)

    while t < 1.0 - 1e-12:
        dt = min(dt, 1.0 - t)
        extra, direction, res = 0, None, None
        tic = time.perf_counter()
        if previous is not None:  # secant predictor from the last two converged states
            direction = (saved - previous) / (t - t_previous)
        elif controlled and linear is None:  # the first step: the linearised state, once
            set_load(t + dt)
            extra = 1
            try:
                linear = (solver.linearised() - saved) / dt
            except LinearSolveError as exc:
                linear, res = False, SolveResult(False, extra, "DIVERGED_LINEAR_SOLVE", message=str(exc))
        if previous is None and controlled and linear is not False:  # shortened to the bound
            direction = linear
            predicted = change(saved + dt * direction)
            if predicted > max_stretch_change:  # never below the smallest increment
                dt = max(dt * max_stretch_change / predicted, min(min_increment, dt))
        if res is None:
            if direction is not None:
                u.x.array[:] = saved + dt * direction
            set_load(t + dt)
            res = solver.solve()
            res.iterations += extra
        if not res.converged and relax is not None and dt / 2 < min_increment:
            u.x.array[:] = saved
            res = relax(solver)
        steps.append(Step.of(t + dt, dt, res, time.perf_counter() - tic))
        if report:
            report(steps[-1])
        if res.converged:
            previous, t_previous = saved.copy(), t
            t += dt
            saved[:] = u.x.array
            if controlled or res.iterations <= easy_iterations:
                dt = min(dt * growth, max_increment)
            if controlled and 1.0 - t - dt < dt / 2:  # no sliver of a last step
                dt = min(1.0 - t, max_increment)
        else:
            u.x.array[:] = saved
            dt /= 2
            if dt < min_increment:
                set_load(t)
                raise ConvergenceError(
                    f"load stepping stopped at load factor {t:.4g}: increment {dt:.3g} below the minimum "
                    f"{min_increment:g} after {len(steps)} attempt{'s' if len(steps) != 1 else ''} "
                    f"(last: {res.message or res.reason})")
    return steps
