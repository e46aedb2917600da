"""Fig. 2: a spherical cell contracting in linear, neo-Hookean and fibrous
matrices whose boundaries lie at L = 100R (the cases: ``fig2.toml``).

(a) u(X)/u(R) and (b) F(X)/F(R) against X/R along the equator; (c–f)
contours of the normalised radial displacement in the (r, z) plane.  The
fibrous matrix has λc = 1 (so λt = 0: fibres switch on at any tension),
χ = 50 and m = 0 (a, b) or m = 30 (c–f); E_b = 2 kPa, ν = 0.3 for all.
Outer boundaries are rollers ("symmetry"); the fibrous m = 0 case is also run
with fixed boundaries, the comparison the paper uses to show that the cell
feels its periodic image.  The paper does not state the contraction for
Fig. 2; we use u0/R = 0.2 (the linear curves do not depend on it).
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from fibrousx import plotting
from fibrousx.gridconvergence import DISPLACEMENT_LEVEL_SET_BAND, GridConvergence
from fibrousx.results import Censored, Failed, StudyResult, Value, censored, value
from fibrousx.studies import Solved, error_bar, failures, mesh_families, solve, study_file

log = logging.getLogger(__name__)

#: distances (in R) at which u/u0 is reported
AT = (2, 5, 10, 20, 50)
#: the cases whose decay ranges the claims use (here and in Fig. 7): estimated on three meshes of one family
HEADLINE = ("linear", "neo-Hookean", "fibrous_m0", "fibrous_m30")
#: the cases drawn as contours (c–f) and rendered with pyvista (f)
CONTOURS = ("linear", "neo-Hookean", "fibrous_m0", "fibrous_m30")
RENDERED = "fibrous_m30"


@dataclasses.dataclass
class Field:
    """A nodal field on the (r, z) plane: points (N, 2), triangles (M, 3), values (N,)."""

    points: np.ndarray
    triangles: np.ndarray
    values: np.ndarray


def radial_displacement_field(problem, centre=(0.0, 0.0), u0=None, radial_only=False) -> Field | None:
    """u·X/|X| / u0 (or u_r / u0 with ``radial_only``) of the P1 interpolant
    at the nodes, gathered on rank 0 (None on the others); u0 is the
    prescribed displacement at the cell (the contraction times R, inwards)."""
    import dolfinx.fem

    mesh = problem.mesh.mesh
    V1 = dolfinx.fem.functionspace(mesh, ("Lagrange", 1, (2,)))
    u1 = dolfinx.fem.Function(V1)
    u1.interpolate(problem.u)
    x = V1.tabulate_dof_coordinates()[:, :2]
    u = u1.x.array.reshape(-1, 2)
    rel = x - np.asarray(centre)
    ur = u[:, 0] if radial_only else np.einsum("ij,ij->i", rel, u) / np.maximum(np.linalg.norm(rel, axis=1), 1e-300)
    n = mesh.topology.index_map(2).size_local
    tris = V1.dofmap.list[:n]
    gathered = plotting.gather_triangulation(mesh.comm, x, tris, ur / u0)
    return None if gathered is None else Field(*gathered)


def decay_range(X, u, level) -> Value:
    """Largest X/R where u/u0 still reaches ``level``, interpolated linearly
    between the profile's samples at its last crossing (a sample's X would
    move in steps of the sample spacing under refinement); censored
    (``> X[-1]``) where the profile stays above ``level`` out to the boundary."""
    X, u = np.asarray(X, float), np.asarray(u, float)
    if u[-1] >= level:
        return value(censored(X[-1]))
    above = np.flatnonzero(u >= level)
    if not len(above):
        return float(X[0])
    i = above[-1]
    return float(np.interp(level, [u[i + 1], u[i]], [X[i + 1], X[i]]))


@dataclasses.dataclass
class Case:
    """One matrix: its material and outer boundary, the profiles along the
    equator, the decay ranges and the displacement field."""

    material: str
    m: float | None
    outer: str
    X_over_R: np.ndarray
    u_over_u0: np.ndarray
    force_X_over_R: np.ndarray
    F_over_F0: np.ndarray
    u_over_u0_at: dict[str, float]
    range_10_percent: Value
    range_1_percent: Value
    newton_iterations: int
    dofs: int
    seconds: float
    field: Field | None
    #: the decay ranges' error bars on the case's mesh family (the HEADLINE cases; None for the others)
    range_10_percent_error: GridConvergence | Failed | None = None
    range_1_percent_error: GridConvergence | Failed | None = None

    @property
    def label(self) -> str:
        kinds = {"LinearElastic": "linear", "NeoHookean": "neo-Hookean", "FibrousWang": "fibrous"}
        kind = kinds.get(self.material, self.material)
        return (kind + ("" if self.m is None else f" m = {self.m:g}")
                + (f", {self.outer}" if self.outer != "roller" else ""))


@dataclasses.dataclass
class Result(StudyResult):
    study = "fig2"
    quick: bool
    L_over_R: float
    contraction: float
    cases: dict[str, Case | Failed]
    failed: dict[str, str]


def raw(x: Value):
    """A measure as a case's results.json holds it (a bound as ``{"bound", "value"}``)."""
    return censored(x.value, x.bound) if isinstance(x, Censored) else x


