"""The field control (``fibrousx invert --control field``) against noise and
bead count: the relative L²(Γ) error of the recovered cell-surface
displacement and of the contractility, the chosen regularisation weight α
and χ²/N, and the PDE work, one row per (bead count, noise).

    stack/run python3 benchmarks/bench_inverse_table.py                          # 500, 2000, 5000 beads; 0, 1, 5 %
    stack/run python3 benchmarks/bench_inverse_table.py --beads 500 --noise 0.01  # one row

A prolate spheroid (α = 0.4) in the axisymmetric model, fibrous gel (χ =
10, λc = 1.04, m = 5), ε_a = 0.1, ε_b = 0.3 (volume contraction 0.51) and a
stage drift t = (0.02, −0.01, 0.03) R; beads at random 3D positions in the
shell 1.6 R < ρ < 4 R (the first n of one draw, so the bead sets are
nested).  The data come from the forward solver on a finer and different
mesh (h_cell ``--fine-h``, growth 0.3) than the inversion's (h_cell ``--h``,
growth 0.5), plus Gaussian noise of the given fraction of the largest bead
displacement.  With noise the bead file gives σ and α comes from the
discrepancy principle; without, from the L-curve (no σ to give).  The case's
loading (volume contraction 0.3, β = 0.8) is the (wrong) start.

The surface error is against the true affine interface data on the
inversion's mesh, ‖m − m_true‖_Γ / ‖m_true‖_Γ (L²(Γ), dΓ = 2πr ds); the
contractility's against the fine forward solve's, and the row "floor" gives
the inversion's mesh's own contractility at the true interface data (its
discretisation error, which no fit on that mesh can beat).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import dolfinx.fem
import numpy as np
import ufl
from scipy.spatial import cKDTree

from fibrousx.case import Case
from fibrousx.inverse.field import Controls, FieldModel
from fibrousx.inverse.field_inversion import invert_field
from fibrousx.inverse.model import BeadModel
from fibrousx.loading import Contraction
from fibrousx.tractions import contractility, nodal_forces

MATERIAL = {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 10.0, "lambda_c": 1.04, "m": 5.0}
#: ε_a, ε_b, drift t (units of R)
TRUTH = np.array([0.1, 0.3, 0.02, -0.01, 0.03])


def case(h_cell, growth):
    return Case.from_dict({"geometry": {"type": "AxisymmetricCell", "R": 1.0, "alpha": 0.4, "L": 8.0,
                                        "h_cell": h_cell, "growth": growth, "h_max": 1.5},
                           "material": MATERIAL, "loading": {"volume_contraction": 0.3, "beta": 0.8}},
                          name="spheroid")


def beads_in_shell(n, seed=1):
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return d * rng.uniform(1.6, 4.0, n)[:, None]


class Truth:
    """The inversion's mesh with the true interface data: its L²(Γ) norm,
    and its own contractility there (the discretisation floor)."""

    def __init__(self, coarse):
        self.model = FieldModel(coarse, beads_in_shell(5))
        self.controls = Controls(self.model)
        self.tree = cKDTree(self.controls.coordinates())
        self.exact = np.where(self.model.control, self.model.affine(Contraction(*TRUTH[:2])), 0.0)
        self.model.reach({"m": self.exact})
        self.contractility = contractility(*nodal_forces(self.model.problem))
        self.F = dolfinx.fem.Function(self.model.problem.V)

    def norm(self, a):
        self.F.x.array[:] = a
        mass = self.model._mass_form
        return np.sqrt(dolfinx.fem.assemble_scalar(dolfinx.fem.form(ufl.action(ufl.action(mass, self.F), self.F))))

    def surface_error(self, results):
        """‖m − m_true‖_Γ / ‖m_true‖_Γ of the surface displacement in ``results``."""
        stored = results["surface_displacement"]
        keys = np.column_stack([stored["coordinates"], stored["component"]])
        distance, index = self.tree.query(keys)
        assert distance.max() < 1e-9, "the results' control DOFs are not this mesh's"
        values = np.zeros(self.controls.size)
        values[index] = stored["value"]
        m = np.where(self.model.control, self.controls.scatter(values, self.exact), 0.0)
        return self.norm(m - self.exact) / self.norm(self.exact)


def bead_file(path, x, u, sigma):
    columns = [x, u] + ([np.full((len(x), 1), sigma)] if sigma else [])
    header = "x,y,z,ux,uy,uz" + (",sigma" if sigma else "")
    rows = "\n".join(",".join(f"{v:.12g}" for v in r) for r in np.hstack(columns))
    path.write_text(f"# units: R\n{header}\n{rows}\n")
    return path


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--beads", default="500,2000,5000", help="bead counts, comma-separated")
    p.add_argument("--noise", default="0,0.01,0.05", help="noise levels (fractions of the largest displacement)")
    p.add_argument("--h", type=float, default=0.15, help="h_cell of the inversion's mesh (units of R)")
    p.add_argument("--fine-h", type=float, default=0.06, help="h_cell of the data's mesh")
    p.add_argument("--max-iterations", type=int, default=200, help="L-BFGS iterations per weight")
    args = p.parse_args()
    counts = [int(k) for k in args.beads.split(",")]
    noises = [float(k) for k in args.noise.split(",")]
    x = beads_in_shell(max(counts))
    tic = time.perf_counter()
    fine = BeadModel(case(args.fine_h, 0.3), x)
    u = fine.displacements(TRUTH)
    C_true = contractility(*nodal_forces(fine.problem))
    print(f"data: {fine.problem.dofs()} DOFs (fine mesh, h_cell {args.fine_h}), contractility {C_true:.6g}, "
          f"{time.perf_counter() - tic:.1f} s", flush=True)
    fine.destroy()
    coarse = case(args.h, 0.5)
    truth = Truth(coarse)
    floor = truth.contractility / C_true - 1
    print(f"inversion: {truth.model.problem.dofs()} DOFs, {truth.controls.size} control DOFs (h_cell {args.h}); "
          f"its contractility at the true interface data {truth.contractility:.6g} ({floor:+.2%}: the floor)",
          flush=True)
    header = ("beads", "noise", "‖m−m*‖/‖m*‖", "C/C*−1", "α", "criterion", "χ²/N", "noise's χ²/N", "weights",
              "iterations", "assemblies", "lin. solves", "fwd solves", "s")
    print("| " + " | ".join(header) + " |\n|" + " --- |" * len(header), flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for noise in noises:
            for n in counts:
                rng = np.random.default_rng(1000 * n + round(1e4 * noise))
                sigma = noise * np.abs(u[:n]).max()
                z = rng.standard_normal(u[:n].shape)
                measured = u[:n] + sigma * z
                path = bead_file(Path(tmp) / f"beads-{n}-{noise}.csv", x[:n], measured, sigma)
                tic = time.perf_counter()
                res = invert_field(coarse, path, Path(tmp) / f"out-{n}-{noise}", max_iterations=args.max_iterations)
                seconds = time.perf_counter() - tic
                assert res["status"] == "converged", res.get("error")
                alpha = res["alpha"]
                weights = alpha["path"]
                row = (n, f"{noise:.0%}", f"{truth.surface_error(res):.2%}",
                       f"{res['tractions']['contractility'] / C_true - 1:+.2%}", f"{alpha['value']:.3g}",
                       alpha["criterion"].split(":")[0], f"{res['chi2'] / measured.size:{'.4f' if noise else '.3g'}}",
                       f"{np.mean(z**2):.4f}" if noise else "—", len(weights),
                       sum(e["iterations"] for e in weights), res["cost"]["jacobian_assemblies"],
                       res["cost"]["linear_solves"],
                       "{jacobian_assemblies:.0f} / {linear_solves:.0f}".format(**res["cost_in_forward_solves"]),
                       f"{seconds:.0f}")
                rows.append(row)
                print("| " + " | ".join(map(str, row)) + " |", flush=True)
    truth.model.destroy()
    print("(χ²/N at the chosen α, in units of σ² with noise, of R² without; noise's χ²/N: that of the noise "
          "draw alone, Σ(e/σ)²/N, which the fit's χ² at small α falls below "
          "by about the control DOFs' count over N; where it exceeds τ = 1 the discrepancy principle cannot be "
          "met and α is the L-curve's.  fwd solves: the PDE work in Jacobian assemblies / linear solves, each "
          "over one forward solve from rest at the chosen fit; s: wall seconds of the whole inversion, all weights)")


if __name__ == "__main__":
    main()
