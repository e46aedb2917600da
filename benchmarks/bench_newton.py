"""What a load-stepped cell solve costs: Newton iterations, Jacobian and
residual assemblies, linear solves, wall time to the full load.

    stack/run python3 benchmarks/bench_newton.py sphere spheroid
    stack/run python3 benchmarks/bench_newton.py spheroid -fibrousx_snes_linesearch_type cp \
        -fibrousx_snes_linesearch_max_it 2                          # a line search instead of full steps
    stack/run python3 benchmarks/bench_newton.py sphere --initial-increment 0.5
    stack/run python3 benchmarks/bench_newton.py sphere spheroid --no-nested   # P2 load stepping only
    stack/run python3 benchmarks/bench_newton.py octant --h 0.2     # 3D (CG + GAMG), 43 218 DOFs

Cases, material and meshes as in ``benchmarks/bench_cells.py`` (λc = 1.04,
χ = 50, m = 30, default λt, L/R = 20, 55 % volume contraction, h = R/20 at
the cell, P2; the octant h = R/10 unless ``--h``).  Nested iteration, the default for this law
(``--no-nested``: not): the load stepping with P1 elements on the same mesh, then one P2 Newton solve
at the full load from the interpolated P1 field (:meth:`fibrousx.problem.CellProblem.solve`);
iterations are printed per degree and
assemblies and linear solves per system size.  Every count includes the failed attempts, the check's
extra linear solve (:meth:`fibrousx.solver.NewtonSolver.check`) and the
step control's linearised first step (one Newton iteration); with LU
each linear solve after a new Jacobian is one factorisation.  Times: mesh
(gmsh and DOLFINx), forms (JIT and set-up) and the solve, separately, the
solve's CPU time (largest over ranks) and the load average beside it;
``--fields PREFIX`` saves the final displacement (``PREFIX-case.npy``) and,
if that file exists already, prints the relative difference to it instead.
PETSc options pass through (``-fibrousx_snes_type newtontr`` etc.).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time

import numpy as np
from bench_cells import MATERIAL, geometry
from mpi4py import MPI

import fibrousx.problem
from fibrousx.loading import Contraction
from fibrousx.problem import CellProblem
from fibrousx.solver import NewtonSolver, take_petsc_options


class Counts:
    """Assemblies and linear solves of every NewtonSolver made after
    :meth:`install` (wraps its callbacks, so SNES calls the counted ones),
    per system size (DOFs): a nested solve's P1 and P2 separately."""

    KINDS = ("jacobians", "residuals", "linear_solves", "linear_iterations", "refused")

    def __init__(self):
        self.by_size = {}

    def __getattr__(self, kind):  # the total over sizes: counts.jacobians etc.
        if kind not in self.KINDS:
            raise AttributeError(kind)
        return sum(n[kind] for n in self.by_size.values())

    def add(self, solver, kind, n=1):
        size = solver.A.getSize()[0]
        self.by_size.setdefault(size, dict.fromkeys(self.KINDS, 0))[kind] += n

    def install(self):
        residual, jacobian, solve = NewtonSolver._residual, NewtonSolver._jacobian, NewtonSolver.solve
        lift, linearised, check = NewtonSolver._meet_dirichlet_data, NewtonSolver.linearised, NewtonSolver._check
        counts = self

        def counted_residual(solver, snes, x, b):
            counts.add(solver, "residuals")
            residual(solver, snes, x, b)

        def counted_jacobian(solver, snes, x, A, P):
            counts.add(solver, "jacobians")
            jacobian(solver, snes, x, A, P)

        def counted_lift(solver):
            steps = lift(solver)
            if steps:  # its linear solve, which SNES does not see
                counts.add(solver, "linear_iterations", solver.snes.getKSP().getIterationNumber())
            return steps

        def counted_solve(solver):
            result = solve(solver)
            # SNES's own linear solves and the lift's
            counts.add(solver, "linear_solves", result.iterations)
            counts.add(solver, "linear_iterations", result.linear_iterations)
            return result

        def counted_linearised(solver):  # the step control's first step: one Newton step outside SNES
            state = linearised(solver)
            counts.add(solver, "linear_solves")
            counts.add(solver, "linear_iterations", solver.snes.getKSP().getIterationNumber())
            return state

        def counted_check(solver, result, iterations):  # its linear solve; a state SNES called converged refused
            check(solver, result, iterations)
            counts.add(solver, "linear_solves")
            counts.add(solver, "linear_iterations", solver.snes.getKSP().getIterationNumber())
            counts.add(solver, "refused", result.reason.startswith("REFUSED"))

        NewtonSolver._residual, NewtonSolver._jacobian, NewtonSolver.solve = (
            counted_residual, counted_jacobian, counted_solve)
        NewtonSolver._meet_dirichlet_data, NewtonSolver.linearised = counted_lift, counted_linearised
        NewtonSolver._check = counted_check


