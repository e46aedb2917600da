"""Fig. 3: how cell shape α and contraction polarisation β set the reach
X_t of the aligned-fibre region.

Prolate spheroids of size R (α = 1 − a/b) contract by 55 % of their volume
(β = 0 isotropic, β = 1 along the long axis only) in a fibrous matrix
(λc = 1.04, χ = 50, m = 30) of size L = 20R with rollers on all boundaries.
(a–d) the aligned region λ_max ≥ λc for α ∈ {0, 2/3} × β ∈ {0, 1} (points
of the phase diagram, solved first here to keep their fields; the sweep
then skips them); (e) X_t/R over α × β; (f) X_t/R against the volume
contraction.  The cases are the shipped study files ``fig3e.toml`` and
``fig3f.toml`` (``fibrousx sweep`` runs them or a variant of them).
X_t is the largest distance from the cell centre reached by the aligned
region touching the cell (NOTES 10), found by root-finding along rays
(:mod:`fibrousx.level_sets`); where the region reaches the outer boundary it
is a lower bound (censored), kept as such: the phase diagram marks it "> x".
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from fibrousx import compat, gridconvergence, measures, plotting
from fibrousx.gridconvergence import LEVEL_SET_FORMAL, STRETCH_LEVEL_SET_BAND, GridConvergence
from fibrousx.results import Censored, Failed, StudyResult, Value, value
from fibrousx.studies import (
    Solved,
    error_bar,
    failures,
    family_members,
    mesh_families,
    near,
    solve,
    study_file,
    sweep_cases,
)
from fibrousx.studies.fig2 import raw

#: (α, β) of the panels a–d
CORNERS = ((0.0, 0.0), (0.0, 1.0), (2 / 3, 0.0), (2 / 3, 1.0))


@dataclasses.dataclass
class AlignedField:
    """Vertex coordinates (N, 2), triangles (M, 3) and λ_max per cell (M,)."""

    points: np.ndarray
    triangles: np.ndarray
    largest_stretch: np.ndarray


def aligned_field(problem) -> AlignedField | None:
    """The largest principal stretch per cell, for the contours: every
    rank's cells, gathered on rank 0 (None on the others)."""
    C, _ = measures.cell_states(problem)
    lam, _ = measures.principal_state(C)
    mesh = problem.mesh.mesh
    gathered = plotting.gather_triangulation(mesh.comm, mesh.geometry.x[:, :2],
                                             compat.geometry_dofmap(mesh)[: len(lam), :3], lam[:, 0])
    return None if gathered is None else AlignedField(*gathered)


@dataclasses.dataclass
class Panel:
    """One aligned-region panel: the case's parameters, X_t/R and its field."""

    title: str
    lambda_c: float
    X_t: Value
    field: AlignedField | None
    X_t_error: GridConvergence | Failed | None = None  # on the case's mesh family, where estimated


@dataclasses.dataclass
class Reach:
    """X_t/R against the volume contraction for one group of cases, and the
    curve's error bar: the gain's (the claim's number) from the mesh
    families of the curve's two ends (:func:`reaches`)."""

    contraction: np.ndarray
    X_t: np.ndarray            # NaN where a case failed
    X_t_error: np.ndarray | None  # per point: at the two ends where their families were solved, NaN elsewhere
    gain: Value                # X_t at the largest contraction less X_t at the smallest
    gain_error: GridConvergence | Failed | None = None  # the gain on each mesh of the ends' families


def panel(s: Solved, title: str) -> Panel:
    lambda_c = s.case["material"]["lambda_c"]
    if not s.converged:
        return Panel(title, lambda_c, s.failure, None)
    return Panel(title, lambda_c, value(s.measures["X_t_over_R"]), s.extracted)


def lower(x: Value) -> float:
    """A value or its bound (NaN for a failed or missing one)."""
    if isinstance(x, Censored):
        return x.value
    return x if isinstance(x, float) else np.nan


def _ends(solved: list[Solved]) -> tuple[Solved, Solved]:
    """The cases of the smallest and the largest contraction."""
    ordered = sorted(solved, key=lambda s: s.case["loading"]["volume_contraction"])
    return ordered[0], ordered[-1]


def gain(first: Value, last: Value) -> Value:
    """X_t at the largest contraction less X_t at the smallest: a bound where
    the last is one, None where the first is (a bound of the first bounds no
    difference) or either is missing."""
    if not isinstance(first, float) or not isinstance(last, float | Censored):
        return None
    return Censored(">", last.value - first) if isinstance(last, Censored) else last - first


def reach(solved: list[Solved]) -> Reach:
    """The X_t/R curve of ``solved`` cases, ordered by contraction (a bound
    where the region reaches the boundary; the gain is then a bound too)."""
    pts = sorted((s.case["loading"]["volume_contraction"],
                  value(s.measures["X_t_over_R"]) if s.converged else None) for s in solved)
    c = np.array([p[0] for p in pts])
    x = np.array([lower(p[1]) for p in pts])
    return Reach(c, x, None, gain(pts[0][1], pts[-1][1]))


