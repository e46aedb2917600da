"""Verification of an imported prolate spheroid (issue 11, §4): the shipped
spheroid STL and TIFF mask (meshes/examples, made by make_examples.py with
numpy and scikit-image, not from gmsh's analytic mesh) and two finer masks
made here, against FullBoxCell's analytic spheroid at the same size field,
and all of them against a refined axisymmetric reference, in the fibrous gel
at finite strain.  The sphere's counterpart is
tests/test_imported_verification.py."""

from pathlib import Path

import numpy as np
import pytest
from test_segmentation import spheroid_mask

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
#: Finer masks of the same spheroid, made here (tests/test_segmentation.spheroid_mask): voxels (dz, dy, dx) in µm,
#: z twice as coarse as x and y (a confocal anisotropy), 0.1R and 0.05R in z
FINE_MASKS = {"mask_0.1R": (0.5, 0.25, 0.25), "mask_0.05R": (0.25, 0.125, 0.125)}
#: their grids' offset from the spheroid's centre (x, y, z), µm
GRID_OFFSET = np.array([0.1, 0.2, 0.3])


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


def fine_mask(name, folder):
    """The ImportedCell of one of FINE_MASKS, written to ``folder`` as .npy, in the STL's gel at its sizes."""
    voxels = FINE_MASKS[name]
    path = folder / f"spheroid_{name}.npy"
    np.save(path, spheroid_mask(voxels, GRID_OFFSET / np.array(voxels)[::-1])[0].astype(np.uint8))
    return ImportedCell(surface=str(path), voxel_size=voxels, unit="R", gel_size=4.0, **SIZES)


def all_profiles(folder, contraction=CONTRACTION):
    """profiles() of MODELS and of FINE_MASKS (in ``folder``): (u, X_t) by name."""
    found = {name: profiles(name, contraction) for name in MODELS}
    found.update({name: profiles(name, contraction, fine_mask(name, folder)) for name in FINE_MASKS})
    return {k: v[0] for k, v in found.items()}, {k: v[1] for k, v in found.items()}


def profiles(name, contraction=CONTRACTION, geometry=None):
    """u·e/u0 at GAPS beyond the surface along x, y (from a) and z (from b),
    each profile in units of its own surface displacement u0 = ε·semi-axis
    (3, len(GAPS)), and X_t/R (or the error DOLFINx raised finding it), of
    one of MODELS or of an imported ``geometry``."""
    geometry, load = model(name, contraction) if geometry is None else \
        (geometry, PrincipalContraction.prolate(contraction))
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


