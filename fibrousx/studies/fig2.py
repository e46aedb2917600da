"""Fig. 2: a spherical cell contracting in linear, neo-Hookean and fibrous
matrices whose boundaries lie at L = 100R.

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

import logging
from pathlib import Path

import numpy as np

from fibrousx import plotting
from fibrousx.case import Case
from fibrousx.results import censored, failure, write_json
from fibrousx.run import run as run_case

log = logging.getLogger(__name__)

L = 100.0
CONTRACTION = 0.2
BULK = {"E_b": 2.0, "nu": 0.3}
MATERIALS = {
    "linear": {"type": "LinearElastic", **BULK},
    "neo-Hookean": {"type": "NeoHookean", **BULK},
    "fibrous m=0": {"type": "FibrousWang", **BULK, "chi": 50.0, "lambda_c": 1.0, "m": 0.0},
    "fibrous m=30": {"type": "FibrousWang", **BULK, "chi": 50.0, "lambda_c": 1.0, "m": 30.0},
}
#: (case name, material, outer boundary condition, curve style)
CASES = (
    ("linear", "linear", "roller", "k-"),
    ("neo-Hookean", "neo-Hookean", "roller", "b-"),
    ("fibrous m=0", "fibrous m=0", "roller", "r-"),
    ("fibrous m=0, fixed", "fibrous m=0", "fixed", "r--"),
    ("fibrous m=30", "fibrous m=30", "roller", "C1-"),
)
#: mesh at the cell and its growth with distance: (quick, full)
MESH = {"quick": (0.1, 0.25), "full": (0.05, 0.1)}


def case(name, material, outer, quick):
    h, growth = MESH["quick" if quick else "full"]
    return Case.from_dict({
        "name": name.replace(" ", "_").replace(",", "").replace("=", ""),
        "geometry": {"type": "AxisymmetricCell", "a": 1.0, "b": 1.0, "L": L, "h_cell": h, "growth": growth, "h_max": 10.0},
        "material": MATERIALS[material],
        "loading": {"strain": CONTRACTION},
        "boundaries": {"outer_r": outer, "outer_z": outer},
    })


def radial_displacement_field(problem, centre=(0.0, 0.0), u0=-CONTRACTION, radial_only=False):
    """Nodal (r, z), triangles and u·X/|X| / u0 (or u_r / u0 with
    ``radial_only``) of the P1 interpolant, gathered on rank 0."""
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
    parts = mesh.comm.gather((x, ur / u0, tris), root=0)
    if mesh.comm.rank:
        return None
    offsets = np.cumsum([0] + [len(p[0]) for p in parts])
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[2] + o for p, o in zip(parts, offsets)]),
            np.concatenate([p[1] for p in parts]))


def render_pyvista(problem, path):
    """Fig. 2f with pyvista (off-screen): u·X/|X| / u(R) near the cell."""
    import dolfinx.fem

    V1 = dolfinx.fem.functionspace(problem.mesh.mesh, ("Lagrange", 1, (2,)))
    u1 = dolfinx.fem.Function(V1)
    u1.interpolate(problem.u)
    x = V1.tabulate_dof_coordinates()[:, :2]
    u = u1.x.array.reshape(-1, 2)
    ur = np.einsum("ij,ij->i", x, u) / np.maximum(np.linalg.norm(x, axis=1), 1e-300) / -CONTRACTION
    scalar = dolfinx.fem.functionspace(problem.mesh.mesh, ("Lagrange", 1))
    try:
        plotting.pyvista_scalar(path, scalar, ur, "u(X)/u(R)")
    except Exception as exc:  # off-screen rendering needs an OpenGL context; the matplotlib contours stand in
        log.warning("fig2: pyvista rendering skipped: %s: %s", type(exc).__name__, exc)


def decay_range(X, u, level):
    """Largest X/R where u/u0 still exceeds ``level``; censored (``> X[-1]``)
    where the profile stays above ``level`` out to the boundary."""
    u = np.asarray(u)
    if u[-1] >= level:
        return censored(X[-1])
    above = np.flatnonzero(u >= level)
    return float(X[above[-1]]) if len(above) else float(X[0])


def run(out, quick=False) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results, fields = {}, {}
    for name, material, outer, _ in CASES:
        c = case(name, material, outer, quick)

        def keep(problem, res, name=name):
            fields[name] = radial_displacement_field(problem)
            if name == "fibrous m=30" and problem.mesh.mesh.comm.size == 1:
                render_pyvista(problem, out / "fig2f_pyvista.png")

        results[name] = run_case(c, out / c.name, on_converged=keep)
    failed = {n: r["error"] for n, r in results.items() if r["status"] != "converged"}
    done = [n for n in results if n not in failed]
    prof = {n: results[n]["measures"]["profile_r"] for n in done}
    force = {n: results[n]["measures"]["force_profile"] for n in done}
    styles = {name: style for name, _, _, style in CASES}
    plotting.log_profiles(out / "fig2a_displacement.png",
                          [(n, np.array(p["X_over_R"]), np.abs(p["u_over_u0"]), styles[n]) for n, p in prof.items()],
                          "X / R", "u(X) / u(R)", "Fig. 2a", ylim=(1e-4, 1.5))
    plotting.log_profiles(out / "fig2b_force.png",
                          [(n, np.array(f["X_over_R"]), np.abs(f["F_over_F0"]), styles[n]) for n, f in force.items()],
                          "X / R", "F(X) / F(R)", "Fig. 2b")
    panels = ("linear", "neo-Hookean", "fibrous m=0", "fibrous m=30")
    if all(fields.get(n) is not None for n in panels):
        plotting.contours(out / "fig2cf_contours.png", [(n, *fields[n]) for n in panels], extent=20.0,
                          label="u(X) / u(R)")
    summary = {n: failure(n, e) for n, e in failed.items()}
    for n in done:
        X, u = np.array(prof[n]["X_over_R"]), np.array(prof[n]["u_over_u0"])
        summary[n] = {
            "u_over_u0_at": {f"{x:g}R": float(np.interp(x, X, u)) for x in (2, 5, 10, 20, 50)},
            "range_10_percent_over_R": decay_range(X, u, 0.1),
            "range_1_percent_over_R": decay_range(X, u, 0.01),
            "newton_iterations": results[n]["newton_iterations"],
            "dofs": results[n]["dofs"],
            "seconds": results[n]["seconds"],
        }
    write_json(out / "results.json", {"study": "fig2", "quick": quick, "L_over_R": L, "contraction": CONTRACTION,
                                      "cases": summary, "failed": failed})
    return {"cases": summary, "failed": failed}
