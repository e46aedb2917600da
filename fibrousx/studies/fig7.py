"""Fig. 7: the exponential principal-stretch law (App. D, Eqs. D5–D7) also
transmits force far — the principal stretches, not the law's form, matter.

χ = 0.25 (the Fig. 7 caption; App. D's text says 0.2), C_k2 = 500,
E_b = 2 kPa, ν = 0.3, with χ defined through C_k1 as in App. D (the cases:
``fig7.toml``).  (a) uniaxial tension: the bulk (neo-Hookean) and fibre
parts of the stress; (b) a sphere contracting by u0 = 0.2R in the Fig. 2
matrix (L = 100R): contours of u/u(R); (c) the Fig. 5 substrate
(H = 10/3 R): surface profile.  The matrix's decay to 10 % and the
substrate's X_c carry error bars from their mesh families.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from fibrousx import curves, plotting, pointwise
from fibrousx.gridconvergence import DISPLACEMENT_LEVEL_SET_BAND, GridConvergence
from fibrousx.materials import NeoHookean, PrincipalExponential
from fibrousx.results import Failed, StudyResult, Value, value
from fibrousx.studies import error_bar, failures, mesh_families, solve, study_file
from fibrousx.studies.fig2 import Field, decay_range, decay_ranges, radial_displacement_field
from fibrousx.studies.fig5 import X_c

#: Fig. 7a's strains: exp(C_k2 (λ² − 1)²) is 2e3 at 6 %
STRAIN = np.linspace(0, 0.06, 61)


def stress_parts(material: dict, strain):
    """Uniaxial Cauchy stress of the law and of its bulk part at the same F."""
    mat = PrincipalExponential(**{k: v for k, v in material.items() if k != "type"})
    c = curves.uniaxial(mat, strain)
    F = np.array([np.diag([1 + e, t, t]) for e, t in zip(c.strain, c.lateral_stretch)])
    bulk = pointwise.cauchy_stress(NeoHookean(E_b=mat.E_b, nu=mat.nu), F)[:, 0, 0]
    return c.cauchy, bulk, c.cauchy - bulk


@dataclasses.dataclass
class Result(StudyResult):
    study = "fig7"
    quick: bool
    material: dict[str, float | str]
    strain: np.ndarray
    total_stress: np.ndarray
    bulk_stress: np.ndarray
    fibre_stress: np.ndarray
    fibre_share_of_stress_at_5_percent: float
    matrix_u_over_u0_at_10R: Value
    matrix_range_10_percent: Value
    matrix_range_10_percent_error: GridConvergence | Failed | None  # on the case's mesh family
    matrix_field: Field | None
    substrate_X_c: Value
    substrate_X_c_error: GridConvergence | Failed | None
    substrate_X_over_R: np.ndarray | None
    substrate_u_over_u0: np.ndarray | None
    failed: dict[str, str]


def compute(out, quick=False) -> Result:
    study = study_file("fig7", quick)
    material = study["base"]["material"]
    total, bulk, fibre = stress_parts(material, STRAIN)
    contraction = study["base"]["loading"]["strain"]
    solved = {**solve(study, out, select=lambda ov: "geometry" not in ov,  # the matrix: the base's geometry
                      extract=lambda p: radial_displacement_field(p, u0=-contraction * p.geometry.R)),
              **solve(study, out, select=lambda ov: "geometry" in ov)}
    matrix, substrate = solved["matrix"], solved["substrate"]
    u10: Value = matrix.failure
    range10: Value = matrix.failure
    range10_error = Xc_error = None
    if matrix.converged:
        X, u = (np.asarray(matrix.measures["profile_r"][k]) for k in ("X_over_R", "u_over_u0"))
        u10, range10 = float(np.interp(10.0, X, u)), decay_range(X, u, 0.1)
        range10_error = error_bar(mesh_families({"matrix": matrix}, out, decay_ranges,
                                                DISPLACEMENT_LEVEL_SET_BAND)["matrix"], "range_10_percent")
    Xc: Value = substrate.failure
    sX = su = None
    if substrate.converged:
        Xc = value(substrate.measures["X_c_over_R"])
        sX, su = (np.asarray(substrate.measures["profile_surface"][k]) for k in ("X_over_R", "u_over_u0"))
        Xc_error = error_bar(mesh_families({"substrate": substrate}, out, X_c,
                                           DISPLACEMENT_LEVEL_SET_BAND)["substrate"], "X_c")
    return Result(quick=quick, material=material, strain=STRAIN, total_stress=total, bulk_stress=bulk,
                  fibre_stress=fibre,
                  fibre_share_of_stress_at_5_percent=float(np.interp(0.05, STRAIN, fibre)
                                                           / np.interp(0.05, STRAIN, total)),
                  matrix_u_over_u0_at_10R=u10, matrix_range_10_percent=range10,
                  matrix_range_10_percent_error=range10_error, matrix_field=matrix.extracted, substrate_X_c=Xc,
                  substrate_X_c_error=Xc_error, substrate_X_over_R=sX, substrate_u_over_u0=su,
                  failed=failures(solved))


def plot(result: Result, out) -> None:
    out = Path(out)
    plotting.stress_strain(out / "fig7a_stress_parts.png",
                           [("bulk", result.strain, result.bulk_stress, "b-"),
                            ("fibres", result.strain, result.fibre_stress, "r-"),
                            ("total", result.strain, result.total_stress, "k:")],
                           title="Fig. 7a: uniaxial tension", ylabel="Cauchy stress (kPa)")
    f = result.matrix_field
    if f is not None:
        plotting.contours(out / "fig7b_matrix_contours.png", [("exponential law, matrix", f.points, f.triangles,
                                                               f.values)], extent=20.0, label="u(X) / u(R)")
    if result.substrate_X_over_R is not None:
        plotting.stress_strain(out / "fig7c_substrate_profile.png",
                               [("exponential law, H = 10/3 R", result.substrate_X_over_R,
                                 result.substrate_u_over_u0, "r-")],
                               title="Fig. 7c", xlabel="X / R", ylabel="u(X) / u0")