def timed_problem(geometry, contraction):
    """(CellProblem, seconds meshing (gmsh and DOLFINx), seconds for the
    rest of its set-up: forms, JIT)."""
    mesh_seconds = []
    mesh = fibrousx.problem.meshing.mesh

    def timed_mesh(*args, **kwargs):
        tic = time.perf_counter()
        out = mesh(*args, **kwargs)
        mesh_seconds.append(time.perf_counter() - tic)
        return out

    fibrousx.problem.meshing.mesh = timed_mesh
    t0 = time.perf_counter()
    try:
        problem = CellProblem(geometry, MATERIAL, contraction)
    finally:
        fibrousx.problem.meshing.mesh = mesh
    return problem, mesh_seconds[0], time.perf_counter() - t0 - mesh_seconds[0]


def run(case, fields=None, h=None, nested=None, **stepping):
    comm = MPI.COMM_WORLD
    counts = Counts()
    counts.install()
    contraction = Contraction.from_volume(0.55, 1.0 if case == "spheroid" else 0.0)
    problem, mesh_seconds, setup = timed_problem(geometry(case, h), contraction)
    t1, cpu = time.perf_counter(), time.process_time()
    steps = problem.solve(nested=nested, **stepping)
    solve, cpu = time.perf_counter() - t1, comm.allreduce(time.process_time() - cpu, op=MPI.MAX)
    mem = comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, op=MPI.SUM)
    if comm.rank == 0:
        print(f"{case}: {problem.dofs()} DOFs on {comm.size} rank(s)")
        for degree in sorted({s.degree for s in steps}, key=lambda d: d or problem.degree):
            level = [s for s in steps if s.degree == degree]
            ok = [s for s in level if s.converged]
            print(f"  P{degree or problem.degree}: load steps {len(ok)} accepted, {len(level) - len(ok)} failed; "
                  f"Newton iterations {sum(s.iterations for s in level)} "
                  f"(accepted: {', '.join(str(s.iterations) for s in ok)}; max {max(s.iterations for s in ok)})")
        for size, n in sorted(counts.by_size.items()):
            print(f"  {size} DOFs: Jacobian assemblies {n['jacobians']}, residual assemblies {n['residuals']}, "
                  f"linear solves {n['linear_solves']} (KSP iterations {n['linear_iterations']}); "
                  f"states refused by the check {n['refused']}")
        print(f"  mesh {mesh_seconds:.2f} s, forms and set-up {setup:.2f} s, "
              f"solve {solve:.2f} s (CPU {cpu:.2f} s, load average {os.getloadavg()[0]:.1f}); "
              f"peak memory (sum over ranks) {mem:.0f} MiB")
    if fields:
        u = problem.u.x.array
        if os.path.exists(fields):
            ref = np.load(fields)
            diff = comm.allreduce(np.max(np.abs(u - ref), initial=0.0), op=MPI.MAX)
            scale = comm.allreduce(np.max(np.abs(ref), initial=0.0), op=MPI.MAX)
            if comm.rank == 0:
                print(f"  max |u - u_ref| / max |u_ref| = {diff / scale:.2e} ({fields})")
        elif comm.size == 1:
            np.save(fields, u)
    problem.solver.destroy()


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("cases", nargs="+", choices=("sphere", "spheroid", "octant"))
    p.add_argument("--h", type=float, default=None, help="mesh size at the cell (as in bench_cells.py)")
    p.add_argument("--fields", default=None, help="prefix of .npy files of the final displacement")
    p.add_argument("--initial-increment", type=float, default=None)
    p.add_argument("--growth", type=float, default=None)
    p.add_argument("--max-increment", type=float, default=None)
    p.add_argument("--easy-iterations", type=int, default=None)
    p.add_argument("--max-stretch-change", type=float, default=None)
    p.add_argument("--nested", action=argparse.BooleanOptionalAction, default=None,
                   help="nested iteration (P1 load stepping on the same mesh, then P2 Newton at the full "
                   "load), or not; default: CellProblem.nests (nested for FibrousWang)")
    args = p.parse_args(take_petsc_options(sys.argv[1:]))
    stepping = {k: v for k, v in (("initial_increment", args.initial_increment), ("growth", args.growth),
                                  ("easy_iterations", args.easy_iterations),
                                  ("max_increment", args.max_increment),
                                  ("max_stretch_change", args.max_stretch_change)) if v is not None}
    for case in args.cases:
        run(case, args.fields and f"{args.fields}-{case}.npy", args.h, args.nested, **stepping)


if __name__ == "__main__":
    main()