def reaches(groups: dict[str, list[Solved]], out) -> dict[str, Reach]:
    """The curves of ``groups`` (label → cases) with their error bars: on
    the mesh families of each curve's two ends (in the reproduction's store,
    :func:`fibrousx.studies.family_store`), X_t's at the ends and the
    gain's, the gain taken on each mesh of the two families alike (the same
    size-field factor) and estimated as any other number (band
    [0.5, 2] as X_t's).  Chosen over an error bar at every point: the
    claims judge the gain, and two families per curve cost a third of one
    per point."""
    ends = {label: _ends(group) for label, group in groups.items()}
    finest = {s.name: s for pair in ends.values() for s in pair if s.converged}
    members = family_members(finest, out)
    factors = gridconvergence.family(gridconvergence.FACTORS)
    curves = {}
    for label, group in groups.items():
        curve = reach(group)
        first, last = (members.get(s.name) for s in ends[label])
        if first is None or last is None:
            curves[label] = curve
            continue
        if isinstance(first, Failed):
            curves[label] = dataclasses.replace(curve, gain_error=first)
            continue
        if isinstance(last, Failed):
            curves[label] = dataclasses.replace(curve, gain_error=last)
            continue
        pairs = [(X_t(a)["X_t"], X_t(b)["X_t"]) for a, b in zip(first, last)]  # fine to coarse
        X_t_ends = gridconvergence.records([{"first": a, "last": b} for a, b in pairs], factors,
                                           STRETCH_LEVEL_SET_BAND, LEVEL_SET_FORMAL)
        error = np.full(len(curve.contraction), np.nan)
        error[[0, -1]] = [X_t_ends[k].error for k in ("first", "last")]
        gains = [gain(value(a), value(b)) for a, b in pairs]
        gain_error = None if any(g is None for g in gains) else gridconvergence.records(
            [{"gain": raw(g)} for g in gains], factors, STRETCH_LEVEL_SET_BAND, LEVEL_SET_FORMAL)["gain"]
        curves[label] = dataclasses.replace(curve, X_t_error=error, gain_error=gain_error)
    return curves


def contour_panels(study, out, select, title) -> dict[str, Panel]:
    """Solve the cases of ``study`` that ``select`` accepts in ``out`` (so
    that a sweep there skips them) keeping their aligned fields."""
    return {name: panel(s, title(s)) for name, s in solve(study, out, extract=aligned_field, select=select).items()}


@dataclasses.dataclass
class Result(StudyResult):
    study = "fig3"
    quick: bool
    corners: dict[str, Panel]
    alpha: np.ndarray
    beta: np.ndarray
    X_t: np.ndarray                 # (α, β); NaN where a case failed, the bound where censored
    X_t_bounded: np.ndarray         # (α, β); True where X_t is a lower bound (the region reaches the boundary)
    X_t_min: Value
    X_t_max: Value
    X_t_min_error: GridConvergence | Failed | None   # on the mesh family of the case of X_t_min
    X_t_max_error: GridConvergence | Failed | None
    contraction: dict[str, Reach]   # Fig. 3f, by the corner's title
    failed: dict[str, str]


def _title(alpha, beta):
    return f"α = {alpha:.2g}, β = {beta:g}"


def X_t(s: Solved) -> dict:
    return {"X_t": s.measures["X_t_over_R"]}


def X_t_error_bars(done: dict[str, Solved], names, out) -> dict[str, GridConvergence | Failed]:
    """name → X_t's error bar on the mesh family of each converged case
    ``name`` of ``done`` among ``names`` (the families' coarser members in
    the reproduction's store, :func:`fibrousx.studies.family_store`)."""
    finest = {name: done[name] for name in dict.fromkeys(names) if done[name].converged}
    families = mesh_families(finest, out, X_t, STRETCH_LEVEL_SET_BAND)
    return {name: error_bar(bars, "X_t") for name, bars in families.items()}


def with_error_bars(panels: dict[str, Panel], bars: dict) -> dict[str, Panel]:
    """The panels (by case) with X_t's error bar where their case converged."""
    return {name: dataclasses.replace(p, X_t_error=bars[name]) if name in bars else p for name, p in panels.items()}


