# # How hard does this cell pull? Contraction and forces from bead displacements
#
# A lab tracks fluorescent beads around a cell in collagen before and after
# relaxing it, and wants the cell's contraction and the forces it exerts.
# This demo simulates that experiment with the fibrous law, inverts the
# bead displacements for the contraction with `fibrousx.inverse`, reads the
# cell's contractility with its standard error, and then does what linear
# traction force microscopy does: the same beads inverted with a linear
# gel.  Run it with
#
#     stack/run python3 demos/demo_inverse.py [--out DIR] [--full]
#     stack/run mpirun -n 2 python3 demos/demo_inverse.py
#
# The command-line form of the inversion is
# `fibrousx invert CASE.toml --beads beads.csv --out DIR`.

# +
import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpi4py import MPI

from fibrousx.case import Case
from fibrousx.inverse.command import invert
from fibrousx.inverse.model import BeadModel

parser = argparse.ArgumentParser()
parser.add_argument("--out", default="output/demo_inverse")
parser.add_argument("--full", action="store_true", help="finer meshes and 1 000 beads instead of 300")
args, _ = parser.parse_known_args()
out = Path(args.out)
comm = MPI.COMM_WORLD
# -

# ## The gel and the cell
# A prolate spheroid (aspect ratio α = 0.4, R = 10 µm) in a fibrous gel,
# λc = 1.04, χ = 10, m = 5 (Eq. 6), modelled axisymmetrically in a sphere
# of 8R.  E_b = 1 kPa is the modulus the lab measured by rheometry: under
# displacement control the beads cannot tell it (forces scale with it), so
# it is given, not fitted.

# +
R = 10.0  # µm
FIBROUS = {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 10.0, "lambda_c": 1.04, "m": 5.0}
LINEAR = {"type": "LinearElastic", "E_b": 1.0, "nu": 0.3}


def spheroid(h_cell, growth, material, loading):
    return Case.from_dict({"geometry": {"type": "AxisymmetricCell", "R": R, "alpha": 0.4, "L": 8 * R,
                                        "h_cell": h_cell * R, "growth": growth, "h_max": 1.5 * R},
                           "material": material, "loading": loading}, name="spheroid")
# -

# ## The experiment, simulated
# The truth: the cell contracts by ε_a = 0.1 across and ε_b = 0.3 along its
# long axis (Sec. 3.2), and the microscope stage drifts by t = (0.2, −0.1,
# 0.3) µm between the two images.  The data come from a finer and different
# mesh than the inversion's, so the inversion does not see its own
# discretisation (no "inverse crime").  Beads sit at random in the shell
# 1.6R–4R; their displacements get Gaussian noise of 2 % of the largest.

# +
truth = np.array([0.1, 0.3, 0.2, -0.1, 0.3])  # ε_a, ε_b, t (µm)
n_beads = 1000 if args.full else 300
rng = np.random.default_rng(1)
direction = rng.standard_normal((n_beads, 3))
x = direction / np.linalg.norm(direction, axis=1)[:, None] * rng.uniform(1.6, 4.0, n_beads)[:, None] * R

fine = BeadModel(spheroid(0.04 if args.full else 0.08, 0.3, FIBROUS, {"volume_contraction": 0.3, "beta": 0.8}), x)
u = fine.displacements(truth)
fine.destroy()
noise = 0.02 * np.abs(u).max()
u = u + noise * np.random.default_rng(2).standard_normal(u.shape)

beads_csv = out / "beads.csv"
if comm.rank == 0:
    out.mkdir(parents=True, exist_ok=True)
    rows = "\n".join(",".join(f"{v:.10g}" for v in row) for row in np.hstack([x, u]))
    beads_csv.write_text("# units: um\nx,y,z,ux,uy,uz\n" + rows + "\n")
comm.barrier()
print(f"{n_beads} beads, largest displacement {np.abs(u).max():.3g} µm, noise {noise:.2g} µm")
# -

