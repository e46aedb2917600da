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

import dataclasses
from pathlib import Path

import numpy as np

from fibrousx import compat, gridconvergence, measures, plotting
from fibrousx.gridconvergence import GridConvergence
from fibrousx.results import Failed, StudyResult, Value, value
from fibrousx.studies import Solved, failures, mesh_families, solve, study_file

#: the critical stretch of the fibrous pairs ([measures] lambda_c of fig6.toml): aligned where λ_max ≥ λc
LAMBDA_C = 1.04


@dataclasses.dataclass
class Line:
    """Along the segment from a cell's edge to the mid-plane: λ_max − 1
    midway, the aligned fraction (λ_max ≥ λc) and the mean |cos| of the
    fibre direction with the line."""

    strain_midway: float
    aligned_fraction: float
    mean_abs_cos_fibre_line: float


@dataclasses.dataclass
class StrainField:
    """The (r, z) section of the matrix pair: vertices, triangles, and per
    cell λ_max − 1, the midpoint and the in-plane fibre direction."""

    points: np.ndarray
    triangles: np.ndarray
    strain: np.ndarray
    midpoints: np.ndarray
    direction: np.ndarray


@dataclasses.dataclass
class SurfaceField:
    """The substrate's top surface on a grid: x, y, λ_max − 1, fibre direction."""

    x: np.ndarray
    y: np.ndarray
    strain: np.ndarray
    direction: np.ndarray


@dataclasses.dataclass
class Pair:
    """One pair of cells (the [[cases]] entry of fig6.toml); the line's
    numbers with their error bars on the case's mesh family (by the field
    of :class:`Line`)."""

    geometry: str
    material: str
    line: Line
    X_t: Value
    X_c_between: Value
    matrix_field: StrainField | None
    surface_field: SurfaceField | None
    line_error: dict[str, GridConvergence] | Failed | None = None


@dataclasses.dataclass
class Result(StudyResult):
    study = "fig6"
    quick: bool
    d_over_R: float
    pairs: dict[str, Pair | Failed]
    failed: dict[str, str]


def line_between(problem, start, stop, samples=100):
    """λ_max − 1 midway, aligned fraction and mean |cos(fibre, line)| on a segment."""
    start, stop = np.asarray(start, float), np.asarray(stop, float)
    pts = start + np.outer(np.linspace(0, 1, samples), stop - start)
    lam, N = measures.principal_at(problem, pts)
    axis = (stop - start) / np.linalg.norm(stop - start)
    cos = np.abs(N[:, : len(axis)] @ axis)
    aligned = lam[:, 0] >= LAMBDA_C
    return Line(float(lam[-1, 0] - 1), float(aligned.mean()),
                float(cos[aligned].mean()) if aligned.any() else float("nan"))


def _strain_field(problem) -> StrainField | None:
    """Every rank's cells, gathered on rank 0 (None on the others)."""
    C, mid = measures.cell_states(problem)
    lam, N = measures.principal_state(C)
    mesh = problem.mesh.mesh
    gathered = plotting.gather_triangulation(mesh.comm, mesh.geometry.x[:, :2],
                                             compat.geometry_dofmap(mesh)[: len(lam), :3], lam[:, 0] - 1, mid,
                                             N[:, :2])
    return None if gathered is None else StrainField(*gathered)


def surface_field(problem, nx=97, ny=49):
    """λ_max − 1 and the fibre direction on the top surface (a grid of points
    just below z = 0), for Fig. 6d–e."""
    g = problem.geometry
    x, y = np.meshgrid(np.linspace(0, g.Lx, nx), np.linspace(0, g.Ly, ny))
    pts = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, -1e-6 * g.H)])
    lam, N = measures.principal_at(problem, pts)
    return SurfaceField(x, y, (lam[:, 0] - 1).reshape(x.shape), N[:, :2].reshape(*x.shape, 2))


def _plot_surfaces(path, fields):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(fields), 1, figsize=(7, 2.6 * len(fields)), dpi=120, squeeze=False)
    for ax, (title, f) in zip(axes[:, 0], fields.items()):
        x, y, strain, N = f.x, f.y, f.strain, f.direction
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
    for ax, (title, f) in zip(axes[0], fields.items()):
        x, tris, strain, mid, N = f.points, f.triangles, f.strain, f.midpoints, f.direction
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


def line_measures(problem) -> dict:
    """The line from a cell's edge to the mid-plane (along the axis of the
    axisymmetric matrix pair, on the substrate pair's surface), for the
    case's results.json: ``{"line_between": {field of Line: value}}``."""
    g = problem.geometry
    edge = g.d / 2 - g.R  # a cell's edge nearest the mid-plane
    start, stop = ((0.0, edge), (0.0, 0.0)) if g.dim == 2 else ((edge, 0.0, 0.0), (0.0, 0.0, 0.0))
    return {"line_between": dataclasses.asdict(line_between(problem, start, stop))}


def field(problem) -> StrainField | SurfaceField | None:
    """The field drawn of a converged pair: the (r, z) section of the matrix pair, the substrate's surface."""
    return _strain_field(problem) if problem.geometry.dim == 2 else surface_field(problem)


def line(s: Solved) -> dict:
    return s.measures["line_between"]


def compute(out, quick=False) -> Result:
    """Every pair with its line's error bars on its mesh family (the
    members solved in this process, the line being no measure of a run's
    own; band [0.5, 3], formal order 1: point values of the stretch, P2 in
    (r, z), P1 in 3D)."""
    study = study_file("fig6", quick)
    solved = solve(study, out, extract=field, measures=line_measures)
    families = mesh_families({n: s for n, s in solved.items() if s.converged}, out, line,
                             gridconvergence.BAND, measures=line_measures)
    pairs: dict[str, Pair | Failed] = {}
    for name, s in solved.items():
        if not s.converged:
            pairs[name] = s.failure
            continue
        matrix = s.case["geometry"]["type"] == "CellPairAxisymmetric"
        pairs[name] = Pair(s.case["geometry"]["type"], s.case["material"]["type"], Line(**line(s)),
                           value(s.measures.get("X_t_over_R")), value(s.measures.get("X_c_over_R_between")),
                           s.extracted if matrix else None, None if matrix else s.extracted, families[name])
    return Result(quick=quick, d_over_R=study["base"]["geometry"]["d"], pairs=pairs, failed=failures(solved))


def plot(result: Result, out) -> None:
    out = Path(out)
    done = {n: p for n, p in result.pairs.items() if isinstance(p, Pair)}
    matrix = {n: p.matrix_field for n, p in done.items() if p.matrix_field is not None}
    surface = {f"{n} (grey: not aligned)": p.surface_field for n, p in done.items() if p.surface_field is not None}
    if matrix:
        _plot(out / "fig6ac_matrix_pairs.png", matrix)
    if surface:
        _plot_surfaces(out / "fig6de_substrate_pairs.png", surface)
