"""Mesh convergence of an imported cell (issue 11 §4): the shipped sphere
STL (meshes/examples) in a ball of gel, three members of one scaled size
field (fibrousx.gridconvergence.scaled), against the exact radial solution
(fibrousx.verification.spherical, a BVP solved to 1e-9), so that each
member's error is known and two members give an order."""

import math
from pathlib import Path

import numpy as np
import pytest

from fibrousx import gridconvergence, measures
from fibrousx.geometry import ImportedCell
from fibrousx.loading import Contraction
from fibrousx.materials import NeoHookean
from fibrousx.problem import CellProblem
from fibrousx.verification.spherical import solve_radial

EXAMPLES = Path(__file__).resolve().parent.parent / "meshes" / "examples"
LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
MATERIAL = NeoHookean(E_b=1.0, nu=0.3)
STRAIN, L = 0.1, 3.0
#: u·e_r is compared at these distances from the centroid along x, y, z and the diagonal.
DISTANCES = np.array([1.25, 1.75, 2.25])


def point_error(geometry, reference) -> float:
    """The largest |u·e_r − u_exact|/u0 of one family member at DISTANCES."""
    p = CellProblem(geometry, MATERIAL, Contraction.isotropic(STRAIN), degree=2, petsc_options=LU)
    assert p.solve()[-1].converged
    directions = np.vstack([np.eye(3), np.ones(3) / math.sqrt(3)])
    points = np.asarray(p.cell_centre) + np.concatenate([np.outer(DISTANCES, d) for d in directions])
    u = measures.point_values(p.u, points).reshape(len(directions), len(DISTANCES), 3)
    p.solver.destroy()
    return float(np.abs(np.einsum("dkc,dc->dk", u, directions) - reference.u(DISTANCES)).max() / STRAIN)


@pytest.mark.slow  # three 3D P2 solves, 7 600–16 500 dofs: 17 min niced on the loaded 2-core machine
def test_an_imported_sphere_converges_at_fixed_points():
    """Neo-Hookean gel, ball of radius 3R (fixed), 10 % isotropic
    contraction, P2; the family h_cell 0.35R, growth 0.3, h_max 0.6 times
    1, 2^(1/4), √2 (a coarser member is refused: h_cell must stay below half
    the cell's radius).  Measured errors 1.05e-2, 1.48e-2, 3.74e-2 u0:
    orders 1.94 and 5.37, i.e. ≥ 1.5 as the issue asks, but not yet
    asymptotic (a second family, h_cell 0.24–0.48R, gave 2.19e-3, 1.76e-2,
    5.24e-2 u0: orders 6.0 and 3.1; a fit over all eight meshes 3.9, each
    within a factor 1.6 of it): the coarse members' far field (h_max up to
    0.85R in a ball of 3R) dominates."""
    reference = solve_radial(MATERIAL, STRAIN, L)
    base = ImportedCell(surface=str(EXAMPLES / "sphere.stl"), unit="R", gel="sphere", gel_size=L, h_cell=0.35,
                        growth=0.3, h_max=0.6, order=2)
    factors = (1.0, 2**0.25, math.sqrt(2.0))
    errors = np.array([point_error(gridconvergence.scaled(base, f), reference) for f in factors])
    orders = np.log(errors[1:] / errors[:-1]) / np.log(np.array(factors[1:]) / factors[:-1])
    print(f"errors/u0 fine to coarse {errors}, orders {orders}")
    # measured: orders 1.94, 5.37; asserted ≥ 1.5 (the issue's), the finest error 1.05e-2 u0 < 3e-2
    assert np.all(orders >= 1.5)
    assert errors[0] < 3e-2
