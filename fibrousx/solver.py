"""Newton's method (PETSc SNES) and load stepping with adaptive increments.

:class:`NewtonSolver` knows forms, a solution Function and Dirichlet
conditions, nothing about cells.  PETSc options pass through under a prefix
(default ``fibrousx_``), so ``-fibrousx_ksp_type gmres`` or an options dict
chooses the linear solver; defaults are LU (MUMPS) in 2D and CG + GAMG with
the rigid-body near-nullspace in 3D.
"""

from __future__ import annotations

import itertools
import time
import weakref
from dataclasses import dataclass, field

import dolfinx
import dolfinx.fem.petsc
import numpy as np
from petsc4py import PETSc

from fibrousx import compat

_counter = itertools.count()


class ConvergenceError(RuntimeError):
    """Load stepping could not reach the full load."""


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


def default_options(gdim: int, linear: bool) -> dict:
    opts = {
        "snes_type": "ksponly" if linear else "newtonls",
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
        opts.update({"ksp_type": "cg", "ksp_rtol": 1e-8, "ksp_max_it": 1000, "pc_type": "gamg",
                     "pc_gamg_coarse_eq_limit": 1000, "mg_levels_ksp_type": "chebyshev",
                     "mg_levels_pc_type": "jacobi", "mg_levels_esteig_ksp_type": "cg"})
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
    converged: bool
    iterations: int
    reason: int
    residual_norms: list = field(default_factory=list)


class NewtonSolver:
    """SNES on R(u) = 0 with Jacobian J and Dirichlet conditions ``bcs``."""

    def __init__(self, residual, jacobian, u, bcs, *, linear=False, prefix="fibrousx_", options=None):
        self.u, self.bcs = u, bcs
        self.R, self.J = compat.form(residual), compat.form(jacobian)
        comm = u.function_space.mesh.comm
        self.b = compat.create_vector(self.R)
        self.A = dolfinx.fem.petsc.create_matrix(self.J)
        self.x = self.b.duplicate()
        gdim = u.function_space.mesh.geometry.dim
        if gdim == 3:
            nullspace, self._modes = rigid_body_modes(u.function_space)
            self.A.setNearNullSpace(nullspace)
        # Defaults go under a private prefix, so solvers never see each
        # other's; options the user set under ``prefix`` override them.
        self.prefix = f"{prefix}{next(_counter)}_"
        db = PETSc.Options()
        user = {k[len(prefix):]: v for k, v in db.getAll().items()
                if k.startswith(prefix) and not k[len(prefix):][:1].isdigit()}
        defaults = default_options(gdim, linear)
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
        self.snes.setFromOptions()
        self.snes.getKSP().setFromOptions()
        self._norms = []
        self.snes.setMonitor(lambda snes, it, norm: self._norms.append(float(norm)))

    def _residual(self, snes, x, b):
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        x.copy(self.u.x.petsc_vec)
        self.u.x.scatter_forward()
        with b.localForm() as bl:
            bl.set(0.0)
        dolfinx.fem.petsc.assemble_vector(b, self.R)
        dolfinx.fem.petsc.apply_lifting(b, [self.J], bcs=[self.bcs], x0=[x], alpha=-1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        compat.set_bc(b, self.bcs, x, -1.0)

    def _jacobian(self, snes, x, A, P):
        A.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix(A, self.J, bcs=self.bcs)
        A.assemble()

    def solve(self) -> SolveResult:
        """Newton from the current ``u``; a failed solve leaves ``u`` as it was."""
        self._norms = []
        start = self.u.x.array.copy()
        self.u.x.petsc_vec.copy(self.x)
        self.snes.solve(None, self.x)
        reason = self.snes.getConvergedReason()
        ok = reason > 0 and all(np.isfinite(self._norms))
        if ok:
            self.x.copy(self.u.x.petsc_vec)
        else:  # the residual callback wrote the iterates into u
            self.u.x.array[:] = start
        self.u.x.scatter_forward()
        return SolveResult(ok, self.snes.getIterationNumber(), reason, list(self._norms))

    def destroy(self):
        self._cleanup()
        for obj in (self.snes, self.A, self.b, self.x):
            obj.destroy()


@dataclass
class Step:
    load: float
    increment: float
    converged: bool
    iterations: int
    reason: int
    seconds: float
    residual_norms: list


def continuation(solver, set_load, *, initial_increment=0.25, min_increment=1e-3, max_increment=0.5,
                 growth=1.5, easy_iterations=5, report=None, relax=None):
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
    """
    u = solver.u
    saved = u.x.array.copy()
    previous, t_previous = None, None  # the converged state before ``saved``
    t, dt, steps = 0.0, min(initial_increment, 1.0), []
    while t < 1.0 - 1e-12:
        dt = min(dt, 1.0 - t)
        if previous is not None:  # secant predictor from the last two converged states
            u.x.array[:] = saved + (dt / (t - t_previous)) * (saved - previous)
        set_load(t + dt)
        tic = time.perf_counter()
        res = solver.solve()
        if not res.converged and relax is not None and dt / 2 < min_increment:
            u.x.array[:] = saved
            res = relax(solver)
        steps.append(Step(t + dt, dt, res.converged, res.iterations, res.reason,
                          time.perf_counter() - tic, res.residual_norms))
        if report:
            report(steps[-1])
        if res.converged:
            previous, t_previous = saved.copy(), t
            t += dt
            saved[:] = u.x.array
            if res.iterations <= easy_iterations:
                dt = min(dt * growth, max_increment)
        else:
            u.x.array[:] = saved
            dt /= 2
            if dt < min_increment:
                set_load(t)
                raise ConvergenceError(
                    f"load stepping stopped at load factor {t:.4g}: increment {dt:.3g} below the minimum "
                    f"{min_increment:g} after {len(steps)} attempts (last SNES reason {res.reason})")
    return steps
