"""One parametric inversion end to end (``fibrousx invert``): check the
input, fit, write ``results.json`` and the plots into the output folder;
the command's entry (:func:`main`; its arguments are
:mod:`.arguments`), which hands ``--control field`` to
:mod:`.field_inversion`.

Every input check comes before any mesh is built (:mod:`.beads`,
:func:`fibrousx.inverse.model.parameter_names`); beads that the mesh does
not hold (between the curved cell or gel surface and its polygonal mesh)
are dropped after meshing, with their count.  The output folder follows
:func:`fibrousx.run.run`: the work goes into a hidden folder beside it that
replaces it when the inversion ends.  A forward solve that fails ends the
inversion with ``"status": "failed"`` and the parameters it failed at.

Output folder: ``results.json`` (the case; bead counts; estimates, standard
errors, correlations and identifiability; misfit per model evaluation;
per-bead residuals; the cost in PDE work beside that of one forward solve
from rest at the estimate), ``run.log``, ``fit.png`` (measured against
fitted bead displacements, per component) and ``residuals.png`` (the
residual's size at each bead, in the (ρ, z) plane of the cell's long axis:
where the model does not fit).
"""

from __future__ import annotations

import hashlib
import logging
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from fibrousx.inverse import beads as bead_files
from fibrousx.inverse.model import BeadModel, ForwardFailure, parameter_names
from fibrousx.inverse.parametric import fit
from fibrousx.results import write_json
from fibrousx.run import RUN_FILES, agree, install, log_file, prepare, solver_settings
from fibrousx.sampling import SymmetryMap, mirror_planes

log = logging.getLogger(__name__)

#: What an inversion writes into its folder.
FILES = (*RUN_FILES, "fit.png", "residuals.png")


#: Fewest beads for the field control (below, the data cannot resolve a
#: surface field beyond its affine part: use the parametric control).
FIELD_MIN_BEADS = 30


def case_unit(geometry, flag, path):
    """The case's length unit for the beads: an ImportedCell's own (``unit``:
    µm or R; ``--case-units`` must agree with it), else ``--case-units``
    (``flag``), else None (the beads' unit)."""
    own = getattr(geometry, "length_unit", None)
    own = "um" if own == "µm" else own
    if own is not None and flag is not None and flag.replace("µm", "um") != own:
        raise bead_files.BeadError(f"{path}: --case-units {flag} contradicts the case's unit = {own!r}")
    return own or flag


def load(case, path, units=None, case_units=None, material=(), rotation=False, control="parametric"):
    """The beads of ``path`` in the case's unit, screened against the
    geometry (inside the cell, outside the gel), and the parameter names;
    every check of the module docstring, before any mesh."""
    names = parameter_names(case, material, rotation)
    beads = bead_files.read_beads(path, units)
    if beads.unit != "R":  # R: the case's own unit, whatever it is
        beads = bead_files.to_case_unit(beads, case_unit(case.geometry, case_units, path) or beads.unit)
    geometry = case.geometry
    reduced = SymmetryMap(beads.x, geometry.axisymmetric, mirror_planes(geometry))
    inside, outside = bead_files.inside_cell_or_outside_gel(geometry, reduced.model_points)
    beads, counts = bead_files.screen(beads, inside, outside, log=log.warning)
    if control == "field" and len(beads) < FIELD_MIN_BEADS:
        raise bead_files.BeadError(f"{path}: {len(beads)} beads for the field control, which needs at least "
                                   f"{FIELD_MIN_BEADS} to resolve a cell-surface displacement; use --control "
                                   "parametric")
    if 3 * len(beads) <= len(names):
        n = len(beads)
        raise bead_files.BeadError(f"{path}: {n} bead{'s' if n != 1 else ''} ({3 * n} displacement components) cannot "
                                   f"determine {len(names)} parameters ({', '.join(names)}); need more data than "
                                   "parameters")
    return beads, names, counts


