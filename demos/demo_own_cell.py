# # A cell of your own: from a segmented image to a displacement field
#
# A lab's cell is not a spheroid.  This demo takes a segmented confocal
# stack (a binary mask, one TIFF page per z slice), turns it into the cell's
# closed surface, embeds that in a block of fibrous gel, contracts the cell
# along its own principal axes and reads the aligned region off the
# converged state.  Run it with
#
#     stack/run python3 demos/demo_own_cell.py [--out DIR] [--full]
#     stack/run mpirun -n 2 python3 demos/demo_own_cell.py
#
# ## The cell
# `meshes/examples/protrusion_cell.tif` is a cell body with three
# protrusions, voxels of 1.0 × 0.4 × 0.4 µm (z, y, x) recorded in the TIFF
# (ImageJ's `spacing` and resolution tags), so no voxel size is given here.
# `ImportedCell` smooths the mask, extracts its surface by marching cubes,
# keeps the largest closed piece and checks it (closed, oriented, not
# self-intersecting) before gmsh runs.  With `unit = "R"` every length is
# in cell sizes R = (3V/4π)^(1/3): the gel is the box of half-width 4R
# about the centroid, the elements are 0.3R at the cell.

# +
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpi4py import MPI

from fibrousx import measures
from fibrousx.case import Case
from fibrousx.results import is_censored
from fibrousx.run import run
from fibrousx.sampling import locate

parser = argparse.ArgumentParser()
parser.add_argument("--out", default="output/demo_own_cell")
parser.add_argument("--full", action="store_true", help="P2 on h_cell = 0.15R instead of P1 on 0.3R")
args, _ = parser.parse_known_args()
out = Path(args.out)
mask = Path(__file__).resolve().parent.parent / "meshes" / "examples" / "protrusion_cell.tif"

case = Case.from_dict({
    "name": "protrusion_cell",
    "geometry": {"type": "ImportedCell", "surface": str(mask), "unit": "R", "gel": "box", "gel_size": 4.0,
                 "h_cell": 0.15 if args.full else 0.3, "growth": 0.3 if args.full else 0.5, "h_max": 1.5},
    "material": {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0},
    "loading": {"axes": "principal", "volume_contraction": 0.3, "beta": 0.5},
    "solver": {"degree": 2 if args.full else 1},
    "measures": {"lambda_c": 1.04},
})
cell = case.geometry
axes, semi = cell.principal_axes
print(f"the mask's cell: semi-axes {', '.join(f'{s:.3g}' for s in semi)} (in R), "
      f"long axis {np.round(axes[0], 3)}")
# -

# ## The contraction
# `axes = "principal"` contracts the cell about its centroid along its
# principal axes (the inertia tensor of the enclosed volume, by surface
# integrals over the cell's facets): 30 % of its volume, β = 0.5 splitting
# it between the long axis (ε_b) and the two across it (ε_a), Sec. 3.2.
# The fibrous gel has the paper's λc = 1.04, χ = 50, m = 30.
#
# ## Solving
# `run` meshes (gmsh, cached by the surface file's sha256 and the sizes),
# reports the mesh quality, steps the load with Newton (SNES), writes
# `results.json`, the log and the ParaView files.  `on_converged` sees the
# converged problem: we sample |u| on the slice through the centroid
# spanned by the two longest axes (NaN inside the cell).

# +
n = 121
s = np.linspace(-cell.L, cell.L, n) * (1 - 1e-9)
grid = np.asarray(cell.cell_centre) + s[:, None, None] * axes[0] + s[None, :, None] * axes[1]
grid = grid.reshape(-1, 3)
field = {}


def slice_magnitude(problem, results):
    """|u| / R on the slice (every rank holds the same values)."""
    outside = locate(problem.mesh.mesh, grid)[3]
    keep = np.setdiff1d(np.arange(len(grid)), outside)
    u = np.full(len(grid), np.nan)
    u[keep] = np.linalg.norm(measures.point_values(problem.u, grid[keep]), axis=1)
    field["u"] = u.reshape(n, n)


res = run(case, out / case.name, on_converged=slice_magnitude)
assert res["status"] == "converged", res.get("error")
quality = res["mesh"]["quality"]
print(f"{res['dofs']} dofs, {res['mesh']['cells']} tetrahedra, {res['newton_iterations']} Newton iterations")
edges = quality["surface"]["edge_length"]
print(f"mesh quality: radius ratio 3r/R min {quality['radius_ratio']['min']:.2f} "
      f"({quality['below']['radius_ratio']['0.3']} elements below 0.3), smallest dihedral angle "
      f"{quality['min_angle_deg']['min']:.1f}°; {quality['surface']['facets']} facets on the cell, edges "
      f"{edges['min']:.3g}–{edges['max']:.3g} R (mean {edges['mean']:.3g})")
# -

# ## What the run reports
# `results["load"]` is the cell's shape as the solver saw it (volume,
# centroid, principal axes from the meshed facets) and the strain tensor
# applied; the measures are the displacement profiles from the cell surface
# along each principal axis, their sensing distances X_c and the aligned
# region's reach X_t (where the largest stretch exceeds λc, by root-finding
# along rays; censored, "> x", where it reaches the gel's boundary).

# +
load, m = res["load"], res["measures"]
shape = load["cell_shape"]
angle = np.degrees(np.arccos(min(1.0, abs(np.dot(shape["principal_axes"][0], axes[0])))))
print(f"meshed cell: volume {shape['volume'] / (4 * np.pi / 3):.3f} of the surface's, centroid "
      f"{np.round(shape['centroid'], 3)}, long axis {np.round(shape['principal_axes'][0], 3)} "
      f"({angle:.1f}° from the surface's)")
# the P1 mesh at 0.3R flattens the thin protrusions a little: quick mode measured 0.909 of the volume, 2.7°
assert angle < 10


def show(x):
    return f"> {x['value']:.3g} (beyond the domain)" if is_censored(x) else f"{x:.3g}"


print(f"X_t/R {show(m['X_t_over_R'])}; X_c/R along the axes: "
      + ", ".join(show(m[f"X_c_over_R_axis_{k}"]) for k in (1, 2, 3)))
X, u = (np.asarray(m["profile_axis_1"][key]) for key in ("X_over_R", "u"))
half = abs(X - (X[0] + X[-1]) / 2).argmin()
print(f"inward displacement along the long axis: {-u[0]:.3g} R at the cell's tip (X = {X[0]:.3g} R), "
      f"{-u[half]:.3g} R halfway to the gel's face (X = {X[half]:.3g} R)")
assert -u[0] > 0  # the long axis shortens (ε_b > 0)
print("ParaView files:", ", ".join(sorted(p.name for p in (out / case.name).iterdir()
                                          if p.suffix in (".bp", ".xdmf", ".pvd", ".vtu", ".vtx"))))
# -

# ## The picture (rank 0 draws what every rank holds)

# +
if MPI.COMM_WORLD.rank == 0:
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    image = ax.pcolormesh(s, s, field["u"].T, shading="auto", cmap="viridis")
    fig.colorbar(image, label="|u| / R")
    ax.set_aspect("equal")
    ax.set_xlabel("along the long axis, x₁ / R")
    ax.set_ylabel("along the second axis, x₂ / R")
    ax.set_title("displacement on the slice through the centroid")
    fig.tight_layout()
    fig.savefig(out / "slice.png", dpi=120)
    print(f"wrote {out / 'slice.png'}")
# -
