"""Verification of imported cells (issue 11, §4): the shipped sphere STL
(meshes/examples, made by make_examples.py with numpy, not from gmsh's
analytic mesh) against FullBoxCell's analytic sphere at the same size field
and both against a refined axisymmetric reference, in the fibrous gel at
finite strain; a spheroid rotated inside a ball of gel gives the rotated
solution.  The mesh convergence of an imported cell is
tests/test_imported_convergence.py."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fibrousx import measures
from fibrousx.geometry import AxisymmetricCell, FullBoxCell, ImportedCell
from fibrousx.loading import Contraction, PrincipalContraction
from fibrousx.materials import FibrousWang, NeoHookean
from fibrousx.problem import CellProblem
from fibrousx.run import aligned_region

EXAMPLES = Path(__file__).resolve().parent.parent / "meshes" / "examples"
FIBROUS = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.04, m=30.0)
LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
DISTANCES = (1.25, 1.75, 2.5)


def _solved(geometry, material, load):
    p = CellProblem(geometry, material, load, degree=2, petsc_options=LU)
    steps = p.solve()
    assert steps[-1].converged and steps[-1].load == pytest.approx(1.0)
    return p


def _radial(p, directions):
    """u·e at distances DISTANCES along each unit direction e (3D problems)."""
    points = np.concatenate([np.outer(DISTANCES, e) for e in directions])
    u = measures.point_values(p.u, np.asarray(p.cell_centre) + points).reshape(len(directions), len(DISTANCES), 3)
    return np.einsum("dkc,dc->dk", u, np.asarray(directions))


def _reach(p):
    """X_t/R, or the error dolfinx raised while finding it."""
    try:
        return aligned_region(p, 1.04)["X_t_over_R"]
    except RuntimeError as exc:
        return str(exc)


def test_sphere_stl_matches_the_analytic_sphere_and_the_axisymmetric_reference():
    """25 % volume contraction (isotropic, ε = 1 − 0.75^(1/3) = 0.0914) of
    a sphere in the fibrous gel, box half-width 4R, rollers; h_cell 0.4R,
    growth 0.5, h_max 1, P2.  The radial displacement at 1.25R, 1.75R and
    2.5R along x, y, z and X_t: STL against FullBoxCell, and each against
    an axisymmetric cylinder r, |z| ≤ 4R (rollers) at h_cell 0.05R, where
    the cube and the cylinder differ only far out."""
    load = Contraction.isotropic(1 - 0.75 ** (1 / 3))
    sizes = {"h_cell": 0.4, "growth": 0.5, "h_max": 1.0, "order": 2}
    stl = _solved(ImportedCell(surface=str(EXAMPLES / "sphere.stl"), unit="R", gel_size=4.0, **sizes), FIBROUS, load)
    box = _solved(FullBoxCell(L=4.0, **sizes), FIBROUS, load)
    ref = _solved(AxisymmetricCell(a=1.0, b=1.0, L=4.0, h_cell=0.05, growth=0.1, h_max=0.5, order=2), FIBROUS, load)
    eye = np.eye(3)
    u_stl, u_box = _radial(stl, eye), _radial(box, eye)
    r_pts = np.array([[X, 0.0] for X in DISTANCES] + [[0.0, X] for X in DISTANCES])
    u_ref = measures.point_values(ref.u, r_pts)
    u_ref = np.array([u_ref[:3, 0], u_ref[:3, 0], u_ref[3:, 1]])  # x, y ~ r; z ~ z
    u0 = load.epsilon_a
    x_t = [_reach(p) for p in (stl, box, ref)]
    e_stl, e_box = (np.abs(u - u_ref).max(axis=1) / u0 for u in (u_stl, u_box))  # per profile x, y, z
    d_sb = np.abs(u_stl - u_box).max() / u0
    print(f"u·e_r/u0 box {np.round(u_box / u0, 4).tolist()}, reference {np.round(u_ref / u0, 4).tolist()}")
    print(f"largest error per profile x, y, z (u0): STL {e_stl}, box {e_box}; STL vs box pointwise {d_sb:.2e} u0; "
          f"X_t/R STL, box, reference {x_t}")
    # The two meshes' profile errors agree within the issue's 0.5 % of u0: measured per profile x, y, z
    # STL 1.066e-2, 5.90e-3, 6.16e-3, box 1.029e-2, 4.12e-3, 8.29e-3 u0, differences 3.7e-4, 1.78e-3,
    # 2.13e-3 u0; tolerance 5e-3 u0 (the issue's).  Pointwise they differ by up to 5.9e-3 u0, as the box's
    # own x and y profiles do (1.03e-2 u0 at 2.5R): the tetrahedra, not the imported surface (within 8e-4 R
    # of the sphere, edge nodes included), tolerance 1.8e-2 u0; each against the reference: ≤ 1.07e-2 u0,
    # tolerance 3.2e-2 u0
    assert np.abs(e_stl - e_box).max() < 5e-3
    assert d_sb < 1.8e-2
    assert e_stl.max() < 3.2e-2 and e_box.max() < 3.2e-2
    # X_t/R measured 2.260 (STL), 2.222 (box), 2.264 (reference): differences 0.038, 0.042, 0.004;
    # tolerance 0.13 (the box's own mesh error dominates)
    assert all(isinstance(x, float) for x in x_t), x_t
    assert max(x_t) - min(x_t) < 0.13


def test_a_spheroid_rotated_in_a_ball_of_gel_gives_the_rotated_solution():
    """The shipped spheroid (4 × 4 × 8 µm) in a ball of gel of radius 4R
    (fixed outside), neo-Hookean, 20 % volume contraction along its
    principal axes (β = 0.5), and the same spheroid rotated by Q about its
    centroid: u_Q(c + Q x) = Q u(c + x) at points 2R–3.5R from the centroid
    along the three axes and a diagonal.  The two meshes differ (gmsh
    remeshes the rotated surface), so the match is to discretisation error."""
    Q = Rotation.from_euler("zyx", [35, -60, 20], degrees=True).as_matrix()
    load = PrincipalContraction.prolate(Contraction.from_volume(0.2, 0.5))
    common = {"surface": str(EXAMPLES / "spheroid.stl"), "unit": "R", "gel": "sphere", "gel_size": 4.0,
              "h_cell": 0.35, "growth": 0.5, "h_max": 1.0, "order": 2}
    plain = ImportedCell(**common)
    c = np.asarray(plain.cell_centre)
    turned = ImportedCell(**common, rotation=Q.tolist(), translation=(c - Q @ c).tolist())
    problems = [_solved(g, NeoHookean(E_b=1.0, nu=0.3), load) for g in (plain, turned)]
    x = np.concatenate([np.outer((2.0, 2.75, 3.5), d) for d in (*np.eye(3), np.ones(3) / math.sqrt(3))])
    u = measures.point_values(problems[0].u, problems[0].cell_centre + x)
    u_q = measures.point_values(problems[1].u, np.asarray(problems[1].cell_centre) + x @ Q.T)
    scale = np.abs(u).max()
    diff = np.abs(u_q - u @ Q.T).max() / scale
    axis = np.array(problems[1].load_report["cell_shape"]["principal_axes"][0])
    axis0 = np.array(problems[0].load_report["cell_shape"]["principal_axes"][0])
    tilt = 1 - abs(axis @ Q @ axis0)
    print(f"rotated vs unrotated: {diff:.2e} of max |u| {scale:.3g}; long axis 1 - |e1'·Qe1| {tilt:.2e}")
    # measured 2.56e-2 of max |u| = 0.107 (the two meshes' discretisation errors), tolerance 7.5e-2;
    # the meshed cell's long axis follows Q: measured 1 − |e1'·Q e1| = 2.3e-10, tolerance 4e-10
    assert diff < 7.5e-2
    assert tilt < 4e-10
