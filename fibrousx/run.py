"""Run one case: solve, measure, write fields and results.json.

Output folder: ``results.json`` (every input parameter, mesh statistics,
load-step and Newton history, versions, measures), ``run.log``, and for a
converged run ParaView files (VTX): ``displacement.bp`` and ``cells.bp``
(principal stretches, largest stretch, fibre direction, aligned indicator,
Cauchy stress, per cell).  A run that fails writes results.json with
``"status": "failed"`` and the error, and no fields.
"""

from __future__ import annotations

import math
import shutil
import time
import traceback
from pathlib import Path

import numpy as np
from mpi4py import MPI

from fibrousx import measures
from fibrousx.problem import CellProblem
from fibrousx.results import write_json
from fibrousx.solver import ConvergenceError


class Log:
    """Progress to the terminal (rank 0) and to run.log."""

    def __init__(self, path, comm, quiet=False):
        self.comm, self.quiet = comm, quiet
        self.fh = open(path, "a") if comm.rank == 0 else None

    def __call__(self, msg):
        if self.comm.rank == 0:
            line = f"{time.strftime('%H:%M:%S')} {msg}"
            self.fh.write(line + "\n")
            self.fh.flush()
            if not self.quiet:
                print(line, flush=True)

    def close(self):
        if self.fh:
            self.fh.close()


def measure(case, problem) -> dict:
    """All measures of a converged state (NOTES 10–12), normalised by R:
    profiles u/u0 along the geometry's profile lines and their sensing
    distances X_c (the first line's is ``X_c_over_R``), F(X) for spheres,
    the aligned region's reach X_t; u and F0 in the user's units."""
    geo, units = problem.geometry, problem.units
    out = {}
    for i, name in enumerate(geo.profile_lines()):
        X, u = measures.line_profile(problem, name)
        out[f"profile_{name}"] = {"X_over_R": X / geo.R, "u": u * units.length,  # u/u0 only where u0 ≠ 0 (β = 1 equator)
                                  "u_over_u0": u / u[0] if u[0] != 0 else None}
        out[f"X_c_over_R_{name}"] = measures.sensing_distance(X, u) / geo.R
        if i == 0:
            out["X_c_over_R"] = out[f"X_c_over_R_{name}"]
    if getattr(geo, "a", None) is not None and geo.a == geo.b:
        X = out["profile_r"]["X_over_R"] * geo.R
        F = measures.force_profile(problem, X)
        out["force_profile"] = {"X_over_R": X / geo.R, "F_over_F0": F / F[0], "F0": F[0] * units.force,
                                "measure": "4 pi X^2 P_RR (nominal stress, reference sphere)"}
    if case.lambda_c is not None:
        reach = measures.aligned_region(problem, case.lambda_c)
        out["X_t_over_R"] = reach["max"]
        out["aligned_cells"] = reach["cells"]
        if "long_axis" in reach:
            out["X_t_over_R_long_axis"] = reach["long_axis"]
    return out