def decay_ranges(s: Solved) -> dict:
    """The decay ranges to 10 % and 1 % of a solved case."""
    X, u = s.measures["profile_r"]["X_over_R"], s.measures["profile_r"]["u_over_u0"]
    return {f"range_{level:.0%}".replace("%", "_percent"): raw(decay_range(X, u, level)) for level in (0.1, 0.01)}


def compute(out, quick=False) -> Result:
    study = study_file("fig2", quick)
    contraction = study["base"]["loading"]["strain"]
    solved = solve(study, out, fields=True,
                   extract=lambda p: radial_displacement_field(p, u0=-contraction * p.geometry.R))
    families = mesh_families({n: s for n, s in solved.items() if n in HEADLINE and s.converged}, out,
                             decay_ranges, DISPLACEMENT_LEVEL_SET_BAND)
    cases: dict[str, Case | Failed] = {}
    for name, s in solved.items():
        if not s.converged:
            cases[name] = s.failure
            continue
        bars = families.get(name)
        prof, force = s.measures["profile_r"], s.measures["force_profile"]
        X, u = np.asarray(prof["X_over_R"]), np.asarray(prof["u_over_u0"])
        mat = s.case["material"]
        cases[name] = Case(
            material=mat["type"], m=mat.get("m"), outer=s.case["boundaries"]["outer_r"], X_over_R=X, u_over_u0=u,
            force_X_over_R=np.asarray(force["X_over_R"]), F_over_F0=np.asarray(force["F_over_F0"]),
            u_over_u0_at={f"{x:g}R": float(np.interp(x, X, u)) for x in AT},
            range_10_percent=decay_range(X, u, 0.1), range_1_percent=decay_range(X, u, 0.01),
            range_10_percent_error=error_bar(bars, "range_10_percent"),
            range_1_percent_error=error_bar(bars, "range_1_percent"),
            newton_iterations=s.results["newton_iterations"], dofs=s.results["dofs"], seconds=s.results["seconds"],
            field=s.extracted if name in CONTOURS else None)
    return Result(quick=quick, L_over_R=study["base"]["geometry"]["L"], contraction=contraction, cases=cases,
                  failed=failures(solved))


STYLES = {"linear": "k-", "neo-Hookean": "b-", "fibrous_m0": "r-", "fibrous_m0_fixed": "r--", "fibrous_m30": "C1-"}


def plot(result: Result, out) -> None:
    out = Path(out)
    done = {n: c for n, c in result.cases.items() if isinstance(c, Case)}
    plotting.log_profiles(out / "fig2a_displacement.png",
                          [(c.label, c.X_over_R, np.abs(c.u_over_u0), STYLES.get(n, "-")) for n, c in done.items()],
                          "X / R", "u(X) / u(R)", "Fig. 2a", ylim=(1e-4, 1.5))
    plotting.log_profiles(out / "fig2b_force.png",
                          [(c.label, c.force_X_over_R, np.abs(c.F_over_F0), STYLES.get(n, "-"))
                           for n, c in done.items()],
                          "X / R", "F(X) / F(R)", "Fig. 2b")
    drawn = [(done[n].label, f) for n in CONTOURS if n in done and (f := done[n].field) is not None]
    if len(drawn) == len(CONTOURS):
        plotting.contours(out / "fig2cf_contours.png",
                          [(label, f.points, f.triangles, f.values) for label, f in drawn],
                          extent=20.0, label="u(X) / u(R)")
    f = done[RENDERED].field if RENDERED in done else None
    if f is not None:
        try:
            plotting.pyvista_triangles(out / "fig2f_pyvista.png", f.points, f.triangles, f.values, "u(X)/u(R)")
        except Exception as exc:  # off-screen rendering needs an OpenGL context; the matplotlib contours stand in
            log.warning("fig2: pyvista rendering skipped: %s: %s", type(exc).__name__, exc)

