"""Fig. 6: two cells 10 cell sizes apart, in a matrix and on a substrate.

(a–c) two spherical cells on a common axis, centre distance d = 10R, each
contracting by 55 % of its volume (isotropically) in a neo-Hookean and a
fibrous matrix (λc = 1.04, χ = 50, m = 30; E_b = 1, ν = 0.3), solved
axisymmetrically about the line through both centres with the mid-plane
as a symmetry plane: contours of the largest principal strain λ_max − 1
and the fibre direction (largest principal stretch) where fibres align.
(d–e) two circular cells 10R apart on a gel of thickness 2R (3D quarter
model), pulling their patches inwards by 20 %.  Measures: λ_max − 1 midway
between the cells, and along the line between them the fraction where
fibres align (λ_max ≥ λc) and the mean |cos| of the fibre direction with
that line ("collagen lines", Fig. 6c, e).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fibrousx import compat, measures
from fibrousx.case import Case
from fibrousx.results import failure, is_failure, write_json
from fibrousx.run import run as run_case

BULK = {"E_b": 1.0, "nu": 0.3}
MATERIALS = {"neo-Hookean": {"type": "NeoHookean", **BULK},
             "fibrous": {"type": "FibrousWang", **BULK, "chi": 50.0, "lambda_c": 1.04, "m": 30.0}}
LAMBDA_C = 1.04
D = 10.0
MESH = {"quick": (0.1, 0.25), "full": (0.05, 0.1)}


def matrix_case(name, material, quick):
    h, growth = MESH["quick" if quick else "full"]
    return Case.from_dict({"name": f"matrix_{name}", "material": MATERIALS[material],
                           "geometry": {"type": "CellPairAxisymmetric", "a": 1.0, "b": 1.0, "d": D, "L": 20.0,
                                        "h_cell": h, "growth": growth},
                           "loading": {"volume_contraction": 0.55, "beta": 0.0},
                           "measures": {"lambda_c": LAMBDA_C}})


def substrate_case(name, material, quick):
    h, growth = (0.2, 0.3) if quick else (0.1, 0.15)
    return Case.from_dict({"name": f"substrate_{name}", "material": MATERIALS[material],
                           "geometry": {"type": "SubstratePair", "R": 1.0, "d": D, "H": 2.0, "Lx": 12.0, "Ly": 6.0,
                                        "h_cell": h, "growth": growth, "h_max": 2.0},
                           "loading": {"epsilon_a": 0.2, "epsilon_b": 0.0}, "solver": {"degree": 1},
                           "measures": {"lambda_c": LAMBDA_C}})


def line_between(problem, start, stop, samples=100):
    """λ_max − 1 midway, aligned fraction and mean |cos(fibre, line)| on a segment."""
    start, stop = np.asarray(start, float), np.asarray(stop, float)
    pts = start + np.outer(np.linspace(0, 1, samples), stop - start)
    lam, N = measures.principal_at(problem, pts)
    axis = (stop - start) / np.linalg.norm(stop - start)
    cos = np.abs(N[:, : len(axis)] @ axis)
    aligned = lam[:, 0] >= LAMBDA_C
    return {"strain_midway": float(lam[-1, 0] - 1), "aligned_fraction": float(aligned.mean()),
            "mean_abs_cos_fibre_line": float(cos[aligned].mean()) if aligned.any() else float("nan")}


def _strain_field(problem):
    C, mid = measures.cell_states(problem)
    lam, N = measures.principal_state(C)
    mesh = problem.mesh.mesh
    return mesh.geometry.x[:, :2], compat.geometry_dofmap(mesh)[: len(lam), :3], lam[:, 0] - 1, mid, N[:, :2]


def surface_field(problem, nx=97, ny=49):
    """λ_max − 1 and the fibre direction on the top surface (a grid of points
    just below z = 0), for Fig. 6d–e."""
    g = problem.geometry
    x, y = np.meshgrid(np.linspace(0, g.Lx, nx), np.linspace(0, g.Ly, ny))
    pts = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, -1e-6 * g.H)])
    lam, N = measures.principal_at(problem, pts)
    return x, y, (lam[:, 0] - 1).reshape(x.shape), N[:, :2].reshape(*x.shape, 2)


def _plot_surfaces(path, fields):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(fields), 1, figsize=(7, 2.6 * len(fields)), dpi=120, squeeze=False)
    for ax, (title, (x, y, strain, N)) in zip(axes[:, 0], fields.items()):
        cs = ax.contourf(x, y, np.clip(strain, 0.04, 0.1), levels=np.linspace(0.04, 0.1, 13), cmap="jet")
        aligned = strain >= LAMBDA_C - 1
        ax.contourf(x, y, aligned.astype(float), levels=[-0.5, 0.5], colors=["0.85"])
        step = (slice(None, None, 4), slice(None, None, 4))
        mask = aligned[step]
        ax.quiver(x[step][mask], y[step][mask], N[step][..., 0][mask], N[step][..., 1][mask], color="r",
                  headwidth=0, headlength=0, headaxislength=0, pivot="middle", scale=25)
        ax.set(aspect="equal", title=title, ylabel="y / R")
    axes[-1, 0].set_xlabel("x / R (mid-plane between the cells at 0)")
    fig.colorbar(cs, ax=axes[:, 0].tolist(), shrink=0.8, label="largest principal strain")
    fig.savefig(path)
    plt.close(fig)


def _plot(path, fields):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri

    fig, axes = plt.subplots(1, len(fields), figsize=(3.6 * len(fields), 4.2), dpi=120, squeeze=False)
    for ax, (title, (x, tris, strain, mid, N)) in zip(axes[0], fields.items()):
        t = mtri.Triangulation(x[:, 0], x[:, 1], tris)
        pc = ax.tripcolor(t, facecolors=np.clip(strain, 0.04, 0.1), cmap="jet", vmin=0.04, vmax=0.1)
        aligned = np.flatnonzero(strain >= LAMBDA_C - 1)
        pick = aligned[:: max(1, len(aligned) // 300)]
        ax.quiver(mid[pick, 0], mid[pick, 1], N[pick, 0], N[pick, 1], color="r", scale=30, headwidth=0,
                  headlength=0, headaxislength=0, pivot="middle")
        ax.set(xlim=(0, 10), ylim=(0, 10), aspect="equal", xlabel="r / R", title=title)
    axes[0][0].set_ylabel("z / R (mid-plane at 0)")
    fig.colorbar(pc, ax=axes[0].tolist(), shrink=0.8, label="largest principal strain")
    fig.savefig(path)
    plt.close(fig)


def run(out, quick=False) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary, fields, surfaces = {}, {}, {}
    for name in MATERIALS:
        got = {}
        case = matrix_case(name, name, quick)
        res = run_case(case, out / case.name, on_converged=lambda p, r: got.update(
            line=line_between(p, (0.0, D / 2 - 1.0), (0.0, 0.0)), field=_strain_field(p)))
        if res["status"] == "converged":
            summary[f"matrix, {name}"] = {**got["line"], "X_t_over_R": res["measures"].get("X_t_over_R")}
            fields[name] = got["field"]
        else:
            summary[f"matrix, {name}"] = failure(case.name, res["error"])
        case = substrate_case(name, name, quick)
        res = run_case(case, out / case.name, on_converged=lambda p, r: got.update(
            line=line_between(p, (D / 2 - 1.0, 0.0, 0.0), (0.0, 0.0, 0.0)), surface=surface_field(p)))
        if res["status"] == "converged":
            surfaces[f"{name} substrate (grey: not aligned)"] = got["surface"]
            summary[f"substrate, {name}"] = {**got["line"],
                                             "X_c_over_R_between": res["measures"]["X_c_over_R_between"]}
        else:
            summary[f"substrate, {name}"] = failure(case.name, res["error"])
    if fields:
        _plot(out / "fig6ac_matrix_pairs.png", fields)
    if surfaces:
        _plot_surfaces(out / "fig6de_substrate_pairs.png", surfaces)
    failed = {v["failed"]: v["error"] for v in summary.values() if is_failure(v)}
    write_json(out / "results.json", {"study": "fig6", "quick": quick, "d_over_R": D, "cases": summary,
                                      "failed": failed})
    return {"cases": summary, "failed": failed}
