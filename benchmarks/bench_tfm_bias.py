"""How wrong linear traction force microscopy is in a fibrous gel (issue 12,
"the paper's point made quantitative"): bead data from a fibrous gel,
inverted with a linear-elastic and a neo-Hookean gel.

    stack/run python3 benchmarks/bench_tfm_bias.py                     # 20, 35, 50 % volume contraction
    stack/run python3 benchmarks/bench_tfm_bias.py --contractions 0.5 --beads 300 --h 0.15

Data: a prolate spheroid (α = 0.4, β = 0.8) in the fibrous gel of the
paper (FibrousWang, E_b = 1, ν = 0.3, χ = 50, λc = 1.04, m = 30; the stress
unit is E_b), a stage drift t = (0.02, −0.01, 0.03) R, beads at random 3D
positions in the shell 1.6 R < ρ < 4 R, no noise (the bias is systematic);
the forward solver on a finer, different mesh (h_cell/2.5, growth 0.3)
than the inversions' (no inverse crime).  Each gel model is fitted for ε_a,
ε_b and the drift (parametric, ``fibrousx.inverse.parametric.fit``), and
once more with Poisson's ratio free too ("+ ν").

What "the modulus that best fits the beads" can mean.  Under displacement
control the bead field of a linear or neo-Hookean gel does not depend on its
modulus E (the equations are homogeneous of degree one in E), so the beads
identify the strains (and ν) but not E, and the contractility C, which is
proportional to E, is whatever modulus one reads it at.  A secant modulus
of the fibrous gel at the strain the cell imposes is no way out either: at
m = 30 its uniaxial secant modulus is 0.97 E_b at 3 % strain, 10 E_b at
5 %, 94 E_b at 10 % and 8 260 E_b at 30 %, so it depends on a choice of
strain more than on the gel.  The table gives, against the fibrous gel's
own contractility (its consistent reactions on the fine mesh,
:mod:`fibrousx.tractions`):

- C at E_b: the fibrous gel's small-strain modulus, what rheometry gives
  (below λc the fibres carry no stress: uniaxial secant modulus
  0.9999 E_b at 0.01 % strain), i.e. linear TFM as practised;
- E_match = C_true / C(E = 1): the modulus at which the model's
  contractility is right, the best any single modulus can do at that
  contraction (the strain bias remains at any modulus);
- calibrated: the bias at each contraction with the modulus E_match of the
  smallest contraction, i.e. a linear gel calibrated once on a weakly
  contracting cell: whether one modulus serves at every contraction.

The strains' bias does not depend on E: it is the misfit of the model's
shape of the displacement field, and the bead rms residual shows it.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fibrousx.case import Case
from fibrousx.inverse.beads import Beads
from fibrousx.inverse.model import BeadModel
from fibrousx.inverse.parametric import bounds, fit
from fibrousx.loading import Contraction
from fibrousx.tractions import contractility, nodal_forces

FIBROUS = {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0}
GELS = {"linear": {"type": "LinearElastic", "E_b": 1.0, "nu": 0.3},
        "neo-Hookean": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3}}
DRIFT = np.array([0.02, -0.01, 0.03])
STRAIN_BOUND = bounds(["epsilon_b"])[1][0]


def case(material, h, growth, contraction):
    return Case.from_dict({"geometry": {"type": "AxisymmetricCell", "R": 1.0, "alpha": 0.4, "L": 8.0,
                                        "h_cell": h, "growth": growth, "h_max": 1.5},
                           "material": material,
                           "loading": {"volume_contraction": contraction, "beta": 0.8}}, name="spheroid")


def invert(material, free, h, contraction, x, u):
    """(best-fit values, fit result, cost) of one parametric inversion."""
    model = BeadModel(case(material, h, 0.5, contraction), x, material=free)
    res = fit(model, Beads(x, u, None, np.arange(len(x)) + 2, "R"))
    counts = dict(model.counts)
    model.destroy()
    return dict(zip(res["parameters"], res["x"])), res, counts


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--contractions", type=float, nargs="+", default=[0.2, 0.35, 0.5])
    p.add_argument("--beads", type=int, default=500)
    p.add_argument("--h", type=float, default=0.1, help="h_cell of the inversions' mesh (R)")
    args = p.parse_args()
    rng = np.random.default_rng(1)
    d = rng.standard_normal((args.beads, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    x = d * rng.uniform(1.6, 4.0, args.beads)[:, None]
    rows = []
    for c in args.contractions:
        tic = time.perf_counter()
        truth = Contraction.from_volume(c, 0.8)
        fine = BeadModel(case(FIBROUS, args.h / 2.5, 0.3, c), x)
        u = fine.displacements(np.array([truth.epsilon_a, truth.epsilon_b, *DRIFT]))
        C_true = contractility(*nodal_forces(fine.problem))
        fine.destroy()
        print(f"volume contraction {c:.2f}: ε_a = {truth.epsilon_a:.4f}, ε_b = {truth.epsilon_b:.4f}, "
              f"contractility {C_true:.5g} E_b R² (fine mesh), max |u| {np.abs(u).max():.4f} R "
              f"({time.perf_counter() - tic:.0f} s)", flush=True)
        for name, material, free in (("fibrous (control)", FIBROUS, ()),
                                     *((g, m, f) for g, m in GELS.items() for f in ((), ("nu",)))):
            tic = time.perf_counter()
            est, res, counts = invert(material, free, args.h, c, x, u)
            C = res["contractility"]["value"]  # at the model's E = E_b = 1
            nu = est.get("nu", material["nu"])  # the best fit's, identified or not
            rows.append({"c": c, "gel": name + (" + ν" if free else ""),
                         "d_eps_a": (est["epsilon_a"] - truth.epsilon_a) / truth.epsilon_b,
                         "d_eps_b": (est["epsilon_b"] - truth.epsilon_b) / truth.epsilon_b,
                         "bound": max(abs(est["epsilon_a"]), abs(est["epsilon_b"])) >= STRAIN_BOUND - 1e-6,
                         "unidentified": [k for k, v in res["estimates"].items() if not v["identified"]],
                         "d_c": Contraction(est["epsilon_a"], est["epsilon_b"]).volume_contraction - c,
                         "nu": nu, "rms": res["rms_residual"], "C": C, "C_true": C_true,
                         "solves": counts["forward_solves"], "seconds": time.perf_counter() - tic})
            print(f"  {rows[-1]['gel']}: {rows[-1]['seconds']:.0f} s, {counts['forward_solves']} forward solves",
                  flush=True)
    calibration = {r["gel"]: r["C_true"] / r["C"] for r in rows if r["c"] == min(args.contractions)}
    print("\n| volume contraction | gel | Δε_a / ε_b | Δε_b / ε_b | Δ(volume contraction) | ν | rms bead residual (R) "
          "| C at E_b (E_b R²) | C_true | bias at E_b | E_match / E_b | bias calibrated |")
    print("|---" * 12 + "|")
    for r in rows:
        nu = f"{r['nu']:.3f}"
        mark = (" †" if r["bound"] else "") + (" ‡" if r["unidentified"] else "")
        print(f"| {r['c']:.2f} | {r['gel']} | {r['d_eps_a']:+.2%} | {r['d_eps_b']:+.2%}{mark} | {r['d_c']:+.4f} | {nu} "
              f"| {r['rms']:.2e} | {r['C']:.4g} | {r['C_true']:.4g} | {r['C'] / r['C_true'] - 1:+.1%} "
              f"| {r['C_true'] / r['C']:.3g} | {r['C'] * calibration[r['gel']] / r['C_true'] - 1:+.1%} |")
    print(f"\n† a contraction strain at the fit's bound {STRAIN_BOUND}: no contraction below it explains the beads. "
          "‡ a parameter the fit reports as not identified (its best-fit value shown). Δε are in units of the "
          "true ε_b; C in E_b R²; E_match and the calibration (at the smallest contraction) as in the docstring.")
    return rows


if __name__ == "__main__":
    main()
