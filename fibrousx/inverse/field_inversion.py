"""One field inversion end to end (``fibrousx invert --control field``):
the cell-surface displacement and the stage drift from the beads
(:mod:`.field`), by default in the surface's Laplace–Beltrami modes by
Gauss–Newton (:mod:`.surface_basis`, with its truncation check), or on
every control DOF by L-BFGS-B (:func:`.field.fit_field`) or Gauss–Newton
(:mod:`.gauss_newton`) with ``--method``; the regularisation weight by
continuation (:mod:`.regularisation`), checkpointed every iteration
(:mod:`.checkpoint`).

The output folder follows :func:`fibrousx.inverse.command.in_folder` (a
hidden working folder that replaces it at the end; a forward solve that
fails ends the inversion with ``"status": "failed"``, the weight and
iteration it failed at, and so does a fit at the chosen weight that
stopped before it converged (its estimates kept); an interrupt leaves the checkpoint, which
``--resume`` continues, and no results folder).  Every input check comes
before any mesh is built.

Output folder: ``results.json`` (the case; bead counts; the chosen α, its
criterion and the continuation's path (α, χ², ∫_Γ|∇_Γ m|², iterations, PDE
work, seconds and peak memory per α); the method;
the drift; the misfit history per iteration; per-bead residuals; the
surface displacement's size; the surface forces, net force, contractility
and force dipole (:mod:`fibrousx.tractions`); the cost in PDE work beside
one forward solve from rest), ``run.log``, ``solution.npz`` (the fitted
displacement, which on Γ is the recovered surface displacement: ``fibrousx
sample`` reads it), ``displacement.bp`` (VTX: the displacement and the
consistent nodal surface forces), ``tractions.bp`` (VTX: the facet
traction field), ``fit.png`` and ``residuals.png`` (as the parametric
control's), ``lcurve.png`` (χ² against ∫|∇_Γ m|² along the path, the
choice marked) and ``misfit.png`` (J and χ² per iteration, each α in its
colour).  Lengths in the case's unit, forces in its force unit (stress
unit times length unit squared).
"""

from __future__ import annotations

import functools
import logging
import math
import resource
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from fibrousx import solutions, tractions
from fibrousx.inverse import checkpoint
from fibrousx.inverse.beads import Beads
from fibrousx.inverse.command import FILES as PARAMETRIC_FILES
from fibrousx.inverse.command import cost_beside_a_forward_solve, drop_outside_mesh, in_folder, load, plots
from fibrousx.inverse.field import Controls, FieldModel, fit_field
from fibrousx.inverse.gauss_newton import fit_gauss_newton
from fibrousx.inverse.model import ForwardFailure, InverseError
from fibrousx.inverse.regularisation import choose, discrepancy_factor, first_weight, is_refinement, next_weight
from fibrousx.inverse.surface_basis import TANGENT_SOLVERS, SurfaceBasis, check_modes, fit_modal
from fibrousx.run import agree, displacement_in_user_units, write_vtx

log = logging.getLogger(__name__)

#: What a field inversion writes into its folder.
FILES = (*PARAMETRIC_FILES, "lcurve.png", "misfit.png", "tractions.bp")
#: The optimisers of ``--method`` (``--basis none``), the first the default: on the 3D octant
#: (benchmarks/bench_inverse_field.py, 3 711 DOFs, α = 100), where GAMG's
#: linear solves cost more than the Jacobian assemblies, Gauss–Newton needed
#: about 1.5 times L-BFGS-B's linear solves to reach its J (200 iterations);
#: on the axisymmetric spheroid Gauss–Newton costs 3–7 times fewer
#: assemblies (the README).
METHODS = {"lbfgs": fit_field, "gauss-newton": fit_gauss_newton}
#: The floor of a norm that divides (the change of a zero field is its own norm).
TINY = float(np.finfo(float).tiny)


def in_model_units(beads, R) -> Beads:
    """``beads`` with lengths in units of R (the model's)."""
    return Beads(beads.x / R, beads.u / R, None if beads.sigma is None else beads.sigma / R, beads.lines, "R",
                 beads.source)


def surface_forces(problem):
    """(nodal force Function, traction Function, the summary for
    results.json) at the solved state, in the case's units
    (:func:`fibrousx.tractions.surface_forces`: the consistent reactions on
    the cell surface, whole surface on every rank)."""
    found = tractions.surface_forces(problem, "cell")
    summary = found.summary() | {"points": found.points.tolist(), "forces": found.forces.tolist()}
    return found.reaction, found.traction, summary


def write_fields(problem, work, forces, traction):
    """displacement.bp (u and the nodal forces) and tractions.bp (VTX, :func:`fibrousx.run.write_vtx`)."""
    write_vtx(problem, work, {"displacement.bp": [displacement_in_user_units(problem), forces],
                              "tractions.bp": [traction]})