def compute(out, quick=False) -> Result:
    out = Path(out)
    phase = study_file("fig3e", quick)

    def corner(ov):
        return any(near(ov["geometry.alpha"], a) and near(ov["loading.beta"], b) for a, b in CORNERS)

    corners = contour_panels(phase, out / "fig3e", corner,
                             lambda s: _title(s.case["geometry"]["alpha"], s.case["loading"]["beta"]))
    done = sweep_cases(phase, out / "fig3e")
    alpha, beta = (np.array(phase["grid"][k]) for k in ("geometry.alpha", "loading.beta"))
    table = np.full((len(alpha), len(beta)), np.nan)
    bounded = np.zeros(table.shape, dtype=bool)
    at: dict[tuple, str] = {}  # (i, j) → the case
    for s in done.values():
        if s.converged:
            i = int(np.argmin(np.abs(alpha - s.overrides["geometry.alpha"])))
            j = int(np.argmin(np.abs(beta - s.overrides["loading.beta"])))
            x = value(s.measures["X_t_over_R"])
            table[i, j], bounded[i, j], at[i, j] = lower(x), isinstance(x, Censored), s.name
    curves_study = study_file("fig3f", quick)
    curves = sweep_cases(curves_study, out / "fig3f")
    groups = {_title(a, b): [s for s in curves.values() if near(s.overrides["geometry.alpha"], a)
                             and near(s.overrides["loading.beta"], b)] for a, b in CORNERS}
    contraction = reaches({label: group for label, group in groups.items() if group}, out)
    finite = np.isfinite(table)
    failed = {**failures(done), **{f"fig3f/{k}": v for k, v in failures(curves).items()}}
    X_t_min: Value = None
    X_t_max: Value = None
    X_t_min_error = X_t_max_error = None
    ends: list[str] = []  # the cases of X_t_min and X_t_max
    if finite.any():
        lo = np.unravel_index(np.argmin(np.where(finite, table, np.inf)), table.shape)
        hi = np.unravel_index(np.argmax(np.where(finite, table, -np.inf)), table.shape)
        X_t_min = Censored(">", float(table[lo])) if bounded[lo] else float(table[lo])
        X_t_max = Censored(">", float(table[hi])) if bounded[hi] else float(table[hi])
        ends = [at[lo], at[hi]]
    bars = X_t_error_bars(done, [*corners, *ends], out)
    corners = with_error_bars(corners, bars)
    if ends:
        X_t_min_error, X_t_max_error = bars[ends[0]], bars[ends[1]]
    return Result(quick=quick, corners=corners, alpha=alpha, beta=beta, X_t=table, X_t_bounded=bounded,
                  X_t_min=X_t_min, X_t_max=X_t_max, X_t_min_error=X_t_min_error, X_t_max_error=X_t_max_error,
                  contraction=contraction, failed=failed)


def plot_panels(path, panels: dict[str, Panel], extent=20.0):
    """The aligned region λ_max ≥ λc of each panel coloured by λ_max from
    1.04 to 1.1 as in the paper (white elsewhere)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri

    fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels), 3.6), dpi=120, squeeze=False)
    pc = None
    for ax, p in zip(axes[0], panels.values()):
        ax.set(xlim=(0, extent), ylim=(0, extent), aspect="equal", xlabel="r / R")
        if p.field is None:
            ax.set_title(f"{p.title}\nFAILED" if isinstance(p.X_t, Failed) else p.title, fontsize=9)
            continue
        f = p.field
        t = mtri.Triangulation(f.points[:, 0], f.points[:, 1], f.triangles)
        values = np.where(f.largest_stretch >= p.lambda_c, np.clip(f.largest_stretch, 1.04, 1.1), np.nan)
        pc = ax.tripcolor(t, facecolors=values, cmap="jet", vmin=1.04, vmax=1.1)
        shown = f"> {p.X_t.value:.1f}" if isinstance(p.X_t, Censored) else f"= {p.X_t:.1f}"
        ax.set_title(f"{p.title}\nX_t {shown}R", fontsize=9)
    axes[0][0].set_ylabel("z / R")
    if pc is not None:
        fig.colorbar(pc, ax=axes[0].tolist(), shrink=0.8, label="largest principal stretch (aligned region)")
    fig.savefig(path)
    plt.close(fig)


def plot_reach(path, curves: dict[str, Reach], title):
    """X_t/R against the volume contraction, one line per group (error bars where estimated)."""
    series = [(label, r.contraction, r.X_t, "o-") for label, r in curves.items()]
    plotting.stress_strain(path, series, title=title, xlabel="volume contraction", ylabel="X_t / R",
                           errors=[r.X_t_error for r in curves.values()])


def _plot_phase(path, alpha, beta, table, bounded):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4), dpi=120)
    pc = ax.pcolormesh(beta, alpha, table, shading="nearest", cmap="jet", vmin=4, vmax=20)
    for i, a in enumerate(alpha):
        for j, b in enumerate(beta):
            text = f"{'>' if bounded[i, j] else ''}{table[i, j]:.1f}" if np.isfinite(table[i, j]) else "failed"
            ax.text(b, a, text, ha="center", va="center", fontsize=7, color="w" if np.isfinite(table[i, j]) else "k")
    ax.set(xlabel="polarisation β", ylabel="shape α", title="Fig. 3e: X_t / R (55 % volume contraction)")
    fig.colorbar(pc, label="X_t / R")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot(result: Result, out) -> None:
    out = Path(out)
    plot_panels(out / "fig3ad_aligned_regions.png", result.corners)
    _plot_phase(out / "fig3e_phase_diagram.png", result.alpha, result.beta, result.X_t, result.X_t_bounded)
    plot_reach(out / "fig3f_contraction.png", result.contraction, "Fig. 3f")
