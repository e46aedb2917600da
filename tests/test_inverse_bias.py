"""The cell's forces from a parametric inversion (fibrousx.inverse.parametric:
contractility and its standard error) and imported-cell inversions."""

import numpy as np
import pytest

# the parametric tests' gel, spheroid case (AxisymmetricCell α = 0.4, h_cell 0.15) and bead shell
from test_inverse import MATERIAL, shell
from test_inverse import case as spheroid


def test_contractility_gradient_equals_forward_solves():
    """dC/dp along the sensitivities (residual assemblies at u ± h w) equals
    central differences of converged forward solves, for ε_a, ε_b and λc;
    the drift moves no force: the contractility, taken about the force
    epicentre, does not change when the forces' points are translated."""
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import contractility_estimate
    from fibrousx.tractions import contractility, nodal_forces

    model = BeadModel(spheroid(), shell(20), material=("lambda_c",))
    p = model.initial()
    model.solve(p)
    points, forces = nodal_forces(model.problem)
    n = len(p)
    est = contractility_estimate(model, p, np.eye(n), [True] * n)
    g = np.array([est["gradient"][k] for k in model.names])
    fd = np.zeros(n)
    for j in range(3):  # ε_a, ε_b, λc
        h = 2e-5 * max(abs(p[j]), 1.0)
        side = []
        for step in (h, -h):
            q = p.copy()
            q[j] += step
            model.solve(q)
            side.append(contractility(*nodal_forces(model.problem)))
        fd[j] = (side[0] - side[1]) / (2 * h)
    model.destroy()
    error = np.abs(g[:3] - fd[:3]) / np.abs(fd[:3])
    # measured 4.9e-9, 3.5e-9, 5.4e-7 (λc: the finite differences' own h² error, 1.35e-5 at h = 1e-4),
    # tolerance 1.6e-6
    assert error.max() < 1.6e-6, error
    C = contractility(points, forces)
    along_axis = np.eye(points.shape[1])[-1]  # rings (r, z): the axis; 3D: z
    shifted = contractility(points + 0.3 * along_axis, forces)
    # measured 0 (rounding), tolerance 1e-12; about a fixed origin instead of the epicentre it would move
    assert abs(shifted - C) < 1e-12 * abs(C), (shifted, C)
    assert est["std_error"] == pytest.approx(np.linalg.norm(g), rel=1e-12)  # Σ = I


PAPER_GEL = {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0}


def test_linear_tfm_in_a_fibrous_gel_overestimates_contraction_and_underestimates_force():
    """Bead data of the paper's fibrous gel (20 % volume contraction, β =
    0.8, fine mesh), inverted with the fibrous gel itself and with a linear
    gel at the fibrous gel's E_b (coarse mesh; benchmarks/bench_tfm_bias.py
    at a small size): the fibrous fit recovers the volume contraction and
    the contractility of the fine forward solve; the linear one needs about
    twice the contraction and still pulls with less force."""
    from fibrousx.inverse.beads import Beads
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import fit
    from fibrousx.loading import Contraction
    from fibrousx.tractions import contractility, nodal_forces

    x = shell(300)
    truth = Contraction.from_volume(0.2, 0.8)
    loading = {"volume_contraction": 0.2, "beta": 0.8}
    fine = BeadModel(spheroid(0.06, 0.3, material=PAPER_GEL, loading=loading), x)
    u = fine.displacements(np.array([truth.epsilon_a, truth.epsilon_b, 0.02, -0.01, 0.03]))
    C_true = contractility(*nodal_forces(fine.problem))
    fine.destroy()
    found = {}
    for name, material in (("fibrous", PAPER_GEL), ("linear", {"type": "LinearElastic", "E_b": 1.0, "nu": 0.3})):
        model = BeadModel(spheroid(material=material, loading=loading), x)
        res = fit(model, Beads(x, u, None, np.arange(len(x)) + 2, "R"))
        model.destroy()
        eps = res["x"][:2]
        found[name] = (Contraction(*eps).volume_contraction - 0.2, res["contractility"]["value"] / C_true - 1)
    assert abs(found["fibrous"][0]) < 3e-4 and abs(found["fibrous"][1]) < 1e-3  # measured 1e-4, 2e-4
    assert found["linear"][0] > 0.15  # measured +0.222: 42 % instead of 20 %
    assert found["linear"][1] < -0.2  # measured −29.5 % at E_b


EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "meshes" / "examples"


def test_an_imported_spheroid_through_the_command(tmp_path):
    """`fibrousx invert` on the shipped spheroid STL (4 × 4 × 8, unit R, in
    a ball of gel of radius 4R; P1, h_cell 0.35R), the beads made on a finer
    mesh of the same surface (h_cell 0.2R, growth 0.3): the contraction
    along the cell's principal axes and the drift recovered, the beads
    placed inside the cell dropped with their count, the contractility with
    its standard error."""
    import json

    from fibrousx.case import Case
    from fibrousx.cli import main
    from fibrousx.inverse.model import BeadModel

    geometry = {"type": "ImportedCell", "surface": str(EXAMPLES / "spheroid.stl"), "unit": "R", "gel": "sphere",
                "gel_size": 4.0, "growth": 0.5, "h_max": 1.0}
    rest = {"material": MATERIAL, "loading": {"volume_contraction": 0.3, "beta": 0.8, "axes": "principal"},
            "solver": {"degree": 1, "petsc": {"ksp_type": "preonly", "pc_type": "lu"}}}
    truth = np.array([0.1, 0.3, 0.02, -0.01, 0.03])
    fine = Case.from_dict({"geometry": {**geometry, "h_cell": 0.2, "growth": 0.3}, **rest}, name="fine")
    centre = np.asarray(fine.geometry.cell_centre)
    x = centre + shell(300, inner=2.0, outer=3.5)
    model = BeadModel(fine, x)
    u = model.displacements(truth)
    model.destroy()
    inside = centre + 0.3 * np.eye(3)[[0, 1, 2, 0, 1]] * [[1], [1], [1], [-1], [-1]]  # within the cell
    rows = np.vstack([np.hstack([x, u]), np.hstack([inside, np.zeros((5, 3))])])
    (tmp_path / "beads.csv").write_text("# units: R\nx,y,z,ux,uy,uz\n"
                                        + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows) + "\n")
    case = tmp_path / "case.toml"
    case.write_text('schema = 2\nname = "imported"\n[geometry]\n'
                    + "".join(f"{k} = {json.dumps(v)}\n" for k, v in {**geometry, "h_cell": 0.35}.items())
                    + "[material]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in MATERIAL.items())
                    + '[loading]\nvolume_contraction = 0.3\nbeta = 0.8\naxes = "principal"\n'
                    + '[solver]\ndegree = 1\n[solver.petsc]\nksp_type = "preonly"\npc_type = "lu"\n')
    assert main(["invert", str(case), "--beads", str(tmp_path / "beads.csv"), "--out", str(tmp_path / "out")]) == 0
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    est = np.array([res["estimates"][k]["value"] for k in res["parameters"]])
    assert res["bead_counts"]["inside_cell"] == 5 and res["bead_counts"]["used"] == 300
    strain_error = np.abs(est[:2] - truth[:2]).max() / truth[1]
    # P1 on both meshes: the discretisation error of the 3D fibrous solve dominates (measured 3.86e-2 of ε_b,
    # tolerance 0.1; the axisymmetric P2 spheroid of test_inverse.py: 2.4e-4)
    assert strain_error < 0.1
    assert np.abs(est[2:] - truth[2:]).max() < 3e-3  # measured 1.1e-3 (|t| ≤ 0.03), tolerance 3e-3
    assert res["contractility"]["std_error"] > 0
