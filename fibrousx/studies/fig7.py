"""Fig. 7: the exponential principal-stretch law (App. D, Eqs. D5–D7) also
transmits force far — the principal stretches, not the law's form, matter.

χ = 0.25 (the Fig. 7 caption; App. D's text says 0.2), C_k2 = 500,
E_b = 2 kPa, ν = 0.3, with χ defined through C_k1 as in App. D.
(a) uniaxial tension: the bulk (neo-Hookean) and fibre parts of the stress;
(b) a sphere contracting by u0 = 0.2R in the Fig. 2 matrix (L = 100R):
contours of u/u(R); (c) the Fig. 5 substrate (H = 10/3 R): surface profile.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fibrousx import curves, plotting, pointwise
from fibrousx.case import Case
from fibrousx.materials import NeoHookean, PrincipalExponential
from fibrousx.results import failure, write_json
from fibrousx.run import run as run_case
from fibrousx.studies import fig2, fig5

MATERIAL = {"type": "PrincipalExponential", "E_b": 2.0, "nu": 0.3, "chi": 0.25, "C_k2": 500.0}


def stress_parts(strain):
    """Uniaxial Cauchy stress of the law and of its bulk part at the same F."""
    mat = PrincipalExponential(**{k: v for k, v in MATERIAL.items() if k != "type"})
    c = curves.uniaxial(mat, strain)
    F = np.array([np.diag([1 + e, t, t]) for e, t in zip(c.strain, c.lateral_stretch)])
    bulk = pointwise.cauchy_stress(NeoHookean(E_b=mat.E_b, nu=mat.nu), F)[:, 0, 0]
    return c.cauchy, bulk, c.cauchy - bulk


def run(out, quick=False) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    strain = np.linspace(0, 0.06, 61)  # exp(C_k2 (λ² − 1)²) is 2e3 at 6 %
    total, bulk, fibre = stress_parts(strain)
    plotting.stress_strain(out / "fig7a_stress_parts.png",
                           [("bulk", strain, bulk, "b-"), ("fibres", strain, fibre, "r-"), ("total", strain, total, "k:")],
                           title="Fig. 7a: uniaxial tension", ylabel="Cauchy stress (kPa)")
    sphere = fig2.case("exponential", "linear", "roller", quick)
    sphere = Case.from_dict({**sphere.source, "name": "matrix", "material": MATERIAL})
    fields = {}
    res_b = run_case(sphere, out / "matrix", on_converged=lambda p, r: fields.update(b=fig2.radial_displacement_field(p)))
    if fields.get("b") is not None:
        plotting.contours(out / "fig7b_matrix_contours.png", [("exponential law, matrix", *fields["b"])], extent=20.0,
                          label="u(X) / u(R)")
    sub = fig5.study(quick)["base"]
    sub = Case.from_dict({**sub, "name": "substrate", "material": MATERIAL,
                          "geometry": {**sub["geometry"], "H": 10 / 3}})
    res_c = run_case(sub, out / "substrate")
    failed = {n: r["error"] for n, r in (("matrix", res_b), ("substrate", res_c)) if r["status"] != "converged"}
    summary = {"fibre_share_of_stress_at_5_percent": float(np.interp(0.05, strain, fibre) / np.interp(0.05, strain, total)),
               "matrix_u_over_u0_at_10R": failure("matrix", failed.get("matrix")),
               "matrix_range_10_percent_over_R": failure("matrix", failed.get("matrix")),
               "substrate_X_c_over_R": failure("substrate", failed.get("substrate")),
               "failed": failed}
    if res_c["status"] == "converged":
        p = res_c["measures"]["profile_surface"]
        plotting.stress_strain(out / "fig7c_substrate_profile.png",
                               [("exponential law, H = 10/3 R", np.array(p["X_over_R"]), np.array(p["u_over_u0"]), "r-")],
                               title="Fig. 7c", xlabel="X / R", ylabel="u(X) / u0")
        summary["substrate_X_c_over_R"] = res_c["measures"]["X_c_over_R"]
    if res_b["status"] == "converged":
        X, u = np.array(res_b["measures"]["profile_r"]["X_over_R"]), np.array(res_b["measures"]["profile_r"]["u_over_u0"])
        summary["matrix_u_over_u0_at_10R"] = float(np.interp(10.0, X, u))
        summary["matrix_range_10_percent_over_R"] = fig2.decay_range(X, u, 0.1)
    write_json(out / "results.json", {"study": "fig7", "quick": quick, "material": MATERIAL, **summary})
    return summary