def plots(out, result):
    """fit.png and residuals.png (module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    b = {k: np.asarray(v) for k, v in result["beads"].items()}
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.4), dpi=110)
    for k, ax in enumerate(axes):
        m, f = b["measured"][:, k], b["fitted"][:, k]
        lim = [min(m.min(), f.min()), max(m.max(), f.max())]
        ax.plot(lim, lim, color="0.6", lw=1)
        ax.plot(m, f, ".", ms=3)
        ax.set(xlabel=f"measured u{'xyz'[k]}", ylabel=f"fitted u{'xyz'[k]}")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{len(m)} beads, rms residual {result['rms_residual']:.3g}")
    fig.tight_layout()
    fig.savefig(out / "fit.png")
    plt.close(fig)
    x = b["x"]
    size = np.linalg.norm(b["residual"], axis=1)
    fig, ax = plt.subplots(figsize=(5, 4.2), dpi=110)
    sc = ax.scatter(np.hypot(x[:, 0], x[:, 1]), x[:, 2], c=size, s=8, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="|fitted − measured|")
    ax.set(xlabel="distance from the long axis", ylabel="z", title="residual at each bead", aspect="equal")
    fig.tight_layout()
    fig.savefig(out / "residuals.png")
    plt.close(fig)


def drop_outside_mesh(model, beads, counts):
    """``beads`` without those the model's mesh does not hold (logged, counted
    in ``counts``); the model restricted to the others."""
    outside = np.zeros(len(beads), dtype=bool)
    outside[model.sampler.outside] = True
    if outside.any():
        log.warning("dropped %d beads that the mesh does not hold (lines %s)", outside.sum(),
                    ", ".join(map(str, beads.lines[outside][:10])))
        beads = beads.subset(~outside)
        model.restrict(~outside)
    counts["outside_mesh"], counts["used"] = int(outside.sum()), len(beads)
    return beads


def in_folder(out, files, results, comm, body):
    """Run ``body(work)`` (which fills ``results``) in a hidden working folder
    that replaces ``out`` when it ends (:func:`fibrousx.run.install`); a
    :class:`ForwardFailure` ends it with ``"status": "failed"`` and its
    message, an interrupt or a bug leaves no folder behind."""
    work = agree(comm, lambda: prepare(out, files=files), root_only=True)
    tic = time.perf_counter()
    with log_file(work / "run.log", comm):
        try:
            body(work)
        except ForwardFailure as exc:  # SNES reasons are collective: the same on every rank
            results.update(status="failed", error=str(exc))
            log.error("[%s] FAILED: %s", results["case"].get("name", ""), exc)
        except BaseException:
            if comm.rank == 0:
                shutil.rmtree(work, ignore_errors=True)
            raise
        results["seconds"] = time.perf_counter() - tic

        def store():
            write_json(work / "results.json", results)
            install(work, out, results["status"] == "converged")

        agree(comm, store, root_only=True)
    return results


def cost_beside_a_forward_solve(model, reach):
    """(cost, cost of one forward solve from rest to the estimate, their
    ratio): ``reach()`` solves at the estimate after :meth:`BeadModel.reset`."""
    cost = dict(model.counts)
    model.reset()
    reach()
    reference = {k: model.counts[k] - cost[k] for k in cost}
    return {"cost": cost, "forward_solve_from_rest": reference,
            "cost_in_forward_solves": {k: cost[k] / reference[k] for k in ("jacobian_assemblies", "linear_solves")
                                       if reference[k]}}


def invert(case, beads_path, out, *, units=None, case_units=None, material=(), rotation=False,
           comm=MPI.COMM_WORLD) -> dict:
    """Fit ``case``'s contraction (and ``material`` parameters, the drift) to
    the beads of ``beads_path``; write the output folder ``out``; returns the
    results (``"status"``: ``"converged"`` or ``"failed"``)."""
    out = Path(out)
    beads, names, counts = load(case, beads_path, units, case_units, material, rotation)
    results = {"case": case.parameters(), "control": "parametric", "beads_file": str(beads_path),
               "beads_sha256": hashlib.sha256(Path(beads_path).read_bytes()).hexdigest()[:16],
               "length_unit": beads.unit, "bead_counts": counts, "parameters": list(names), "status": "running"}

    def body(work):
        nonlocal beads
        model = BeadModel(case, beads.x, material, rotation, comm)
        try:
            log.info("[%s] inverting %d beads for %s", case.name, len(beads), ", ".join(names))
            beads = drop_outside_mesh(model, beads, counts)
            results["dofs"] = model.problem.dofs()
            results["solver"] = solver_settings(model.problem.solver, case)
            fitted = fit(model, beads, log=lambda text: log.info("[%s] %s", case.name, text))
            x = fitted.pop("x")
            results.update(fitted, status="converged", **cost_beside_a_forward_solve(model, lambda: model.solve(x)))
            if not fitted["success"]:  # the estimates stay in results.json, but are not a result
                results.update(status="failed", error=f"the fit stopped before it converged after "
                               f"{fitted['evaluations']} model evaluations: {fitted['message']}")
            if comm.rank == 0:
                plots(work, results)
            log.info("[%s] %s", case.name, ", ".join(
                f"{k} = {v['value']:.5g} ± {v['std_error']:.2g}" if v["identified"] else f"{k}: not identified"
                for k, v in results["estimates"].items()))
        finally:
            model.destroy()

    return in_folder(out, FILES, results, comm, body)


def main(args):
    """``fibrousx invert`` (:func:`fibrousx.inverse.arguments.add_arguments`); the exit code."""
    from fibrousx.errors import EXIT_FAILED, UserError
    from fibrousx.run import case_folder, load_case

    case = load_case(args.case)
    out = Path(args.out) if args.out else case_folder("output", f"{case.name}-inverse")
    material = tuple(k.strip() for k in args.free_material.split(",")) if args.free_material else ()
    if args.control == "field":
        from fibrousx.inverse.field_inversion import invert_field

        if material:
            raise UserError(f"--free-material {args.free_material}: the field control fits the cell-surface "
                            "displacement and the drift only; use --control parametric")
        results = invert_field(case, args.beads, out, units=args.units, case_units=args.case_units,
                               rotation=args.rotation, alpha=args.alpha, max_iterations=args.max_iterations,
                               resume=args.resume, method=args.method, basis=args.basis,
                               modes=args.modes)
    else:
        for flag, given in (("--alpha", args.alpha is not None), ("--resume", args.resume),
                            ("--method", args.method is not None), ("--basis", args.basis is not None),
                            ("--modes", args.modes is not None)):
            if given:
                raise UserError(f"{flag} belongs to the field control: add --control field")
        results = invert(case, args.beads, out, units=args.units, case_units=args.case_units, material=material,
                         rotation=args.rotation)
    if results["status"] != "converged":
        if MPI.COMM_WORLD.rank == 0:
            print(f"fibrousx: failed: {case.name}: {results.get('error')} (see {out / 'results.json'})",
                  file=sys.stderr, flush=True)
        return EXIT_FAILED
    log.info("wrote %s", out)
