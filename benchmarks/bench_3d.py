"""Where a 3D cell solve spends its time: PETSc's log events (Jacobian and
residual assembly, GAMG set-up, CG), counts, memory per DOF.

    stack/run python3 benchmarks/bench_3d.py octant --h 0.3              # 35 349 DOFs, one rank
    stack/run mpirun -n 2 python3 benchmarks/bench_3d.py octant --h 0.05  # 123 987 DOFs
    stack/run mpirun -n 2 python3 benchmarks/bench_3d.py octant --h 0.024 --log-view   # 318 171 DOFs
    stack/run mpirun -n 2 python3 benchmarks/bench_3d.py box --h 0.05 --contraction 0.3   # 830 211 DOFs
    stack/run python3 benchmarks/bench_3d.py box --h 0.3 --contraction 0.3   # 96 651 DOFs
                                         # the whole α = 2/3 cell in [−L, L]³, no symmetry
    stack/run mpirun -n 2 python3 benchmarks/bench_3d.py protrusion --contraction 0.3   # about 300 k DOFs
                                         # the shipped protrusion cell in a box of half-width 10 R
    stack/run python3 benchmarks/bench_3d.py octant --h 0.3 -fibrousx_snes_ksp_ew false   # CG to 1e-8 always
    stack/run python3 benchmarks/bench_3d.py octant --h 0.3 -fibrousx_snes_ksp_ew_rtol0 0.5 \
        -fibrousx_snes_ksp_ew_rtolmax 0.5      # looser forcing terms than the default's 1e-2
    ... -fibrousx_snes_rtol 1e-10      # SNES's own tests (relative to a step's first residual) instead
    stack/run python3 benchmarks/bench_3d.py box --h 0.1 --mesh-only   # make the mesh, count DOFs, no solve

Material λc = 1.04, χ = 50, m = 30, default λt; the octant holds a sphere
(L/R = 20, as ``benchmarks/bench_cells.py``), the box (``FullBoxCell``) a
prolate spheroid α = 2/3 (L/R = 10), ``protrusion`` the shipped
meshes/examples/protrusion_cell.stl (a body with three protrusions, as
``benchmarks/bench_imported.py``: box of half-width 10 R, h 0.135 R at the
cell unless ``--h``) contracting along its principal axes (β = 0.5); volume
contraction ``--contraction`` (0.55 unless given).  Times are the largest
over ranks; the mesh's making (gmsh and the conversion to XDMF, on rank 0,
when it is not in the mesh cache yet), its parallel read, the forms (JIT)
and the solve are reported separately, and the solve
is split by PETSc log events: SNESJacobianEval (Jacobian assembly),
SNESFunctionEval (residual assembly), PCSetUp (GAMG set-up), KSPSolve minus
PCSetUp (CG), the rest.  The check's own assembly and linear solve are in
the events too.  Peak memory: ru_maxrss per rank, summed.  The machine's load
average (os.getloadavg) is printed before and after.  ``--log-view`` prints
PETSc's full -log_view table at the end; ``--fields PREFIX`` saves each
rank's final displacement (``PREFIX-<rank>of<size>.npy``), or if that file
exists prints the largest difference to it relative to the largest
displacement (the same mesh and rank count: another solver option set).
PETSc options pass through.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
from bench_cells import geometry
from bench_newton import Counts, timed_problem
from mpi4py import MPI
from petsc4py import PETSc

from fibrousx import meshing
from fibrousx.geometry import FullBoxCell, ImportedCell
from fibrousx.loading import Contraction, PrincipalContraction
from fibrousx.solver import take_petsc_options

PROTRUSION = Path(__file__).resolve().parent.parent / "meshes" / "examples" / "protrusion_cell.stl"

EVENTS = ("SNESSolve", "SNESJacobianEval", "SNESFunctionEval", "SNESObjectiveEval", "PCSetUp", "KSPSolve")


def box(h):
    """The whole α = 2/3 spheroid (an ellipsoidal cell) in [−10, 10]³."""
    return FullBoxCell.spheroid(alpha=2 / 3, L=10.0, order=2, h_cell=h, growth=0.15, h_max=2.0)


def geometry_of(case, h=None):
    """The geometry of ``case`` (octant, box or protrusion) at mesh size ``h``."""
    if case == "octant":
        return geometry("octant", h)
    if case == "box":
        return box(h or 0.1)
    return ImportedCell(surface=str(PROTRUSION), unit="R", gel="box", gel_size=10.0, h_cell=h or 0.135,
                        growth=0.15, h_max=2.0, order=2)


def load_of(case, contraction):
    """The volume contraction of ``case``: isotropic for the sphere and the
    spheroid, along the principal axes (β = 0.5) for the protrusion cell."""
    if case == "protrusion":
        return PrincipalContraction.prolate(Contraction.from_volume(contraction, 0.5))
    return Contraction.from_volume(contraction, 0.0)


def make_mesh(geo, comm):
    """(seconds to make the mesh if it was not cached (gmsh and the
    conversion, on rank 0; 0 if cached), seconds of the parallel read)."""
    nondimensional = geo.nondimensional()
    path = meshing.mesh_file(nondimensional)
    cached = comm.bcast(path.exists() and meshing.converted(path).exists())
    t0 = time.perf_counter()
    mesh = meshing.mesh(nondimensional, comm)
    first = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    t0 = time.perf_counter()
    meshing.mesh(nondimensional, comm)
    read = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    return (0.0 if cached else first - read), read, mesh


def compare_fields(u, prefix, comm):
    """Save the displacement ``u`` under ``prefix`` (``PREFIX.npz``: every
    node's coordinates and value, gathered on rank 0 and sorted by
    coordinates, so that runs on other partitions or rank counts compare),
    or compare with it: max |u − u_ref| / max |u_ref| (None if saved)."""
    V = u.function_space
    owned = V.dofmap.index_map.size_local
    bs = V.dofmap.index_map_bs
    x = comm.gather(V.tabulate_dof_coordinates()[:owned])
    values = comm.gather(u.x.array[:owned * bs].reshape(-1, bs))
    path = Path(f"{prefix}.npz")
    diff = refused = None
    if comm.rank == 0:
        x, values = np.concatenate(x), np.concatenate(values)
        order = np.lexsort(np.round(x, 9).T[::-1])
        x, values = x[order], values[order]
        if not path.exists():
            np.savez(path, x=x, u=values)
        else:
            ref = np.load(path)
            if ref["x"].shape != x.shape or np.abs(ref["x"] - x).max() > 1e-9:
                refused = f"{path}: another mesh (its nodes differ)"
            else:
                diff = np.abs(values - ref["u"]).max() / np.abs(ref["u"]).max()
    diff, refused = comm.bcast((diff, refused))
    if refused:  # on every rank (rank 0 alone would leave the others in the broadcast)
        raise SystemExit(refused)
    return diff


def event_seconds(comm):
    """{event: (largest time over ranks, count)} of :data:`EVENTS`."""
    out = {}
    for name in EVENTS:
        info = PETSc.Log.Event(name).getPerfInfo()
        out[name] = (comm.allreduce(info["time"], op=MPI.MAX), int(info["count"]))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("case", choices=("octant", "box", "protrusion"))
    p.add_argument("--h", type=float, default=None, help="mesh size at the cell (default 0.1)")
    p.add_argument("--contraction", type=float, default=0.55, help="volume contraction (default 0.55)")
    p.add_argument("--log-view", action="store_true", help="print PETSc's -log_view table")
    p.add_argument("--mesh-only", action="store_true", help="make and read the mesh, count the DOFs, no solve")
    p.add_argument("--fields", default=None, help="PREFIX.npz of the final displacement: saved, or compared with")
    p.add_argument("--nested", action=argparse.BooleanOptionalAction, default=None,
                   help="nested iteration (P1 load stepping on the same mesh, then P2 Newton at the full "
                   "load), or not; default: CellProblem.nests (nested for FibrousWang)")
    args = p.parse_args(take_petsc_options(sys.argv[1:]))
    comm = MPI.COMM_WORLD
    PETSc.Log.begin()
    load_before = os.getloadavg()
    counts = Counts()
    counts.install()
    geo = geometry_of(args.case, args.h)
    t_make, t_read, mesh = make_mesh(geo, comm)
    if args.mesh_only:
        import dolfinx.fem

        V = dolfinx.fem.functionspace(mesh.mesh, ("Lagrange", 2, (3,)))
        rss = comm.gather(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
        if comm.rank == 0:
            print(f"{args.case} h {args.h}: {mesh.statistics()['cells']} cells, "
                  f"{V.dofmap.index_map.size_global * 3} P2 DOFs; mesh made in {t_make:.1f} s, read on "
                  f"{comm.size} rank(s) in {t_read:.1f} s; peak memory {', '.join(f'{m:.0f}' for m in rss)} MiB")
        return
    problem, _, t_forms = timed_problem(geo, load_of(args.case, args.contraction))
    t_forms = comm.allreduce(t_forms, op=MPI.MAX)
    before = event_seconds(comm)
    t2, cpu = time.perf_counter(), time.process_time()
    steps = problem.solve(nested=args.nested, report=lambda s: comm.rank == 0 and print(
        f"  P{s.degree or 2} load {s.load:.3f}: {'ok' if s.converged else 'cut back'}, {s.iterations} its, "
        f"{s.seconds:.1f} s, {s.reason}, checked residual {s.residual:.1e}, update {s.update:.1e}",
        flush=True))
    t_solve = comm.allreduce(time.perf_counter() - t2, op=MPI.MAX)
    cpu = comm.allreduce(time.process_time() - cpu, op=MPI.MAX)
    ev = {k: (v[0] - before[k][0], v[1] - before[k][1]) for k, v in event_seconds(comm).items()}
    rss = comm.gather(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    cells = problem.mesh.statistics()["cells"]
    dofs = problem.dofs()
    A = problem.solver.A
    bs = A.getBlockSize()
    has_nns = A.getNearNullSpace().handle != 0
    ksp_type, pc_type = problem.solver.snes.getKSP().getType(), problem.solver.snes.getKSP().getPC().getType()
    if comm.rank == 0:
        ok = [s for s in steps if s.converged]
        jac, res, pcs, ksp = (ev[k][0] for k in ("SNESJacobianEval", "SNESFunctionEval", "PCSetUp", "KSPSolve"))
        obj = ev["SNESObjectiveEval"][0]
        print(f"{args.case}: {dofs} DOFs ({cells} cells) on {comm.size} rank(s), {ksp_type} + {pc_type}, "
              f"matrix block size {bs}, near-nullspace {'attached' if has_nns else 'none'}")
        print(f"  load average before {load_before[0]:.2f}, after {os.getloadavg()[0]:.2f} (1 min)")
        print(f"  mesh made (gmsh and conversion) {t_make:.1f} s{' (cached)' if t_make == 0 else ''}, read "
              f"{t_read:.1f} s; forms (JIT) and set-up {t_forms:.1f} s; solve {t_solve:.1f} s "
              f"(CPU time {cpu:.1f} s, the largest over ranks)")
        print(f"  load steps {len(ok)} accepted, {len(steps) - len(ok)} failed; Newton iterations "
              f"{sum(s.iterations for s in steps)} ({', '.join(f'P{s.degree or 2} {s.iterations}' for s in ok)})")
        print(f"  Jacobian assemblies {counts.jacobians}, residual assemblies {counts.residuals}, "
              f"linear solves {counts.linear_solves}, CG iterations {counts.linear_iterations} "
              f"({counts.linear_iterations / max(counts.linear_solves, 1):.0f} per solve); states refused by the "
              f"check {counts.refused}")
        print(f"  Jacobian assembly {jac:.1f} s, residual assembly {res:.1f} s, objective {obj:.1f} s, "
              f"GAMG set-up (PCSetUp, {ev['PCSetUp'][1]}) {pcs:.1f} s, CG (KSPSolve - PCSetUp) {ksp - pcs:.1f} s, "
              f"rest {t_solve - jac - res - obj - ksp:.1f} s")
        print(f"  peak memory per rank {', '.join(f'{m:.0f}' for m in rss)} MiB, sum {sum(rss):.0f} MiB, "
              f"{sum(rss) * 2**20 / dofs:.0f} bytes per DOF")
    if args.fields:
        diff = compare_fields(problem.u, args.fields, comm)
        if comm.rank == 0 and diff is not None:
            print(f"  max |u - u_ref| / max |u_ref| = {diff:.2e} ({args.fields}.npz)")
    if args.log_view:
        PETSc.Log.view()
    problem.solver.destroy()


if __name__ == "__main__":
    main()
