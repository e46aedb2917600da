"""Fig. 3: how cell shape α and contraction polarisation β set the reach
X_t of the aligned-fibre region.

Prolate spheroids of size R (α = 1 − a/b) contract by 55 % of their volume
(β = 0 isotropic, β = 1 along the long axis only) in a fibrous matrix
(λc = 1.04, χ = 50, m = 30) of size L = 20R with rollers on all boundaries.
(a–d) the aligned region λ_max ≥ λc for α ∈ {0, 2/3} × β ∈ {0, 1};
(e) X_t/R over α × β; (f) X_t/R against the volume contraction.  The sweeps are the shipped
study files ``fig3e.toml`` and ``fig3f.toml`` (``fibrousx sweep`` runs them
or a variant of them).
X_t is the largest distance from the cell centre reached by the aligned
region touching the cell (NOTES 10), from cell midpoints.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from fibrousx import compat, measures, sweep
from fibrousx.case import Case
from fibrousx.results import failure, is_failure, write_json
from fibrousx.run import run as run_case
from fibrousx.studies import failures

HERE = Path(__file__).parent
L = 20.0
CORNERS = [(0.0, 0.0), (0.0, 1.0), (2 / 3, 0.0), (2 / 3, 1.0)]


def study(name, quick):
    """A shipped study file of this folder (its [quick] variant if asked)."""
    return sweep.load(HERE / f"{name}.toml", quick=quick)


def corner_case(quick, alpha, beta):
    d = copy.deepcopy(study("fig3e", quick)["base"])
    d["geometry"]["alpha"], d["loading"]["beta"] = alpha, beta
    d["name"] = f"contour_alpha={alpha:.3g}_beta={beta:g}"
    return d


def aligned_field(problem):
    """Vertex coordinates, triangles and λ_max per cell (for the contours)."""
    C, _ = measures.cell_states(problem)
    lam, _ = measures.principal_state(C)
    mesh = problem.mesh.mesh
    return mesh.geometry.x[:, :2], compat.geometry_dofmap(mesh)[: len(lam), :3], lam[:, 0]


def aligned_contours(out, panels, path, extent=L):
    """Run each (title, case dict) and draw its aligned region λ_max ≥ λc
    (the case's λc) coloured by λ_max from 1.04 to 1.1 as in the paper
    (white elsewhere); returns X_t/R per panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri

    fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels), 3.6), dpi=120, squeeze=False)
    reach, pc = {}, None
    for ax, (title, d) in zip(axes[0], panels):
        got = {}
        case = Case.from_dict(d)
        lambda_c = case.lambda_c
        res = run_case(case, out / d["name"], quiet=True,
                       on_converged=lambda p, r: got.update(field=aligned_field(p)))
        ax.set(xlim=(0, extent), ylim=(0, extent), aspect="equal", xlabel="r / R")
        if res["status"] != "converged":
            reach[title] = failure(d["name"], res["error"])
            ax.set_title(f"{title}\nFAILED", fontsize=9)
            continue
        x, tris, lam = got["field"]
        t = mtri.Triangulation(x[:, 0], x[:, 1], tris)
        values = np.where(lam >= lambda_c, np.clip(lam, 1.04, 1.1), np.nan)
        pc = ax.tripcolor(t, facecolors=values, cmap="jet", vmin=1.04, vmax=1.1)
        reach[title] = res["measures"]["X_t_over_R"]
        ax.set_title(f"{title}\nX_t = {reach[title]:.1f}R", fontsize=9)
    axes[0][0].set_ylabel("z / R")
    if pc is not None:
        fig.colorbar(pc, ax=axes[0].tolist(), shrink=0.8, label="largest principal stretch (aligned region)")
    fig.savefig(path)
    plt.close(fig)
    return reach


def run(out, quick=False) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    reach = aligned_contours(out, [(f"α = {a:.2g}, β = {b:g}", corner_case(quick, a, b)) for a, b in CORNERS],
                             out / "fig3ad_aligned_regions.png")
    phase_study = study("fig3e", quick)
    phase = sweep.run(phase_study, out / "fig3e")
    curves = sweep.run(study("fig3f", quick), out / "fig3f")
    grid = {"alpha": phase_study["grid"]["geometry.alpha"], "beta": phase_study["grid"]["loading.beta"]}
    table = np.full((len(grid["alpha"]), len(grid["beta"])), np.nan)
    for r in phase:
        if r["status"] == "converged":
            i = int(np.argmin(np.abs(np.array(grid["alpha"]) - float(r["geometry.alpha"]))))
            j = int(np.argmin(np.abs(np.array(grid["beta"]) - float(r["loading.beta"]))))
            table[i, j] = float(r["X_t_over_R"])
    _plot_phase(out / "fig3e_phase_diagram.png", grid, table)
    _plot_curves(out / "fig3f_contraction.png", curves)
    failed = {v["failed"]: v["error"] for v in reach.values() if is_failure(v)}
    failed.update({name: f for name, f in (("fig3e", failures(phase)), ("fig3f", failures(curves))) if f})
    measured = table[np.isfinite(table)]
    summary = {"X_t_over_R_corners": reach,  # the phase diagram: null where a case failed (see "failed")
               "phase_diagram": {**grid, "X_t_over_R": np.where(np.isfinite(table), table, None)},
               "range": [float(measured.min()), float(measured.max())] if measured.size else None,
               "failed": failed}
    write_json(out / "results.json", {"study": "fig3", "quick": quick, **summary})
    return summary


def _plot_phase(path, grid, table):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4), dpi=120)
    pc = ax.pcolormesh(grid["beta"], grid["alpha"], table, shading="nearest", cmap="jet", vmin=4, vmax=20)
    for i, a in enumerate(grid["alpha"]):
        for j, b in enumerate(grid["beta"]):
            ax.text(b, a, f"{table[i, j]:.1f}" if np.isfinite(table[i, j]) else "failed", ha="center", va="center",
                    fontsize=7, color="w" if np.isfinite(table[i, j]) else "k")
    ax.set(xlabel="polarisation β", ylabel="shape α", title="Fig. 3e: X_t / R (55 % volume contraction)")
    fig.colorbar(pc, label="X_t / R")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _plot_curves(path, rows, groups=None, title="Fig. 3f"):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if groups is None:  # the four corner cases of Fig. 3
        groups = {f"α = {a:.2g}, β = {b:g}": (lambda r, a=a, b=b: abs(float(r["geometry.alpha"]) - a) < 1e-9
                                             and float(r["loading.beta"]) == b) for a, b in CORNERS}
    fig, ax = plt.subplots(figsize=(5, 3.8), dpi=120)
    for label, member in groups.items():
        pts = sorted((float(r["loading.volume_contraction"]), float(r["X_t_over_R"])) for r in rows
                     if r["status"] == "converged" and member(r))
        if pts:
            ax.plot(*zip(*pts), "o-", label=label)
    ax.set(xlabel="volume contraction", ylabel="X_t / R", title=title)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