def field_plots(out, results):
    """lcurve.png and misfit.png (module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = results["alpha"]["path"]
    chosen = results["alpha"]["chosen_index"]
    fig, ax = plt.subplots(figsize=(5, 4.2), dpi=110)
    order = np.argsort([e["alpha"] for e in path])
    reg = np.array([max(path[i]["regularisation"], 1e-300) for i in order])
    chi2 = np.array([path[i]["chi2"] for i in order])
    ax.loglog(reg, chi2, "o-", ms=4)
    for i, r, c in zip(order, reg, chi2):
        ax.annotate(f"{path[i]['alpha']:.2g}", (r, c), fontsize=7, textcoords="offset points", xytext=(4, 4))
    ax.loglog([max(path[chosen]["regularisation"], 1e-300)], [path[chosen]["chi2"]], "o", ms=11, mfc="none",
              color="C3", label=f"chosen α = {path[chosen]['alpha']:.3g}")
    if results["alpha"].get("target_chi2"):
        ax.axhline(results["alpha"]["target_chi2"], color="0.5", ls="--", lw=1, label="τ N")
    ax.set(xlabel="∫|∇_Γ m|² dΓ", ylabel="χ²", title="L-curve (labels: α)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "lcurve.png")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.8), dpi=110)
    history = results["misfit_history"]
    alphas = sorted({h["alpha"] for h in history}, reverse=True)
    for k, a in enumerate(alphas):
        idx = [i for i, h in enumerate(history) if h["alpha"] == a]
        ax.semilogy(idx, [history[i]["J"] for i in idx], "-", color=f"C{k % 10}", label=f"α = {a:.2g}")
        ax.semilogy(idx, [history[i]["chi2"] / 2 for i in idx], ":", color=f"C{k % 10}")
    ax.set(xlabel=f"{results['method']} iteration (all weights)", ylabel="J (solid), ½χ² (dotted)")
    ax.legend(fontsize=6, ncol=2)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "misfit.png")
    plt.close(fig)


def peak_memory_mb(comm) -> float:
    """The peak resident memory so far, summed over the ranks (MB)."""
    return comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) / 1024


def check_options(alpha, max_iterations, method, basis=None, modes=None, tangent_solver="direct"):
    if tangent_solver not in TANGENT_SOLVERS:
        raise InverseError(f"tangent solver {tangent_solver!r}: choose from {', '.join(TANGENT_SOLVERS)}")
    if basis is not None:
        check_modes(basis, modes)
    elif modes is not None:
        check_modes("none" if method is not None else "laplace-beltrami", modes)
    if basis not in (None, "none") and method is not None:
        raise InverseError(f"--method {method}: a surface basis is fitted by Gauss–Newton in its modes "
                           "(scipy's least_squares); drop --method or --basis")
    if method is not None and method not in METHODS:
        raise InverseError(f"--method {method}: choose from {', '.join(METHODS)}")
    if alpha is not None and not (math.isfinite(alpha) and alpha >= 0):
        raise InverseError(f"--alpha {alpha:g}: the regularisation weight must be a finite number ≥ 0")
    if max_iterations < 1:
        raise InverseError(f"--max-iterations {max_iterations}: give at least 1")


def invert_field(case, beads_path, out, *, units=None, case_units=None, rotation=False, alpha=None,
                 max_iterations=200, resume=False, method=None, basis=None, modes=None, tangent_solver="direct",
                 comm=MPI.COMM_WORLD) -> dict:
    """Fit the cell-surface displacement of ``case`` and the stage drift to
    the beads of ``beads_path`` (module docstring) with the optimiser
    ``method`` (:data:`METHODS`) on every control DOF (``basis`` "none"),
    or in the surface basis ``basis`` with ``modes`` per component
    (:mod:`.surface_basis`, its tangent-linear solves by ``tangent_solver``);
    by default the Laplace–Beltrami basis unless a ``method`` is given;
    returns the results."""
    check_options(alpha, max_iterations, method, basis, modes, tangent_solver)
    basis = basis or ("none" if method is not None else "laplace-beltrami")
    if basis == "none":
        method = method or next(iter(METHODS))
    out = Path(out)
    beads, names, counts = load(case, beads_path, units, case_units, (), rotation, control="field")
    key = checkpoint.fingerprint(case, beads, {"rotation": rotation, "alpha": alpha, **(
        {"basis": basis, "modes": modes} if basis != "none" else {})})
    where = checkpoint.path_for(out)
    if resume:
        agree(comm, lambda: checkpoint.check(where, key), root_only=True)
    results = {"case": case.parameters(), "control": "field", "beads_file": str(beads_path), "length_unit": beads.unit,
               "bead_counts": counts, "method": method or "least-squares (Gauss–Newton, trf) in the modes",
               "status": "running"}

    def body(work):
        model = FieldModel(case, beads.x, rotation=rotation, comm=comm)
        try:
            used = drop_outside_mesh(model, beads, counts)
            if basis == "none":
                fit, modal = METHODS[method], None
            else:
                modal = SurfaceBasis(model, Controls(model), modes)
                fit = functools.partial(fit_modal, basis=modal, tangent_solver=tangent_solver)
                results["basis"] = modal.summary()
            _continue(model, in_model_units(used, model.R), used, alpha, max_iterations, fit, resume, key, where,
                      results, work, comm)
            if modal is not None:
                results["basis"]["truncation"] = truncation_check(model, modal, in_model_units(used, model.R),
                                                                  results, tangent_solver, max_iterations)
        finally:
            model.destroy()

    results = in_folder(out, FILES, results, comm, body)
    if results["status"] == "converged" and comm.rank == 0:
        checkpoint.remove(where)
    return results


def _continue(model, scaled, used, alpha, max_iterations, fit, resume, key, where, results, work, comm):
    """The continuation in α from the start or the checkpoint, then the outputs."""
    name = model.case.name
    R = model.R
    controls = Controls(model)
    coordinates = controls.coordinates()
    m_start = model.affine(model.case.contraction)
    tau = discrepancy_factor(scaled.u.size) if scaled.sigma is not None else None
    target = tau * scaled.u.size if tau is not None else None
    nd = len(model.nuisance)
    results.update(dofs=model.problem.dofs(), control_dofs=controls.size, drift_parameters=list(model.nuisance))
    if resume:
        state = checkpoint.read(where, key, coordinates)
        alpha0, path, history, current = state["alpha0"], state["path"], state["history"], state["current"]
        ms, drifts = list(state["ms"]), list(state["drifts"].reshape(-1, nd))
        log.info("[%s] resuming from %s: %d weights done, %s", name, where, len(path),
                 f"α = {current['alpha']:.4g} at iteration {current['iteration']}" if current else "none in progress")
    else:
        state, current, path, history, ms, drifts = None, None, [], [], [], []
        unit = model.regularisation(model.G["epsilon_a"] + model.G["epsilon_b"])
        alpha0 = first_weight(model.terms(m_start, scaled)[0], unit) if alpha is None else alpha
    log.info("[%s] field control: %d beads, %d control DOFs, %s", name, len(scaled), controls.size,
             "α given" if alpha is not None else f"α by the discrepancy principle (τ = {tau:.4g})"
             if target is not None else "α by the L-curve")

    writer = checkpoint.Writer(where, coordinates, comm, history if resume else None)

    def save(now, m, drift):
        writer.write({"fingerprint": key, "alpha0": alpha0, "path": path, "history": history,
                      "current": now, "ms": ms, "drifts": drifts, "m": m, "drift": drift})

    while (a := next_weight(path, alpha0, target, alpha)) is not None:
        refinement = is_refinement(path, target)
        if current is not None and current["alpha"] == a:
            m0, d0, done = controls.scatter(state["m"], m_start), state["drift"], current["iteration"]
        elif path:
            near = int(np.argmin([abs(math.log(e["alpha"] / a)) if a > 0 and e["alpha"] > 0 else
                                  abs(e["alpha"] - a) for e in path]))
            m0, d0, done = controls.scatter(ms[near], m_start), drifts[near], 0
        else:
            m0, d0, done = m_start, np.zeros(nd), 0
        current = None
        model.alpha = a

        def on_iteration(k, m, d, J, data, reg, a=a, done=done):
            history.append({"alpha": a, "iteration": done + k, "J": float(J), "chi2": 2 * data,
                            "regularisation": 2 * reg})
            save({"alpha": a, "iteration": done + k}, controls.gather(m), d)

        before, tic = dict(model.counts), time.perf_counter()
        try:
            fitted = fit(model, scaled, m0, d0, max(max_iterations - done, 1), on_iteration=on_iteration,
                               controls=controls, log=lambda text: log.info("[%s] %s", name, text))
        except ForwardFailure as exc:
            it = history[-1]["iteration"] + 1 if history and history[-1]["alpha"] == a else done + 1
            raise ForwardFailure(f"{exc} (α = {a:.4g}, iteration {it}; the checkpoint {where} holds the "
                                 "last iteration)") from None
        entry = {"alpha": a, "chi2": 2 * fitted["data"], "regularisation": 2 * fitted["regularisation"],
                 "iterations": done + fitted["iterations"], "evaluations": fitted["evaluations"],
                 "success": fitted["success"], "message": fitted["message"], "refinement": refinement,
                 "counts": {k: v - before.get(k, 0) for k, v in model.counts.items()},
                 "seconds": time.perf_counter() - tic, "peak_memory_mb": peak_memory_mb(comm)}
        path.append(entry)
        ms.append(controls.gather(fitted["m"]))
        drifts.append(fitted["drift"])
        save(None, np.zeros(0), np.zeros(0))
        log.info("[%s] α = %.4g: χ² = %.6g, ∫|∇m|² = %.4g after %d iterations", name, a, entry["chi2"],
                 entry["regularisation"], entry["iterations"])
    chosen, criterion = choose(path, target, alpha, tau)
    a = path[chosen]["alpha"]
    log.info("[%s] chosen α = %.4g: %s", name, a, criterion)
    m, d = controls.scatter(ms[chosen], m_start), np.asarray(drifts[chosen])
    model.alpha = a
    results.update(cost_beside_a_forward_solve(model, lambda: model.reach({"m": m})))
    fitted = model.predicted(m, d) * R
    residual = fitted - used.u
    drift = {k: float(v * (R if k.startswith("t_") else 1.0)) for k, v in zip(model.nuisance, d)}
    surface = controls.gather(m) * R
    forces, traction, summary = surface_forces(model.problem)
    stopped = None if path[chosen]["success"] else (
        f"the fit at the chosen α = {a:.4g} stopped before it converged ({path[chosen]['message']}); its "
        "estimates are kept in results.json: raise --max-iterations or check the data")
    if stopped:
        log.error("[%s] %s", name, stopped)
    results.update(
        status="failed" if stopped else "converged", **({"error": stopped} if stopped else {}),
        alpha={"value": a, "criterion": criterion, "tau": tau,
               "target_chi2": target, "chosen_index": chosen, "path": path},
        drift=drift, misfit_history=history, chi2=path[chosen]["chi2"],
        rms_residual=float(np.sqrt(np.mean((residual**2).sum(axis=1)))),
        surface_displacement={"largest_component": float(np.abs(surface).max(initial=0.0)),
                              "coordinates": (coordinates[:, :3] * R).tolist(), "component": coordinates[:, 3]
                              .astype(int).tolist(), "value": surface.tolist()},
        tractions=summary,
        beads={"line": used.lines.tolist(), "x": used.x.tolist(), "measured": used.u.tolist(),
               "fitted": fitted.tolist(), "residual": residual.tolist()})
    solutions.save(model.problem, work / "solution.npz")
    write_fields(model.problem, work, forces, traction)
    if comm.rank == 0:
        plots(work, results)
        field_plots(work, results)
    log.info("[%s] drift %s; rms residual %.4g", name, ", ".join(f"{k} = {v:.4g}" for k, v in drift.items()),
             results["rms_residual"])


def truncation_check(model, basis, scaled, results, tangent_solver, max_iterations) -> dict:
    """The fit at the chosen α again with twice the modes per component
    (:mod:`.surface_basis`), from the chosen fit: the relative L²(Γ) change
    of m, |c_2K − c_K| / |c_K| in the M-orthonormal nested bases, and the
    changes of χ² and of the contractility."""
    chosen = results["alpha"]["path"][results["alpha"]["chosen_index"]]
    controls = basis.controls
    m = controls.scatter(np.asarray(results["surface_displacement"]["value"]) / model.R,
                         np.zeros_like(model.g.x.array))
    drift = np.array([results["drift"][k] / (model.R if k.startswith("t_") else 1.0) for k in model.nuisance])
    before = dict(model.counts)
    model.alpha = results["alpha"]["value"]
    c = basis.coefficients(m, doubled=True)
    try:
        fitted = fit_modal(model, scaled, m, drift, max_iterations, basis=basis, doubled=True,
                           tangent_solver=tangent_solver)
    except ForwardFailure as exc:
        log.warning("[%s] the truncation check failed: %s", model.case.name, exc)
        return {"error": str(exc)}
    change = float(np.linalg.norm(fitted["coefficients"] - c)) / max(float(np.linalg.norm(c)), TINY)
    contractility = tractions.surface_forces(model.problem, "cell").summary()["contractility"]
    reference = results["tractions"]["contractility"]
    out = {"modes": int(len(fitted["coefficients"])), "relative_change_m": change,
           "chi2": 2 * fitted["data"], "chi2_with_K": chosen["chi2"],
           "contractility_relative_change": (float(contractility / reference - 1) if reference else None),
           "iterations": fitted["iterations"], "success": fitted["success"], "message": fitted["message"],
           "counts": {k: v - before.get(k, 0) for k, v in model.counts.items()}}
    log.info("[%s] truncation check, %d modes against %d: m changes by %.3g (relative L²(Γ)), the contractility "
             "by %s", model.case.name, out["modes"], results["basis"]["modes"], change,
             f"{contractility / reference - 1:.3g}" if reference else "— (none at K)")
    return out
