"""Fig. 5: how deep a cell on a gel senses, on linear, neo-Hookean and
fibrous substrates of thickness H (the cases: ``fig5.toml``).

A circular cell of radius R on the top of a gel disc (radius L = 10R,
thickness H from 2/3 R to 10/3 R) pulls its contact patch radially inwards,
u_r = −0.2 r (NOTES 13), its vertical displacement held; the bottom is
clamped to glass and so is the disc's edge r = L; the rest of the top is
free (the :class:`~fibrousx.geometry.Substrate` defaults: the readings
closest to the paper, :mod:`fibrousx.studies.ambiguities`).  (a–f) u_r/u0
in the (r, z) section of the thinnest and thickest gels (cases of the
sweep, solved first here to keep their fields); (g) u(X)/u0
on the surface; (h) the sensing distance X_c/R where it has decayed to
10 % (NOTES 11), against H/R.  The fibrous gel has λc = 1.02, χ = 50,
m = 30; E_b = 1, ν = 0.3 for all.  Where u/u0 stays above 0.1 out to the
edge r = L (with ``side = "free"``), X_c is the censored value "> L"
(:func:`fibrousx.measures.sensing_distance`), drawn as an open triangle.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from fibrousx import plotting
from fibrousx.gridconvergence import DISPLACEMENT_LEVEL_SET_BAND, GridConvergence
from fibrousx.results import Censored, Failed, StudyResult, Value, value
from fibrousx.studies import Solved, error_bar, failures, mesh_families, near, solve, study_file, sweep_cases
from fibrousx.studies.fig2 import Field, radial_displacement_field


@dataclasses.dataclass
class Gel:
    """One substrate: material (the [[cases]] entry), thickness, X_c/R, and
    the surface profile."""

    material: str
    H_over_R: float
    X_c: Value
    X_over_R: np.ndarray | None
    u_over_u0: np.ndarray | None
    field: Field | None


def largest(values: list[Value]) -> Value:
    """The largest of ``values``: a bound if the largest known value is one,
    a failed case if any failed."""
    failed = [v for v in values if isinstance(v, Failed)]
    if failed:
        return failed[0]
    known = [v for v in values if isinstance(v, float | Censored)]
    if not known:
        return None
    return max(known, key=lambda v: v.value if isinstance(v, Censored) else v)


@dataclasses.dataclass
class Result(StudyResult):
    study = "fig5"
    quick: bool
    H_over_R: list[float]
    X_c: dict[str, list[Value]]       # by material, over H_over_R
    X_c_largest: dict[str, Value]     # by material, over the thicknesses
    #: X_c's error bars on the mesh families of the thinnest and thickest gels and of the largest X_c, by material
    #: (over H_over_R: None where not estimated)
    X_c_error: dict[str, list[GridConvergence | Failed | None]]
    X_c_largest_error: dict[str, GridConvergence | Failed | None]
    gels: dict[str, Gel | Failed]     # by case
    failed: dict[str, str]


def X_c(s: Solved) -> dict:
    return {"X_c": s.measures["X_c_over_R"]}


def compute(out, quick=False) -> Result:
    out = Path(out)
    s = study_file("fig5", quick)
    H = s["grid"]["geometry.H"]

    def field(problem):
        return radial_displacement_field(problem, u0=-s["base"]["loading"]["epsilon_a"] * problem.geometry.R,
                                         radial_only=True)

    edges = solve(s, out / "cases", extract=field,
                  select=lambda ov: near(ov["geometry.H"], H[0]) or near(ov["geometry.H"], H[-1]))
    done = sweep_cases(s, out / "cases", edges)
    gels: dict[str, Gel | Failed] = {}
    Xc: dict[str, list[Value]] = {e["name"]: [] for e in s["cases"]}
    names: dict[str, list[str]] = {e["name"]: [] for e in s["cases"]}
    for name, c in done.items():
        names[c.entry].append(name)
        if not c.converged:
            gels[name] = c.failure
            Xc[c.entry].append(c.failure)
            continue
        prof = c.measures["profile_surface"]
        Xc[c.entry].append(value(c.measures["X_c_over_R"]))
        gels[name] = Gel(c.entry, c.overrides["geometry.H"], Xc[c.entry][-1], np.asarray(prof["X_over_R"]),
                         np.asarray(prof["u_over_u0"]), c.extracted)
    X_c_largest = {k: largest(v) for k, v in Xc.items()}
    errors: dict[str, list[GridConvergence | Failed | None]] = {k: [None] * len(v) for k, v in Xc.items()}
    best = {k: [i for i, v in enumerate(values) if v is X_c_largest[k]][:1] for k, values in Xc.items()}
    estimated = sorted((material, i) for material, values in Xc.items()  # the thinnest, the thickest, the largest
                       for i in {0, len(values) - 1, *best[material]} if done[names[material][i]].converged)
    families = mesh_families({names[m][i]: done[names[m][i]] for m, i in estimated}, out, X_c,
                             DISPLACEMENT_LEVEL_SET_BAND)
    for material, i in estimated:
        errors[material][i] = error_bar(families[names[material][i]], "X_c")
    return Result(quick=quick, H_over_R=list(H), X_c=Xc, X_c_largest=X_c_largest, X_c_error=errors,
                  X_c_largest_error={k: next((errors[k][i] for i, v in enumerate(Xc[k]) if v is X_c_largest[k]), None)
                                     for k in Xc}, gels=gels, failed=failures(done))


COLOURS = {"linear": "k", "neo-Hookean": "b", "fibrous": "r"}


def _plot_sensing(path, thickness, Xc):
    """Fig. 5h: X_c/R against H/R; censored values (beyond the disc edge) as
    open triangles at their bound, failed cases left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.8), dpi=120)
    for name, values in Xc.items():
        colour = COLOURS.get(name, "g")
        pts = [(h, v) for h, v in zip(thickness, values) if isinstance(v, float)]
        bounds = [(h, v.value) for h, v in zip(thickness, values) if isinstance(v, Censored)]
        if pts:
            ax.plot(*zip(*pts), colour + "o-", label=name)
        if bounds:
            ax.plot(*zip(*bounds), colour + "^", mfc="none", label=f"{name}: beyond the disc edge")
    ax.set(xlabel="H / R", ylabel="X_c / R", title="Fig. 5h")
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot(result: Result, out) -> None:
    out = Path(out)
    H = result.H_over_R
    drawn = [g for g in result.gels.values()
             if isinstance(g, Gel) and (near(g.H_over_R, H[0]) or near(g.H_over_R, H[-1]))]
    for path, depth in (("fig5af_contours.png", H[0]), ("fig5df_contours.png", H[-1])):
        panels = [(f"{g.material}, H = {depth:.2g}R", g.field.points, g.field.triangles, g.field.values)
                  for g in drawn if near(g.H_over_R, depth) and g.field is not None]
        if panels:
            plotting.contours(out / path, panels, extent=6.0, ylim=(-depth, 0), label="u(X) / u0")
    plotting.stress_strain(out / "fig5g_surface_profiles.png",
                           [(f"{g.material}, H = {g.H_over_R:.2g}R", g.X_over_R, g.u_over_u0,
                             COLOURS.get(g.material, "g") + ("--" if g.H_over_R < 1 else "-")) for g in drawn],
                           title="Fig. 5g", xlabel="X / R", ylabel="u(X) / u0")
    _plot_sensing(out / "fig5h_sensing_distance.png", H, result.X_c)
