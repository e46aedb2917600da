"""Run one case: solve, measure, write fields and results.json.

Output folder: ``results.json`` (every input parameter, mesh statistics,
what the load found on the mesh (the cell's shape and principal axes, the
surface data's distance to the surface), load-step and Newton history,
versions, measures), ``run.log``, and for a
converged run ParaView files (VTX): ``displacement.bp`` and ``cells.bp``
(principal stretches, largest stretch, fibre direction, aligned indicator,
Cauchy stress, per cell), and ``solution.npz``, the displacement that
reloads on any rank count (:mod:`fibrousx.solutions`; ``fibrousx sample``).
A run that fails writes results.json with ``"status": "failed"`` and the
error, and no fields.

A run works in a hidden folder beside its output folder and replaces the
output folder only when it ends: an interrupted run (Ctrl-C, SIGTERM)
leaves the earlier results as they were, and a failed run moves earlier
converged results aside to ``<out>.previous`` (and says so), so results.json,
run.log and the fields in a folder always come from the same run.

Under MPI an error that one rank raises where the others could carry on
(the output folder, a callback, writing the results) is agreed on by every
rank (:func:`agree`) before the next collective operation.
"""

from __future__ import annotations

import contextlib
import glob
import logging
import math
import os
import shutil
import socket
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np
from mpi4py import MPI

from fibrousx import error_estimate, errors, level_sets, measures, mesh_quality, solutions, tractions
from fibrousx.errors import UserError
from fibrousx.problem import CellProblem
from fibrousx.results import UnreadableResults, censored, is_censored, read_status, write_json
from fibrousx.solver import ConvergenceError

log = logging.getLogger(__name__)


class RankFilter(logging.Filter):
    """Everything from rank 0, from the other ranks records of level
    ``others`` and up (by default warnings and errors; None: nothing); a
    record from another rank is prefixed with its rank."""

    def __init__(self, comm, others=logging.WARNING):
        super().__init__()
        self.rank, self.others = comm.rank, others

    def filter(self, record):
        record.rank = "" if self.rank == 0 else f"[rank {self.rank}] "
        return self.rank == 0 or (self.others is not None and record.levelno >= self.others)


@contextlib.contextmanager
def log_file(path, comm, level=logging.DEBUG):
    """Every record of the ``fibrousx`` loggers of ``level`` and up into
    ``path`` while the block runs, through :class:`RankFilter` (ranks other
    than 0 open the file only if they have something to say)."""
    handler = logging.FileHandler(path, delay=comm.rank != 0)
    handler.setLevel(level)
    handler.addFilter(RankFilter(comm))
    handler.setFormatter(logging.Formatter("%(asctime)s %(rank)s%(message)s", "%H:%M:%S"))
    package = logging.getLogger("fibrousx")
    package.setLevel(logging.DEBUG)
    package.addHandler(handler)
    try:
        yield
    finally:
        package.removeHandler(handler)
        handler.close()


class PeerError(RuntimeError):
    """Raised on every rank that did not fail when another rank did."""


def agree(comm, action, root_only=False):
    """``action()`` on every rank (or on rank 0 alone, its result broadcast,
    with ``root_only``); if it raised on any rank, every rank raises — the
    failing ranks their own error, the others the first one's: a
    :class:`UserError` as such, anything else as :class:`PeerError`.  The
    errors raised are marked ``agreed`` (no rank is left in a collective)."""
    result, error = None, None
    if not root_only or comm.rank == 0:
        try:
            result = action()
        except Exception as exc:  # re-raised below, on every rank
            error = exc
    errors = comm.allgather(None if error is None else (type(error).__name__, str(error),
                                                         isinstance(error, UserError)))
    failed = [(rank, e) for rank, e in enumerate(errors) if e is not None]
    if failed:
        if error is None:
            rank, (kind, message, user) = failed[0]
            error = UserError(message) if user else PeerError(f"rank {rank} failed: {kind}: {message}")
        error.agreed = True
        raise error
    return comm.bcast(result, root=0) if root_only else result