def write_fields(problem, out: Path, lambda_c):
    """VTX files: the displacement and per-cell fibre fields, in the user's units."""
    import dolfinx
    import dolfinx.fem
    import dolfinx.io

    from fibrousx import compat
    from fibrousx.stress import cauchy

    mesh = problem.mesh.mesh
    tdim = mesh.topology.dim
    n = mesh.topology.index_map(tdim).size_local
    kin = measures.kinematics(problem)
    mid = np.full((1, tdim), 1.0 / (tdim + 1))
    cells = np.arange(n, dtype=np.int32)
    F = np.asarray(compat.expression(kin.F, mid).eval(mesh, cells)).reshape(n, 3, 3)
    sigma = np.asarray(compat.expression(cauchy(problem.symbolic, kin), mid).eval(mesh, cells)).reshape(n, 9)
    sigma *= problem.units.stress
    lam, N = measures.principal_state(np.swapaxes(F, 1, 2) @ F)
    nvec = np.einsum("nij,nj->ni", F, N)
    nvec /= np.linalg.norm(nvec, axis=1, keepdims=True)
    fields = {"principal_stretches": (lam, (3,)), "largest_stretch": (lam[:, 0], ()),
              "fibre_direction": (nvec, (3,)), "cauchy_stress": (sigma, (3, 3))}
    if lambda_c is not None:
        fields["aligned"] = ((lam[:, 0] >= lambda_c).astype(float), ())
    functions = []
    for name, (values, shape) in fields.items():
        V = dolfinx.fem.functionspace(mesh, ("DG", 0, shape))
        f = dolfinx.fem.Function(V, name=name)
        bs = V.dofmap.index_map_bs
        f.x.array.reshape(-1, bs)[V.dofmap.list[:n, 0]] = np.asarray(values).reshape(n, bs)
        f.x.scatter_forward()
        functions.append(f)
    u = problem.u.copy()
    u.name = problem.u.name
    u.x.array[:] *= problem.units.length
    x = mesh.geometry.x
    reference = x.copy()
    x *= problem.units.length  # the mesh in the user's unit while writing
    try:
        with dolfinx.io.VTXWriter(mesh.comm, str(out / "displacement.bp"), [u], engine="BP4") as w:
            w.write(0.0)
        with dolfinx.io.VTXWriter(mesh.comm, str(out / "cells.bp"), functions, engine="BP4") as w:
            w.write(0.0)
    finally:
        x[:] = reference


def run(case, out, comm=MPI.COMM_WORLD, fields=True, quiet=False, on_converged=None) -> dict:
    """Solve ``case`` and write its results into ``out``; returns the results.
    ``on_converged(problem, results)`` may post-process the converged state."""
    out = Path(out)
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        for stale in ("displacement.bp", "cells.bp"):  # a rerun never leaves old fields beside new results
            shutil.rmtree(out / stale, ignore_errors=True)
    comm.barrier()
    log = Log(out / "run.log", comm, quiet)
    results = {"case": case.parameters(), "case_hash": case.hash(), "status": "running", "steps": []}
    problem = None
    tic = time.perf_counter()
    try:
        log(f"[{case.name}] meshing and setting up")
        problem = CellProblem(case.geometry, case.material, case.contraction, degree=case.degree,
                              boundaries=case.boundaries, comm=comm, petsc_options=case.petsc_options)
        results["mesh"] = problem.mesh.statistics()
        results["dofs"] = problem.dofs()
        log(f"[{case.name}] {results['dofs']} dofs, {results['mesh']['cells']} cells, {comm.size} rank(s)")

        def report(step):
            results["steps"].append(step.__dict__)
            state = "converged" if step.converged else f"diverged (SNES reason {step.reason}), cutting back"
            bar = "#" * int(20 * step.load) if step.converged else ""
            log(f"[{case.name}] [{bar:<20s}] load {step.load:6.3f} (increment {step.increment:.3g}): {state} "
                f"in {step.iterations} Newton iterations, {step.seconds:.2f} s")

        problem.solve(report=report, **case.stepping)
        results["measures"] = measure(case, problem)
        if fields:
            write_fields(problem, out, case.lambda_c)
        if on_converged:
            on_converged(problem, results)
        results["status"] = "converged"
        m = results["measures"]
        summary = {k: v for k, v in m.items() if isinstance(v, float) and not math.isnan(v)}
        log(f"[{case.name}] done: {', '.join(f'{k} = {v:.4g}' for k, v in summary.items())}")
    except ConvergenceError as exc:
        results.update(status="failed", error=str(exc))
        log(f"[{case.name}] FAILED: {exc}")
    except Exception as exc:
        results.update(status="failed", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
        log(f"[{case.name}] FAILED: {type(exc).__name__}: {exc}")
        raise
    finally:
        if problem is not None:
            problem.solver.destroy()
        results["seconds"] = time.perf_counter() - tic
        results["newton_iterations"] = sum(s["iterations"] for s in results["steps"])
        if comm.rank == 0:
            write_json(out / "results.json", results)
        log.close()
    return results