# ## The inversion
# `invert` fits ε_a, ε_b and the drift t by Gauss–Newton least squares
# (`scipy.optimize.least_squares`), the Jacobian from one tangent-linear
# solve per strain at each converged state.  Its case is the coarser mesh;
# its loading is only the first guess.  It writes `results.json`, `fit.png`
# (measured against fitted bead displacements) and `residuals.png`.

# +
guess = {"volume_contraction": 0.1, "beta": 0.5}
fibrous = invert(spheroid(0.15, 0.5, FIBROUS, guess), beads_csv, out / "fibrous")
assert fibrous["status"] == "converged", fibrous.get("error")
names = fibrous["parameters"]
for k, true in zip(names, truth):
    e = fibrous["estimates"][k]
    print(f"{k:10s} {e['value']:9.4f} ± {e['std_error']:.2g}   (truth {true:.4f})")
    # within 4 standard errors, plus for the strains the mesh's 1 % of ε_b
    assert abs(e["value"] - true) < 4 * e["std_error"] + (0.01 * truth[1] if k.startswith("epsilon") else 0)
# -

# ## How hard it pulls
# The contractility is saenopy's: the sum of the surface forces' components
# towards the force epicentre (the net force is zero), here in kPa·µm² =
# nN because E_b is in kPa and lengths in µm.  Its standard error comes from
# the fit's covariance.

# +
C = fibrous["contractility"]
print(f"contractility {C['value']:.4g} ± {C['std_error']:.2g} nN")
assert C["value"] > 0
# -

# ## Linear traction force microscopy in a fibrous gel
# The same beads, inverted with a linear gel at the same E_b.  The linear
# gel transmits the displacement over a shorter range (Fig. 2a), so to move
# the far beads it needs a larger contraction and the forces it reports
# are those of a softer medium: the paper's point, made quantitative
# (`benchmarks/bench_tfm_bias.py` tabulates it over contraction).

# +
linear = invert(spheroid(0.15, 0.5, LINEAR, guess), beads_csv, out / "linear")
assert linear["status"] == "converged", linear.get("error")
for k in ("epsilon_a", "epsilon_b"):
    print(f"{k}: fibrous gel {fibrous['estimates'][k]['value']:.4f}, linear gel "
          f"{linear['estimates'][k]['value']:.4f}")
bias = linear["contractility"]["value"] / C["value"] - 1
print(f"contractility: linear gel {linear['contractility']['value']:.4g} nN ({100 * bias:+.0f} %), "
      f"rms residual {linear['rms_residual']:.3g} µm against {fibrous['rms_residual']:.3g} µm (noise {noise:.2g})")
assert linear["rms_residual"] > fibrous["rms_residual"]  # the wrong gel fits the beads worse
# -

# ## The picture: fitted against measured, each gel (rank 0 draws)

# +
if comm.rank == 0:
    fig, axes = plt.subplots(1, 2, figsize=(9, 4), sharey=True)
    for ax, (label, res) in zip(axes, (("fibrous gel", fibrous), ("linear gel", linear))):
        measured, fitted = (np.asarray(res["beads"][k]).ravel() for k in ("measured", "fitted"))
        ax.plot(measured, fitted, ".", ms=3)
        top = np.abs(measured).max()
        ax.plot([-top, top], [-top, top], "k-", lw=0.8)
        ax.set_xlabel("measured bead displacement component (µm)")
        ax.set_title(f"{label}: rms residual {res['rms_residual']:.2g} µm")
    axes[0].set_ylabel("fitted (µm)")
    fig.tight_layout()
    fig.savefig(out / "beads.png", dpi=120)
    print(f"wrote {out / 'beads.png'}; the runs' records: "
          + ", ".join(str(p) for p in sorted(out.glob("*/results.json"))))
    assert json.loads((out / "fibrous" / "results.json").read_text())["status"] == "converged"
# -
