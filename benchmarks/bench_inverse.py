"""What a parametric inversion costs: forward solves, Newton iterations,
Jacobian assemblies and linear solves, each beside one forward solve from
rest at the estimate (the same load stepping), wall time and peak memory.

    stack/run python3 benchmarks/bench_inverse.py                      # axisymmetric spheroid, 1000 beads
    stack/run python3 benchmarks/bench_inverse.py --geometry octant    # 3D octant (CG + GAMG)
    stack/run python3 benchmarks/bench_inverse.py --free-material lambda_c --noise 0.01
    stack/run python3 benchmarks/bench_inverse.py --seeds 200          # coverage of the standard errors, full fits

A prolate spheroid (α = 0.4, volume contraction 0.4, β = 0.8), fibrous gel
(χ = 10, λc = 1.04, m = 5), beads at random 3D positions in the shell
1.6 R < ρ < 4 R; data from the forward solver on a finer mesh (h_cell/2.5,
growth 0.3) than the inversion's (no inverse crime), plus a drift and
Gaussian noise of ``--noise`` times the largest displacement.  With
``--seeds N`` it then fits N noise draws of same-mesh data (full nonlinear
fits, each warm-started from the previous estimate) and prints how often the
truth lies within 1.96 standard errors, for each parameter and for the
contractility (against its noise-free value on the same mesh).
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from fibrousx.case import Case
from fibrousx.inverse.beads import Beads
from fibrousx.inverse.model import BeadModel
from fibrousx.inverse.parametric import fit
from fibrousx.tractions import contractility, nodal_forces

MATERIAL = {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 10.0, "lambda_c": 1.04, "m": 5.0}


def case(kind, h, growth):
    geometry = {"axisymmetric": {"type": "AxisymmetricCell", "L": 8.0, "h_max": 1.5},
                "octant": {"type": "OctantCell", "L": 6.0, "h_max": 1.5}}[kind]
    return Case.from_dict({"geometry": {**geometry, "R": 1.0, "alpha": 0.4, "h_cell": h, "growth": growth},
                           "material": MATERIAL, "loading": {"volume_contraction": 0.3, "beta": 0.8}}, name=kind)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--geometry", choices=("axisymmetric", "octant"), default="axisymmetric")
    p.add_argument("--h", type=float, help="h_cell of the inversion's mesh (default 0.1 axisymmetric, 0.25 octant)")
    p.add_argument("--beads", type=int, default=1000)
    p.add_argument("--noise", type=float, default=0.05)
    p.add_argument("--free-material", default="", help="e.g. lambda_c")
    p.add_argument("--seeds", type=int, default=0)
    args = p.parse_args()
    h = args.h or (0.1 if args.geometry == "axisymmetric" else 0.25)
    material = tuple(k for k in args.free_material.split(",") if k)
    rng = np.random.default_rng(1)
    d = rng.standard_normal((args.beads, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    x = d * rng.uniform(1.6, 4.0, args.beads)[:, None]
    truth = np.array([0.15, 0.35, *[1.04] * len(material), 0.02, -0.01, 0.03])
    tic = time.perf_counter()
    fine = BeadModel(case(args.geometry, h / 2.5, 0.3), x, material)
    exact = fine.displacements(truth)
    print(f"data: {fine.problem.dofs()} DOFs (fine mesh), {time.perf_counter() - tic:.1f} s")
    fine.destroy()
    noisy = exact + args.noise * np.abs(exact).max() * rng.standard_normal(exact.shape)
    tic = time.perf_counter()
    model = BeadModel(case(args.geometry, h, 0.5), x, material)
    setup = time.perf_counter() - tic
    keep = np.ones(len(x), dtype=bool)
    keep[model.sampler.outside] = False
    model.restrict(keep)
    beads = Beads(x[keep], noisy[keep], None, np.arange(keep.sum()), "R")
    tic = time.perf_counter()
    res = fit(model, beads)
    seconds = time.perf_counter() - tic
    est = res.pop("x")
    cost = dict(model.counts)
    model.reset()
    tic = time.perf_counter()
    model.solve(est)
    ref_seconds = time.perf_counter() - tic
    ref = {k: model.counts[k] - cost[k] for k in cost}
    print(f"inversion: {model.problem.dofs()} DOFs, {keep.sum()} beads, parameters {', '.join(model.names)}, "
          f"set-up {setup:.1f} s")
    for k, t in zip(model.names, truth):
        e = res["estimates"][k]
        shown = f"{e['value']:.6g} ± {e['std_error']:.2g}" if e["identified"] else "not identified"
        print(f"  {k:10s} {shown:24s} truth {t:.6g}")
    print(f"  {res['evaluations']} model evaluations, {res['jacobian_evaluations']} Jacobians; fit {seconds:.2f} s, "
          f"forward solve from rest {ref_seconds:.2f} s")
    for k in ("forward_solves", "newton_iterations", "jacobian_assemblies", "linear_solves"):
        print(f"  {k:20s} {cost[k]:5d}   one forward solve from rest: {ref[k]:4d}   ratio {cost[k] / ref[k]:.2f}")
    print(f"  peak memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    if args.seeds:
        d0 = model.displacements(truth)  # the model holds the kept beads only
        C0 = contractility(*nodal_forces(model.problem))
        sigma = args.noise * np.abs(d0).max()
        hits, tic, start = np.zeros(len(truth) + 1), time.perf_counter(), truth
        for seed in range(args.seeds):
            noise = np.random.default_rng(1000 + seed).standard_normal(d0.shape)
            r = fit(model, Beads(x[keep], d0 + sigma * noise, None, np.arange(keep.sum()), "R"), x0=start)
            start = r["x"]
            se = np.array([r["estimates"][k]["std_error"] for k in model.names] + [r["contractility"]["std_error"]])
            hits += np.abs(np.append(r["x"] - truth, r["contractility"]["value"] - C0)) < 1.96 * se
        names = (*model.names, "contractility")
        print(f"coverage of ±1.96 standard errors over {args.seeds} full fits of same-mesh data "
              f"({time.perf_counter() - tic:.1f} s): " + ", ".join(f"{k} {h / args.seeds:.3f}"
                                                                 for k, h in zip(names, hits)))
    model.destroy()


if __name__ == "__main__":
    main()
