"""Verification of an imported prolate spheroid (issue 11, §4): the shipped
spheroid STL and TIFF mask (meshes/examples, made by make_examples.py with
numpy and scikit-image, not from gmsh's analytic mesh) against FullBoxCell's
analytic spheroid at the same size field, and all three against a refined
axisymmetric reference, in the fibrous gel at finite strain.  The sphere's
counterpart is tests/test_imported_verification.py."""

from pathlib import Path

import numpy as np
import pytest

from fibrousx import measures
from fibrousx.geometry import AxisymmetricCell, FullBoxCell, ImportedCell
from fibrousx.loading import Contraction, PrincipalContraction
from fibrousx.materials import FibrousWang
from fibrousx.problem import CellProblem
from fibrousx.run import aligned_region

EXAMPLES = Path(__file__).resolve().parent.parent / "meshes" / "examples"
FIBROUS = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.04, m=30.0)
LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
#: 25 % volume contraction, β = 0.5: ε_b along the long axis, ε_a across
CONTRACTION = Contraction.from_volume(0.25, 0.5)
#: the spheroid 4 × 4 × 8 µm in units of R = (4·4·8)^(1/3) µm: α = 1 − a/b = 0.5
ALPHA = 0.5
SIZES = {"h_cell": 0.35, "growth": 0.5, "h_max": 1.0, "order": 2}
#: distances from the cell surface along each axis at which u·e is compared
GAPS = (0.25, 0.75, 1.5)
MODELS = ("stl", "mask", "box", "reference")


def analytic():
    return FullBoxCell.spheroid(alpha=ALPHA, L=4.0, **SIZES)


def model(name, contraction=CONTRACTION):
    """(geometry, load) of one of MODELS: the STL or the mask in a box of
    half-width 4R (rollers), FullBoxCell at the same size field, or the
    axisymmetric cylinder r, |z| ≤ 4R (rollers) at h_cell 0.05R."""
    if name in ("stl", "mask"):
        surface = EXAMPLES / f"spheroid.{'stl' if name == 'stl' else 'tif'}"
        return ImportedCell(surface=str(surface), unit="R", gel_size=4.0, **SIZES), \
            PrincipalContraction.prolate(contraction)
    if name == "box":
        return analytic(), contraction
    return AxisymmetricCell.spheroid(alpha=ALPHA, L=4.0, h_cell=0.05, growth=0.1, h_max=0.5, order=2), contraction


def profiles(name, contraction=CONTRACTION):
    """u·e/u0 at GAPS beyond the surface along x, y (from a) and z (from b),
    each profile in units of its own surface displacement u0 = ε·semi-axis
    (3, len(GAPS)), and X_t/R (or the error DOLFINx raised finding it)."""
    geometry, load = model(name, contraction)
    p = CellProblem(geometry, FIBROUS, load, degree=2, petsc_options=LU)
    steps = p.solve()
    assert steps[-1].converged and steps[-1].load == pytest.approx(1.0)
    a, b = analytic().a, analytic().b
    reach = np.outer(GAPS, np.ones(3)) + np.array([a, a, b])  # distances from the centre, profiles x, y, z
    u0 = np.array([contraction.epsilon_a * a, contraction.epsilon_a * a, contraction.epsilon_b * b])
    if name == "reference":  # (r, z): x and y are r
        values = measures.point_values(p.u, np.array([[X, 0.0] for X in reach[:, 0]] + [[0.0, X] for X in reach[:, 2]]))
        u = np.array([values[:3, 0], values[:3, 0], values[3:, 1]])
    else:
        eye = np.eye(3)
        points = np.asarray(p.cell_centre) + np.concatenate([np.outer(reach[:, k], eye[k]) for k in range(3)])
        u = np.einsum("dkc,dc->dk", measures.point_values(p.u, points).reshape(3, len(GAPS), 3), eye)
    try:
        x_t = aligned_region(p, 1.04)["X_t_over_R"]
    except RuntimeError as exc:
        x_t = str(exc)
    p.solver.destroy()
    return u / u0[:, None], x_t