def read_on_every_rank(what, read, digest):
    """``read()`` on every rank: an input error on one rank is raised on every
    rank (one sentence, no rank left waiting in a collective), and ``what``
    read differently on two ranks (``digest`` of the value) is refused."""
    comm = MPI.COMM_WORLD
    value = agree(comm, read)
    digests = comm.allgather(digest(value))
    other = next((rank for rank, d in enumerate(digests) if d != digests[0]), None)
    if other is not None:
        raise UserError(f"{what} reads differently on ranks 0 and {other}: give every rank the same file")
    return value


def load_case(path):
    """The case file ``path`` read on every rank (:func:`read_on_every_rank`)."""
    from fibrousx.case import Case

    return read_on_every_rank(path, lambda: Case.load(path), lambda case: case.hash())


def case_folder(root, name) -> Path:
    """``root/name``, the folder of the case ``name`` inside ``root``; refused
    unless ``name`` is a single folder name (nothing is written outside
    ``root``, and no two names share a folder)."""
    root = Path(root)
    if not isinstance(name, str) or name in ("", ".", "..") or (root / name).resolve().parent != root.resolve():
        raise UserError(f"case name {name!r} is not a folder name inside {root} "
                        "(empty, '.', '..', '/' and absolute names are refused)")
    return root / name


#: what a run writes into its folder (and so may replace)
RUN_FILES = ("results.json", "run.log", "displacement.bp", "cells.bp", "solution.npz")


def prepare(out: Path, files=RUN_FILES) -> Path:
    """Check the output folder ``out`` (new, empty, or holding only an earlier
    run's ``files``) and create the working folder beside it."""
    if out.exists() and not out.is_dir():
        raise UserError(f"output folder {out} is a file")
    foreign = sorted(p.name for p in out.iterdir() if p.name not in files) if out.is_dir() else []
    if foreign:
        raise UserError(f"output folder {out} holds files that are not a fibrousx run's "
                        f"({', '.join(foreign[:3])}{', …' if len(foreign) > 3 else ''}); a run replaces its "
                        "folder whole: move them, or give a new or empty folder, or an earlier run's")
    return working_folder(out)


#: What marks a working folder's name, ``.<name>.running-<pid>@<host>-…``.
RUNNING = ".running-"


def working_prefix(out: Path) -> str:
    """The start of the names of ``out``'s working folders."""
    return f".{out.name}{RUNNING}"


def is_working_folder(folder: Path) -> bool:
    """Whether ``folder`` is some run's working folder (:func:`working_folder`)."""
    return folder.name.startswith(".") and RUNNING in folder.name


