"""The parametric inversion of an imported cell at P2: the shipped spheroid
STL (4 × 4 × 8, unit R) in a ball of gel of radius 4R, fibrous gel, the
contraction along the cell's principal axes (ε_a = 0.1, ε_b = 0.3) and a
drift; 300 beads in 2R < ρ < 3.5R.  The data come from a finer, different
mesh of the same surface (h_cell 0.28R, growth 0.35; 20 268 DOFs) than the inversion's
(h_cell 0.35R, growth 0.5), both quadratic (the P1 pair of
tests/test_inverse_bias.py recovers ε to 3.9 % of ε_b: the discretisation
error of the 3D P1 fibrous solve).  Slow tier: two 3D P2 meshes and a fit
per noise level (``stack/run test --slow``)."""

import numpy as np
import pytest
from test_inverse import MATERIAL, beads, shell

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "meshes" / "examples"
GEOMETRY = {"type": "ImportedCell", "surface": str(EXAMPLES / "spheroid.stl"), "unit": "R", "gel": "sphere",
            "gel_size": 4.0, "growth": 0.5, "h_max": 1.0}
TRUTH = np.array([0.1, 0.3, 0.02, -0.01, 0.03])


def imported(h_cell, growth):
    from fibrousx.case import Case

    return Case.from_dict({"geometry": {**GEOMETRY, "h_cell": h_cell, "growth": growth}, "material": MATERIAL,
                           "loading": {"volume_contraction": 0.3, "beta": 0.8, "axes": "principal"},
                           "solver": {"degree": 2, "petsc": {"ksp_type": "preonly", "pc_type": "lu"}}},
                          name="imported")


@pytest.fixture(scope="module")
def data():
    from fibrousx.inverse.model import BeadModel

    fine = imported(0.28, 0.35)
    x = np.asarray(fine.geometry.cell_centre) + shell(300, inner=2.0, outer=3.5)
    model = BeadModel(fine, x)
    u = model.displacements(TRUTH)
    model.destroy()
    return x, u


@pytest.mark.slow
# measured (seed 5): strains 1.48e-3 of ε_b at zero noise, 8.4e-3 at 5 % (the issue asks 1e-2 and 3e-2),
# tolerances 4.5e-3 and 0.025; the drift 1.7e-4 R at zero noise (tolerance 5e-4: there the standard errors
# measure the discretisation residual, not noise), 0.68 standard errors at 5 % (tolerance 3)
@pytest.mark.parametrize("noise, strain_tolerance", [(0.0, 4.5e-3), (0.05, 0.025)])
def test_imported_spheroid_at_p2(data, noise, strain_tolerance):
    """ε_a, ε_b within 1 % of ε_b at zero noise and 3 % at 5 % noise (the
    issue's bounds; a third of them at zero noise), the drift recovered."""
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import fit

    x, u = data
    d = u + noise * np.abs(u).max() * np.random.default_rng(5).standard_normal(u.shape)
    model = BeadModel(imported(0.35, 0.5), x)
    res = fit(model, beads(x, d))
    model.destroy()
    est = res["x"]
    error = np.abs(est[:2] - TRUTH[:2]).max() / TRUTH[1]
    se = np.array([res["estimates"][k]["std_error"] for k in ("t_x", "t_y", "t_z")])
    print("imported P2", noise, "strain error / ε_b", error, "drift / se", np.abs(est[2:] - TRUTH[2:]) / se)
    assert error < strain_tolerance, error
    drift_error = np.abs(est[2:] - TRUTH[2:])
    assert np.all(drift_error < (3 * se if noise else 5e-4)), (drift_error, se)