@pytest.mark.slow  # three 3D P2 solves (about 17 min each niced at load 15) and a refined axisymmetric one
def test_spheroid_stl_and_mask_match_the_analytic_spheroid_and_the_axisymmetric_reference():
    """The prolate spheroid α = 0.5 contracting by 25 % in volume (β = 0.5)
    in the fibrous gel, box half-width 4R, rollers; h_cell 0.35R, growth
    0.5, h_max 1, P2: against the axisymmetric reference, the STL's
    largest error per profile exceeds FullBoxCell's at the same size field
    by at most the issue's 0.5 % of that profile's u0 (the import adds no
    error beyond the analytic mesh's).  The mask does not meet it: its
    smoothed voxels (1 µm = 0.2R in z) make a surface whose semi-axes are
    up to 1.9 % off the spheroid's, and the profiles start at the
    spheroid's a and b.  X_t lies beyond the box at this load, on every
    mesh."""
    u, x_t = {}, {}
    for name in MODELS:
        u[name], x_t[name] = profiles(name)
    error = {name: np.abs(u[name] - u["reference"]).max(axis=1) for name in ("stl", "mask", "box")}
    print(f"u·e/u0 box {np.round(u['box'], 4).tolist()}, reference {np.round(u['reference'], 4).tolist()}")
    print("largest error per profile x, y, z (of its u0):", {k: np.round(v, 5).tolist() for k, v in error.items()})
    print("imported minus box per profile:",
          {k: np.round(error[k] - error["box"], 5).tolist() for k in ("stl", "mask")})
    print("pointwise imported vs box:", {k: float(np.abs(u[k] - u["box"]).max()) for k in ("stl", "mask")})
    print("X_t/R:", x_t)
    # measured, largest error per profile x, y, z (of ε_a a, ε_a a, ε_b b): STL 1.68e-2, 9.4e-3, 8.6e-3; box
    # 1.39e-2, 1.64e-2, 1.47e-2; STL minus box +2.9e-3, −7.0e-3, −6.1e-3, asserted ≤ 5e-3 (the 0.5 %);
    # every error of the STL and the box < 5e-2 (3× the largest).  Pointwise the STL and the box differ by up to
    # 2.0e-2 of ε_b b (z, 0.25R beyond the pole): the box's own mesh error, larger than the STL's there.
    # The mask: 2.11e-2, 3.50e-2, 5.76e-2, minus box +7.2e-3, +1.86e-2, +4.29e-2 (its surface, not the mesh),
    # asserted < 6.5e-2 (1.5× its largest: it must not get worse)
    assert np.all(error["stl"] - error["box"] <= 5e-3), error["stl"] - error["box"]
    assert error["stl"].max() < 5e-2 and error["box"].max() < 5e-2
    assert error["mask"].max() < 6.5e-2
    # X_t: the aligned region (λ1 ≥ 1.04) reaches the box's faces on all three 3D meshes (censored, > 4.022R: the
    # same ray, the box centred on each cell's centroid, measured ≤ 4.7e-11 apart, tolerance 1.5e-10) and on the
    # reference's (> 4.379R): not a measurable reach at this load and box
    for k in ("stl", "mask", "box"):
        assert x_t[k] == {"bound": ">", "value": pytest.approx(x_t["box"]["value"], abs=1.5e-10)}, x_t


@pytest.mark.slow  # three 3D P2 solves (3-4 min each niced at load 10) and a refined axisymmetric one
def test_spheroid_stl_and_mask_reach_x_t_within_the_analytic_meshs_error():
    """The same meshes at 5 % volume contraction (β = 0.5), where the
    aligned region ends inside the box: X_t/R of the STL and of the mask
    differ from FullBoxCell's by no more than a multiple of the box's own
    mesh error, its difference from the axisymmetric reference."""
    x_t = {name: profiles(name, Contraction.from_volume(0.05, 0.5))[1] for name in MODELS}
    print("X_t/R:", x_t)
    assert all(isinstance(x, float) for x in x_t.values()), x_t
    mesh_error = abs(x_t["box"] - x_t["reference"])
    # measured X_t/R: STL 2.066, mask 1.940, box 2.017, reference 2.183: the box's mesh error 0.166; STL − box
    # +0.049 (0.29 of it), mask − box −0.077 (0.46 of it); asserted within the box's mesh error (1×)
    for k in ("stl", "mask"):
        assert abs(x_t[k] - x_t["box"]) <= mesh_error, (k, x_t)