def working_folder(out: Path) -> Path:
    """A new hidden working folder beside ``out``,
    ``.<name>.running-<pid>@<host>-…``, its parent made and the working
    folders that dead runs of ``out`` left removed (:func:`remove_working_folders`)."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        remove_working_folders(out)
        return Path(tempfile.mkdtemp(prefix=f"{working_prefix(out)}{os.getpid()}@{socket.gethostname()}-",
                                     dir=out.parent))
    except OSError as exc:
        raise UserError(f"cannot create the output folder {out}: {exc.strerror}") from None


def remove_working_folders(out: Path, abandoned_only: bool = True) -> list[Path]:
    """Remove the working folders of runs of ``out`` (``.<name>.running-<pid>@<host>-…``,
    :func:`prepare`) and return them.  With ``abandoned_only`` only those whose
    process on this host is dead, said in the log (killed by SIGKILL or the
    out-of-memory killer, it could not remove its own); otherwise all of them
    (a sweep's, for a case that only its worker, now ended, was running)."""
    host, start = socket.gethostname(), working_prefix(out)
    removed = []
    for folder in out.parent.glob(f"{glob.escape(start)}*"):
        if abandoned_only:
            pid, _, where = folder.name[len(start):].rpartition("-")[0].partition("@")
            if where != host or not pid.isdigit() or _alive(int(pid)):
                continue
            log.warning("%s is the working folder of a run (process %s) that ended without removing it: removed",
                        folder, pid)
        shutil.rmtree(folder, ignore_errors=True)
        removed.append(folder)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's
        pass
    return True


def install(work: Path, out: Path, converged: bool):
    """Replace ``out`` by the finished working folder ``work``; if the new run
    failed, earlier converged results move to ``<out>.previous``."""
    if out.exists():
        try:
            earlier = (read_status(out) or {}).get("status")
        except UnreadableResults:
            earlier = None
        if not converged and earlier == "converged":
            previous = out.with_name(out.name + ".previous")
            shutil.rmtree(previous, ignore_errors=True)
            out.rename(previous)
            log.warning("the earlier converged results of %s are kept in %s", out, previous)
        else:
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            out.rename(old / out.name)
            shutil.rmtree(old)
    os.chmod(work, 0o755)
    work.rename(out)


def record(out: Path, results: dict):
    """Replace ``out`` by a folder holding only ``results`` (for a case whose
    process ended before it wrote them)."""
    work = prepare(out)
    write_json(work / "results.json", results)
    install(work, out, results["status"] == "converged")


def measure(case, problem) -> dict:
    """All measures of a converged state (NOTES 10–12), normalised by R:
    profiles u/u0 along the geometry's profile lines and their sensing
    distances X_c (the first line's is ``X_c_over_R``; censored where the
    profile stays above the level out to the boundary, see
    :func:`fibrousx.measures.sensing_distance`), F(X) for spheres,
    the aligned region's reach X_t; the cell's forces on the gel
    (contractility, net force, dipole: :mod:`fibrousx.tractions`); u, F0 and
    the forces in the user's units."""
    geo, units = problem.geometry, problem.units
    out = {}
    for i, name in enumerate(geo.profile_lines()):
        X, u = measures.line_profile(problem, name)
        out[f"profile_{name}"] = {"X_over_R": X / geo.R, "u": u * units.length,
                                  "u_over_u0": None if measures.zero_at_cell(u) else u / u[0]}
        out[f"X_c_over_R_{name}"] = measures.sensing_distance(X / geo.R, u)
        if i == 0:
            out["X_c_over_R"] = out[f"X_c_over_R_{name}"]
    if getattr(geo, "a", None) is not None and geo.a == geo.b:
        X = out["profile_r"]["X_over_R"] * geo.R
        F = measures.force_profile(problem, X)
        out["force_profile"] = {"X_over_R": X / geo.R, "F_over_F0": F / F[0], "F0": F[0] * units.force,
                                "measure": "4 pi X^2 P_RR (nominal stress, reference sphere)"}
    if case.lambda_c is not None:
        out.update(aligned_region(problem, case.lambda_c))
    out["tractions"] = tractions.surface_forces(problem).summary()
    return out


def units_of(case) -> dict:
    """The unit of every dimensional number of results.json: lengths (u,
    coordinates, the mesh's sizes and edge lengths, the cell's shape) in the
    case's length unit (an ImportedCell's ``unit``: µm or R), stresses in
    the unit of the material's moduli, forces (F0) in their product, so
    that µm and kPa give nN; names ending in ``_over_R`` are in the cell's
    equivalent radius R, ``_over_u0`` in the cell surface's displacement."""
    length = getattr(case.geometry, "length_unit", None) or "the case's length unit (that of R, h_cell, L)"
    return {"length": length, "stress": "the unit of the material's moduli (E_b, E_f)",
            "force": "stress x length^2 (kPa x µm^2 = nN)", "R": case.geometry.R, "R_unit": length}


def aligned_region(problem, lambda_c) -> dict:
    """X_t/R (NOTES 10) of a cell in a matrix by root-finding along rays on
    the recovered largest stretch (:mod:`fibrousx.level_sets`): over the
    region (the largest distance from the cell centre, over a fan of rays)
    and along the long axis z (from the centre, and from the cell surface);
    on a substrate (the patch is part of the gel's surface) from the cell
    midpoints of the aligned region that touches the patch.  With the number
    of aligned cells touching the cell."""
    geo = problem.geometry
    midpoints = measures.aligned_region(problem, lambda_c)
    out = {"aligned_cells": midpoints["cells"]}
    if geo.interface_components is not None:  # a patch on a substrate
        out["X_t_over_R"] = midpoints["max"]
        return out
    field = level_sets.largest_stretch(problem)  # recovered once for every ray
    out["X_t_over_R"] = _per(level_sets.region_reach(problem, lambda_c, field=field)["from_centre"], geo.R)
    if hasattr(geo, "b"):
        reach = level_sets.transmission_distance(problem, lambda_c, field=field)
        out["X_t_over_R_long_axis"] = _per(reach.from_centre, geo.R)
        out["X_t_from_surface_over_R_long_axis"] = _per(reach.distance, geo.R)
    return out


def _per(value, R):
    """A length (or its bound) in units of R."""
    return censored(value["value"] / R, value["bound"]) if is_censored(value) else value / R


@contextlib.contextmanager
def writing(work: Path, out: Path, comm=MPI.COMM_WORLD):
    """Writes into the working folder ``work`` bound for ``out``: one that
    the folder cannot take (:data:`fibrousx.errors.UNWRITABLE`: a full disk,
    a read-only file system) removes ``work`` and is a :class:`UserError`
    naming ``out``, which stays as it was."""
    try:
        yield
    except OSError as exc:
        error = errors.cannot_write(exc, out)
        if error is None:
            raise
        if comm.rank == 0:
            shutil.rmtree(work, ignore_errors=True)
        raise error from None


def check_room(folder: Path, nbytes: int):
    """Refuse (:class:`UserError`) to write ``nbytes`` into ``folder`` on a
    file system with less free space: ADIOS2 (the VTX files) aborts the
    process when a disk fills under it, so its files are checked first."""
    free = shutil.disk_usage(folder).free
    if free < nbytes:
        raise UserError(f"cannot write to {folder.parent}: {free} bytes free, the ParaView files need about "
                        f"{nbytes} (free some space, give another --out, or --no-fields)")


def write_fields(problem, out: Path, lambda_c):
    """VTX files: the displacement and per-cell fibre fields, in the user's units."""
    import dolfinx
    import dolfinx.fem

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
    write_vtx(problem, out, {"displacement.bp": [displacement_in_user_units(problem)], "cells.bp": functions})


def displacement_in_user_units(problem):
    """A copy of the displacement Function in the user's length unit."""
    u = problem.u.copy()
    u.name = problem.u.name
    u.x.array[:] *= problem.units.length
    return u


def write_vtx(problem, out: Path, files: dict):
    """VTX files ``out / name`` of the Functions ``files[name]``, with the
    mesh in the user's length unit while writing."""
    import dolfinx.io

    from fibrousx import compat

    mesh = problem.mesh.mesh
    x = mesh.geometry.x
    reference = x.copy()
    # twice the arrays (coordinates, connectivity and values of each file) and 128 kB for metadata
    # (a 120-cell P1 case: 48 kB of arrays by this count, its two files 48 kB)
    arrays = sum(x.size + compat.geometry_dofmap(mesh).size + sum(f.x.array.size for f in functions)
                 for functions in files.values())
    need = 2 * 8 * mesh.comm.allreduce(arrays) + 2**17
    agree(mesh.comm, lambda: check_room(out, need), root_only=True)
    x *= problem.units.length  # the mesh in the user's unit while writing
    try:
        for name, functions in files.items():
            with dolfinx.io.VTXWriter(mesh.comm, str(out / name), functions, engine="BP4") as w:
                w.write(0.0)
    finally:
        x[:] = reference


def solver_settings(solver, case) -> dict:
    """What the run's solver was set to, defaults included: every PETSc
    option under its prefix (fibrousx's defaults, the case's [solver.petsc],
    the command line's -fibrousx_… options), and the load stepping's
    parameters (:func:`fibrousx.solver.continuation`'s defaults, then the
    case's [solver]; a fibrous law's step control on the largest stretch
    comes on top: :meth:`fibrousx.problem.CellProblem.solve`)."""
    import inspect

    from petsc4py import PETSc

    from fibrousx.solver import continuation

    options = {k[len(solver.prefix):]: v for k, v in PETSc.Options().getAll().items() if k.startswith(solver.prefix)}
    defaults = {name: p.default for name, p in inspect.signature(continuation).parameters.items()
                if isinstance(p.default, int | float) and not isinstance(p.default, bool)}
    return {"degree": case.degree, "petsc_options": dict(sorted(options.items())),
            "stepping": {**defaults, **case.stepping}}


def _unused_petsc_options(solver, case, results, comm):
    """The user's options ([solver.petsc], -fibrousx_… on the command line)
    that the solver never read, likely misspelt: in results.json and the log."""
    from fibrousx import petsc_options

    try:  # advisory: a PETSc library this lookup cannot reach must not cost the run its results
        unused = petsc_options.unused(solver.prefix, {**case.petsc_options, **solver.options_from_command_line})
    except (OSError, IndexError, AttributeError, RuntimeError) as exc:
        log.warning("[%s] could not ask PETSc which options it used (%s)", case.name, exc)
        return
    if unused:
        results["petsc_options_unused"] = unused
        if comm.rank == 0:
            log.warning("[%s] PETSc did not use the option(s) %s (misspelt, or not for this solver?)", case.name,
                        ", ".join(f"-{petsc_options.PREFIX}{name}" for name in unused))


def _reaches_full_load_at_p1(step) -> bool:
    """Whether ``step`` (a results.json step) is a nested solve's last P1
    step, after which the one Newton solve at the case's degree runs."""
    return step["degree"] == 1 and step["converged"] and step["load"] >= 1.0


def run(case, out, comm=MPI.COMM_WORLD, fields=True, quiet=False, on_converged=None) -> dict:
    """Solve ``case`` and write its results into ``out``; returns the results.
    ``on_converged(problem, results)`` may post-process the converged state.
    Progress goes to the ``fibrousx.run`` logger (DEBUG if ``quiet``, else
    INFO) and to ``out/run.log``.  A failed load stepping returns
    ``"status": "failed"``; any other error is raised after it is recorded
    (with its traceback, which ``exc.log_file`` locates)."""
    out = Path(out)
    work = agree(comm, lambda: prepare(out), root_only=True)
    progress = logging.DEBUG if quiet else logging.INFO
    results = {"case": case.parameters(), "case_hash": case.hash(), "status": "running", "steps": []}
    problem = None
    tic = time.perf_counter()

    def finish():  # every rank reaches it
        if problem is not None:
            _unused_petsc_options(problem.solver, case, results, comm)
            problem.solver.destroy()
        results["seconds"] = time.perf_counter() - tic
        results["newton_iterations"] = sum(s["iterations"] for s in results["steps"])  # P1 ones included
        results["newton_iterations_by_degree"] = {
            str(d): sum(s["iterations"] for s in results["steps"] if (s["degree"] or case.degree) == d)
            for d in sorted({s["degree"] or case.degree for s in results["steps"]})}

        def store():
            with writing(work, out, comm):
                write_json(work / "results.json", results)
                install(work, out, results["status"] == "converged")

        agree(comm, store, root_only=True)

    def abandon():
        log.warning("[%s] interrupted; %s is left as it was", case.name, out)
        if comm.rank == 0:
            shutil.rmtree(work, ignore_errors=True)

    with log_file(work / "run.log", comm):
        try:
            log.log(progress, "[%s] meshing and setting up", case.name)
            problem = CellProblem(case.geometry, case.material, case.contraction, degree=case.degree,
                                  boundaries=case.boundaries, comm=comm, petsc_options=case.petsc_options)
            results["petsc_options_from_command_line"] = problem.solver.options_from_command_line
            results["solver"] = {**solver_settings(problem.solver, case), "nested": problem.nests(case.nested)}
            results["mesh"] = {**problem.mesh.statistics(), "quality": mesh_quality.quality_report(problem.mesh)}
            results["dofs"] = problem.dofs()
            results["load"] = problem.load_report
            results["units"] = units_of(case)
            log.log(progress, "[%s] %d dofs, %d cells, %d rank(s)", case.name, results["dofs"],
                    results["mesh"]["cells"], comm.size)

            def report(step):
                after_p1 = bool(results["steps"]) and _reaches_full_load_at_p1(results["steps"][-1])
                results["steps"].append(step.__dict__)
                state = "converged" if step.converged else f"diverged (SNES reason {step.reason})"
                then = "" if step.converged or after_p1 else "; cutting back"  # else: the fallback's warning
                bar = "#" * int(20 * step.load) if step.converged else ""
                log.log(progress, "[%s] [%-20s] %sload %6.3f (increment %.3g): %s in %d Newton iterations, %.2f s%s",
                        case.name, bar, "P1 " if step.degree == 1 else "", step.load, step.increment, state,
                        step.iterations, step.seconds, then)
                if _reaches_full_load_at_p1(step.__dict__):  # nested: the one long solve, silent until it ends
                    log.log(progress, "[%s] P%d Newton solve at the full load from the P1 displacement (%d dofs)",
                            case.name, case.degree, results["dofs"])

            problem.solve(report=report, nested=case.nested, **case.stepping)
            results["measures"] = measure(case, problem)
            if case.error_estimate:
                results["error_estimate"] = error_estimate.estimate(case, problem, results["measures"], measure)
            if fields:
                with writing(work, out, comm):
                    write_fields(problem, work, case.lambda_c)
                    solutions.save(problem, work / "solution.npz")
            if on_converged:
                agree(comm, lambda: on_converged(problem, results))
            results["status"] = "converged"
            m = results["measures"]
            summary = {k: v for k, v in m.items() if isinstance(v, float) and not math.isnan(v)}
            log.log(progress, "[%s] done: %s", case.name, ", ".join(f"{k} = {v:.4g}" for k, v in summary.items()))
        except ConvergenceError as exc:  # the same on every rank: SNES reasons are collective
            results.update(status="failed", error=str(exc))
            log.error("[%s] FAILED: %s", case.name, exc)
        except UserError:  # found on every rank alike (solver options): nothing to install
            if comm.rank == 0:
                shutil.rmtree(work, ignore_errors=True)
            raise
        except Exception as exc:
            if errors.interrupted():  # PETSc reports an interrupted callback as its own error
                abandon()
                raise KeyboardInterrupt from exc
            log.exception("[%s] FAILED: %s: %s", case.name, type(exc).__name__, exc)
            if comm.size > 1 and not getattr(exc, "agreed", False):  # the other ranks may be in a collective
                exc.log_file = work / "run.log"  # type: ignore[attr-defined]  # the traceback's file, for cli.py
                raise
            results.update(status="failed", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
            exc.log_file = out / "run.log"  # type: ignore[attr-defined]  # the traceback's file, for cli.py
            finish()
            raise
        except BaseException:  # Ctrl-C, SIGTERM: nothing replaces the earlier results
            abandon()
            raise
        finish()
    return results
