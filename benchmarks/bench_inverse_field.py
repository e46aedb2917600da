"""What a field inversion costs per regularisation weight: optimiser
iterations, forward solves, Jacobian assemblies and linear solves (all; of
them the tangent-linear and adjoint solves; Gauss–Newton Hessian products),
each beside one forward solve from rest at the estimate (the same load
stepping), wall time, peak memory (ru_maxrss summed over ranks, at the end
of each weight).

    stack/run python3 benchmarks/bench_inverse_field.py --h 0.4 --beads 300 --alpha 100 --max-iterations 5  # small
    stack/run mpirun -n 2 python3 benchmarks/bench_inverse_field.py --h 0.1 --h-max 0.5 --beads 2000  # ≈ 50 000 DOFs
    stack/run python3 benchmarks/bench_inverse_field.py --h 0.4 --alpha 1e-3      # one fixed weight
    stack/run python3 benchmarks/bench_inverse_field.py --h 0.4 [--modes K] [--tangent-solver iterative]
        # the default: Laplace–Beltrami modes by Gauss–Newton (fibrousx.inverse.surface_basis)
    stack/run python3 benchmarks/bench_inverse_field.py --h 0.4 --method lbfgs|gauss-newton  # every surface DOF

(inversion meshes: h 0.4 → 3 711 DOFs; h 0.1 with h_max 0.6 → 32 994, with 0.45 → 62 250.)
The 3D octant (OctantCell, L = 6 R) of a prolate spheroid (α = 0.4),
fibrous gel (χ = 10, λc = 1.04, m = 5); the truth is the affine contraction
ε_a = 0.15, ε_b = 0.35 with a stage drift, the start the case's
(volume contraction 0.3, β = 0.8); beads at random 3D positions in the
shell 1.6 R < ρ < 4 R (mapped into the octant), Gaussian noise of
``--noise`` times the largest displacement, σ given (so α by the
discrepancy principle unless ``--alpha``).  The data come from the forward
solver on a finer mesh (h and h_max × ``--data-refinement``, growth 0.3).  The
inversion runs through :func:`fibrousx.inverse.field_inversion.invert_field`
(the command's own path, checkpoints included) into a temporary folder.
Times are wall seconds on rank 0.  Against the truth: the recovered surface
displacement's relative ℓ² error over the control DOFs (the true affine
data at the DOFs) and the contractility against that of a forward solve at
the truth on the inversion's mesh; with a basis, its modes and the
truncation check (2K modes at the chosen α).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from fibrousx import tractions
from fibrousx.case import Case
from fibrousx.inverse.field_inversion import invert_field, peak_memory_mb
from fibrousx.inverse.model import BeadModel

MATERIAL = {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 10.0, "lambda_c": 1.04, "m": 5.0}
TRUTH = np.array([0.15, 0.35, 0.02, -0.01, 0.03])


def case(h, growth, h_max=1.5):
    return Case.from_dict({"geometry": {"type": "OctantCell", "L": 6.0, "h_max": h_max, "R": 1.0, "alpha": 0.4,
                                        "h_cell": h, "growth": growth},
                           "material": MATERIAL, "loading": {"volume_contraction": 0.3, "beta": 0.8}},
                          name="octant")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--h", type=float, default=0.4, help="h_cell of the inversion's mesh (default 0.4)")
    p.add_argument("--h-max", type=float, default=1.5, help="the largest element, far from the cell (default 1.5)")
    p.add_argument("--data-refinement", type=float, default=0.6, help="the data mesh's h_cell over --h")
    p.add_argument("--beads", type=int, default=300)
    p.add_argument("--noise", type=float, default=0.01)
    p.add_argument("--alpha", type=float, help="a fixed weight (default: the discrepancy principle)")
    p.add_argument("--max-iterations", type=int, default=200)
    p.add_argument("--method", help="lbfgs (default) or gauss-newton (the full field control)")
    p.add_argument("--basis", help="laplace-beltrami (the default unless --method) or none")
    p.add_argument("--modes", type=int, help="modes per component (default: the bead-spacing rule)")
    p.add_argument("--tangent-solver", default="direct", help="with a basis: direct (MUMPS LU, default) or "
                   "iterative (the Newton solver's KSP)")
    args = p.parse_args()
    comm = MPI.COMM_WORLD
    say = print if comm.rank == 0 else (lambda *a, **k: None)
    rng = np.random.default_rng(1)
    d = rng.standard_normal((args.beads, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    x = d * rng.uniform(1.6, 4.0, args.beads)[:, None]
    tic = time.perf_counter()
    fine = BeadModel(case(args.h * args.data_refinement, 0.3, args.h_max * args.data_refinement), x, comm=comm)
    exact = fine.displacements(TRUTH)
    say(f"data: {fine.problem.dofs()} DOFs (finer mesh), {time.perf_counter() - tic:.1f} s", flush=True)
    fine.destroy()
    keep = np.isfinite(exact).all(axis=1) & (np.abs(exact).sum(axis=1) > 0)
    sigma = args.noise * np.abs(exact).max()
    noisy = exact + sigma * rng.standard_normal(exact.shape)
    folder = Path(comm.bcast(tempfile.mkdtemp(prefix="bench-field-") if comm.rank == 0 else None))
    if comm.rank == 0:
        rows = np.hstack([x[keep], noisy[keep], np.full((keep.sum(), 1), sigma)])
        (folder / "beads.csv").write_text("# units: R\nx,y,z,ux,uy,uz,sigma\n" + "\n".join(
            ",".join(f"{v:.12g}" for v in r) for r in rows) + "\n")
    comm.barrier()
    tic = time.perf_counter()
    res = invert_field(case(args.h, 0.5, args.h_max), folder / "beads.csv", folder / "out", alpha=args.alpha,
                       max_iterations=args.max_iterations, method=args.method, basis=args.basis, modes=args.modes,
                       tangent_solver=args.tangent_solver, comm=comm)
    seconds = time.perf_counter() - tic
    memory = peak_memory_mb(comm)
    if res["status"] != "converged":
        say(f"FAILED: {res.get('error')}")
        return 1
    say(f"inversion ({res['method']}): {res['dofs']} DOFs, {res['control_dofs']} control DOFs, "
        f"{res['bead_counts']['used']} beads, {comm.size} rank(s); {seconds:.1f} s in all; peak memory {memory:.0f} MB")
    ref = res["forward_solve_from_rest"]
    say(f"one forward solve from rest: {ref['jacobian_assemblies']} Jacobian assemblies, "
        f"{ref['linear_solves']} linear solves, {ref['newton_iterations']} Newton iterations")
    say(f"{'alpha':>10} {'J':>10} {'chi2/N':>8} {'iters':>6} {'fwd':>5} {'Newton':>6} {'J asm':>6} {'lin':>6} "
        f"{'tang':>5} {'adj':>5} {'Hv':>5} {'J asm/fwd':>9} {'lin/fwd':>8} {'s':>7} {'MB':>6}")
    n = 3 * res["bead_counts"]["used"]
    for e in res["alpha"]["path"]:
        c = e["counts"]
        say(f"{e['alpha']:10.4g} {(e['chi2'] + e['alpha'] * e['regularisation']) / 2:10.6g} {e['chi2'] / n:8.4f} "
            f"{e['iterations']:6d} {c['forward_solves']:5d} "
            f"{c['newton_iterations']:6d} {c['jacobian_assemblies']:6d} {c['linear_solves']:6d} "
            f"{c.get('tangent_solves', 0):5d} {c.get('adjoint_solves', 0):5d} {c.get('hessian_products', 0):5d} "
            f"{c['jacobian_assemblies'] / ref['jacobian_assemblies']:9.1f} "
            f"{c['linear_solves'] / ref['linear_solves']:8.1f} "
            f"{e['seconds']:7.1f} {e['peak_memory_mb']:6.0f}")
    say(f"chosen α = {res['alpha']['value']:.4g} ({res['alpha']['criterion']}); drift "
        + ", ".join(f"{k} = {v:.4g}" for k, v in res["drift"].items()) + f" (truth {TRUTH[2:].tolist()})")
    surface = res["surface_displacement"]
    xyz, component = np.array(surface["coordinates"]), np.array(surface["component"])
    truth = -np.where(component == 2, TRUTH[1], TRUTH[0]) * xyz[np.arange(len(xyz)), component]
    error = np.linalg.norm(np.array(surface["value"]) - truth) / np.linalg.norm(truth)
    exact = BeadModel(case(args.h, 0.5, args.h_max), x[:5], comm=comm)
    exact.solve(TRUTH)
    contractility = tractions.surface_forces(exact.problem, "cell").summary()["contractility"]
    exact.destroy()
    found = res["tractions"]["contractility"]
    say(f"surface displacement against the truth: relative ℓ² error {error:.4g}; contractility {found:.5g} against "
        f"{contractility:.5g} ({found / contractility - 1:+.3%})")
    if "basis" in res:
        b = res["basis"]
        t = b["truncation"]
        say(f"basis: {b['modes']} modes {b['modes_per_component']} (bead spacing {b['bead_spacing']:.3g}, "
            f"shortest wavelength {b['shortest_wavelength']:.3g}); truncation check with {t['modes']} modes: m "
            f"changes by {t['relative_change_m']:.3g}, χ² {t['chi2_with_K']:.6g} → {t['chi2']:.6g}, contractility by "
            f"{t['contractility_relative_change']:+.3g} ({t['iterations']} iterations, "
            f"{t['counts'].get('tangent_solves', 0)} tangent solves)")
    if comm.rank == 0:
        (folder / "summary.json").write_text(json.dumps({k: res.get(k) for k in ("alpha", "cost", "dofs", "basis")},
                                                        default=str))
        say(f"results: {folder / 'out'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