@pytest.mark.slow  # five 3D P2 solves and an axisymmetric one: 360 s CPU in all (16 min niced at load 5-9)
def test_spheroid_stl_and_mask_match_the_analytic_spheroid_and_the_axisymmetric_reference(tmp_path):
    """The prolate spheroid α = 0.5 contracting by 25 % in volume (β = 0.5)
    in the fibrous gel, box half-width 4R, rollers; h_cell 0.35R, growth
    0.5, h_max 1, P2: against the axisymmetric reference, the STL's
    largest error per profile exceeds FullBoxCell's at the same size field
    by at most the issue's 0.5 % of that profile's u0 (the import adds no
    error beyond the analytic mesh's), and so does the mask's at voxels
    0.25 × 0.125 × 0.125 µm (0.05R in z).  The shipped mask (1 µm = 0.2R in
    z) and the one at 0.1R in z do not: where the surface is tangent to
    the voxel layers (the poles, the equator's axis points, where the
    profiles start) the mask places it only to within half a voxel
    (tests/test_segmentation.py: crossings up to 5.5 % and 3.0 % of the
    semi-axis off at those voxels, 1.6 % at 0.05R).  Pointwise every import
    differs from the box by up to 2e-2 of u0, the STL too: the two meshes'
    own errors at this size field, not the surface.  X_t lies beyond the
    box at this load, on every mesh."""
    u, x_t = all_profiles(tmp_path)
    imports = ("stl", "mask", *FINE_MASKS)
    error = {name: np.abs(u[name] - u["reference"]).max(axis=1) for name in (*imports, "box")}
    excess = {k: error[k] - error["box"] for k in imports}
    print(f"u·e/u0 box {np.round(u['box'], 4).tolist()}, reference {np.round(u['reference'], 4).tolist()}")
    print("largest error per profile x, y, z (of its u0):", {k: np.round(v, 5).tolist() for k, v in error.items()})
    print("imported minus box per profile:", {k: np.round(v, 5).tolist() for k, v in excess.items()})
    print("pointwise imported vs box:", {k: np.round(np.abs(u[k] - u["box"]).max(axis=1), 5).tolist() for k in imports})
    print("X_t/R:", x_t)
    # measured, largest error per profile x, y, z (of ε_a a, ε_a a, ε_b b): STL 1.68e-2, 9.4e-3, 8.6e-3; box
    # 1.39e-2, 1.64e-2, 1.47e-2; STL minus box +2.9e-3, −7.0e-3, −6.1e-3, asserted ≤ 5e-3 (the 0.5 %);
    # every error of the STL and the box < 5e-2 (3× the largest).  Pointwise the STL and the box differ by up to
    # 2.0e-2 of ε_b b (z, 0.25R beyond the pole): the box's own mesh error, larger than the STL's there.
    # Masks, minus box per profile: 0.05R +3.1e-3, −0.9e-3, −1.06e-2, asserted ≤ 5e-3 (the 0.5 %);
    # 0.1R +8.3e-3, +9.8e-3, +0.9e-3, asserted ≤ 2e-2 (2×); the shipped mask (0.2R in z, its poles on voxel
    # centres just outside) +2.03e-2, +9.7e-3, +4.20e-2, asserted ≤ 6.3e-2 (1.5×: it must not get worse)
    assert np.all(excess["stl"] <= 5e-3), excess["stl"]
    assert error["stl"].max() < 5e-2 and error["box"].max() < 5e-2
    assert np.all(excess["mask_0.05R"] <= 5e-3), excess["mask_0.05R"]
    assert np.all(excess["mask_0.1R"] <= 2e-2), excess["mask_0.1R"]
    assert np.all(excess["mask"] <= 6.3e-2), excess["mask"]
    # X_t: the aligned region (λ1 ≥ 1.04) reaches the box's faces on all the 3D meshes (censored, > 4.022R: the
    # same ray, the box centred on each cell's centroid, measured ≤ 4.7e-11 apart, tolerance 1.5e-10) and on the
    # reference's (> 4.379R): not a measurable reach at this load and box
    for k in imports:
        assert x_t[k] == {"bound": ">", "value": pytest.approx(x_t["box"]["value"], abs=1.5e-10)}, x_t


@pytest.mark.slow  # five 3D P2 solves and a refined axisymmetric one: 236 s CPU in all (12 min niced at load 5-9)
def test_spheroid_stl_and_mask_reach_x_t_within_the_analytic_meshs_error(tmp_path):
    """The same meshes at 5 % volume contraction (β = 0.5), where the
    aligned region ends inside the box: X_t/R of the STL and of the finer
    masks differ from FullBoxCell's by no more than the box's own mesh
    error, its difference from the axisymmetric reference; the shipped
    mask's by about that error."""
    x_t = all_profiles(tmp_path, Contraction.from_volume(0.05, 0.5))[1]
    print("X_t/R:", x_t)
    assert all(isinstance(x, float) for x in x_t.values()), x_t
    mesh_error = abs(x_t["box"] - x_t["reference"])
    # measured X_t/R: STL 2.066, box 2.017, reference 2.183: the box's mesh error 0.166; minus box: STL +0.049
    # (0.29 of it), mask at 0.05R 2.118, +0.101 (0.61), at 0.1R 2.077, +0.060 (0.36), asserted within the box's
    # mesh error (1×, the criterion); the shipped mask (0.2R) 1.856, −0.161 (0.97 of it), asserted within
    # 1.5× (it must not get worse)
    for k in ("stl", *FINE_MASKS):
        assert abs(x_t[k] - x_t["box"]) <= mesh_error, (k, x_t)
    assert abs(x_t["mask"] - x_t["box"]) <= 1.5 * mesh_error, x_t
