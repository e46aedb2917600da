"""Mesh convergence of an imported cell (issue 11 §4): the shipped sphere
STL (meshes/examples) in a ball of gel, three members of one scaled size
field (fibrousx.gridconvergence.scaled), against the exact radial solution
(fibrousx.verification.spherical, a BVP solved to 1e-9), so that each
member's error is known and two members give an order: of the L² norm and
the H¹ seminorm of the displacement error over the gel (P1, default tier),
and at fixed points (P2, slow tier).  The P1 orders are asserted for both
pairs of members, in a bracket about the formal order and close to the
other pair's: a sequence out of the asymptotic range (orders 1.94 and
5.37, or a pair whose error does not move) fails; the P2 fixed-point
orders, not asymptotic, are asserted in a bracket only.  The members are not nested (gmsh
remeshes the surface and the gel for each), so each has its own error
constant; in a gel only 0.5R thick (a ball of 1.5R) the P1 L² errors at
h 0.35, 0.25, 0.175R were 20.3, 5.89, 5.83 % (orders 3.57, 0.03)."""

import math
from pathlib import Path

import dolfinx
import dolfinx.fem
import numpy as np
import pytest
import ufl
from mpi4py import MPI

from fibrousx import gridconvergence, measures
from fibrousx.geometry import ImportedCell
from fibrousx.loading import Contraction
from fibrousx.materials import NeoHookean
from fibrousx.problem import CellProblem
from fibrousx.verification.spherical import solve_radial

EXAMPLES = Path(__file__).resolve().parent.parent / "meshes" / "examples"
LU = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
MATERIAL = NeoHookean(E_b=1.0, nu=0.3)
STRAIN = 0.1
#: u·e_r is compared at these distances from the centroid along x, y, z and the diagonal.
DISTANCES = np.array([1.25, 1.75, 2.25])


def orders(errors, factors):
    """log(e_{k+1}/e_k)/log(h_{k+1}/h_k) of errors on members fine to coarse."""
    errors, factors = np.asarray(errors, dtype=float), np.asarray(factors, dtype=float)
    return np.log(errors[1:] / errors[:-1]) / np.log(factors[1:] / factors[:-1])


def solved(geometry, degree):
    p = CellProblem(geometry, MATERIAL, Contraction.isotropic(STRAIN), degree=degree, petsc_options=LU)
    steps = p.solve()
    assert steps[-1].converged and steps[-1].load == pytest.approx(1.0)
    return p


def norm_errors(p, reference) -> tuple[float, float]:
    """‖u − u_exact‖/‖u_exact‖ in L² and in the H¹ seminorm over the gel,
    u_exact = u(X) e_r about the centroid interpolated into Lagrange
    elements two degrees above the solution's (their error is O(h²) below
    it), integrated at quadrature degree 8."""
    mesh = p.mesh.mesh
    c = np.asarray(p.cell_centre)
    exact = dolfinx.fem.Function(dolfinx.fem.functionspace(mesh, ("Lagrange", p.degree + 2, (3,))))

    def radial(x):
        d = x.T - c
        r = np.linalg.norm(d, axis=1)
        return (d * (reference.u(r) / r)[:, None]).T.copy()

    exact.interpolate(radial)
    dx = ufl.dx(metadata={"quadrature_degree": 8})
    total = lambda f: mesh.comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(f * dx)), op=MPI.SUM)  # noqa: E731
    e = p.u - exact
    return (math.sqrt(total(ufl.inner(e, e)) / total(ufl.inner(exact, exact))),
            math.sqrt(total(ufl.inner(ufl.grad(e), ufl.grad(e))) / total(ufl.inner(ufl.grad(exact), ufl.grad(exact)))))


def point_error(p, reference) -> float:
    """The largest |u·e_r − u_exact|/u0 at DISTANCES along x, y, z and the diagonal."""
    directions = np.vstack([np.eye(3), np.ones(3) / math.sqrt(3)])
    points = np.asarray(p.cell_centre) + np.concatenate([np.outer(DISTANCES, d) for d in directions])
    u = measures.point_values(p.u, points).reshape(len(directions), len(DISTANCES), 3)
    return float(np.abs(np.einsum("dkc,dc->dk", u, directions) - reference.u(DISTANCES)).max() / STRAIN)


def family_errors(base, factors, degree, L):
    """The L² and H¹-seminorm errors of each member (fine to coarse)."""
    reference = solve_radial(MATERIAL, STRAIN, L)
    rows = []
    for f in factors:
        p = solved(gridconvergence.scaled(base, f), degree)
        rows.append(norm_errors(p, reference))
        print(f"h_cell {f * base.h_cell:.3f}R: {p.dofs()} dofs, errors {np.round(rows[-1], 5).tolist()}")
        p.solver.destroy()
    return np.array(rows).T


def test_an_imported_sphere_converges_in_l2_and_h1_at_p1():
    """Neo-Hookean gel, ball of radius 2R (fixed), 10 % isotropic
    contraction, P1 on a straight-sided mesh; a uniform size field
    h_cell = h_max = 0.3465R times 1/2, 1/√2, 1.  The orders of the L²
    error (formal 2) and of the H¹-seminorm error (formal 1) of both pairs
    lie in a bracket about the formal order and agree.  Cost: 30.7 s user +
    0.5 s system CPU time (getrusage of the whole pytest run, mesh and JIT
    caches cold; 27.8 s user with the JIT cache warm), which the default
    tier affords as it is."""
    base = ImportedCell(surface=str(EXAMPLES / "sphere.stl"), unit="R", gel="sphere", gel_size=2.0, h_cell=0.3465,
                        growth=0.3, h_max=0.3465, order=1)
    factors = (0.5, 1 / math.sqrt(2.0), 1.0)
    l2, h1 = family_errors(base, factors, 1, 2.0)
    p_l2, p_h1 = orders(l2, factors), orders(h1, factors)
    print(f"L² errors {l2}, orders {p_l2}; H¹ errors {h1}, orders {p_h1}")
    # measured (17 211, 6 825, 3 021 dofs): L² errors 2.99e-2, 5.88e-2, 1.24e-1, orders 1.95, 2.16; H¹ 0.236, 0.325,
    # 0.471, orders 0.93, 1.07.  Asserted: each L² order in 2 ± 0.4 and within 0.5 of the other (1.94 and 5.37 fail,
    # as do 3.57 and 0.03 of the thin gel), each H¹ order in 1 ± 0.3, within 0.3 of the other
    assert np.all(np.abs(p_l2 - 2) <= 0.4) and np.ptp(p_l2) <= 0.5, p_l2
    assert np.all(np.abs(p_h1 - 1) <= 0.3) and np.ptp(p_h1) <= 0.3, p_h1


@pytest.mark.slow  # three 3D P2 solves, 7 600–16 500 dofs: 17 min niced on the loaded 2-core machine
def test_an_imported_sphere_converges_at_fixed_points_at_p2():
    """Neo-Hookean gel, ball of radius 3R (fixed), 10 % isotropic
    contraction, P2; the family h_cell 0.35R, growth 0.3, h_max 0.6 times
    1, 2^(1/4), √2.  Measured fixed-point errors 1.05e-2, 1.48e-2,
    3.74e-2 u0: orders 1.94 and 5.37, not asymptotic (a second family, h_cell 0.24–0.48R, gave 2.19e-3, 1.76e-2,
    5.24e-2 u0: orders 6.0 and 3.1; a fit over all eight meshes 3.9): the
    coarse members' far field (h_max up to 0.85R in a ball of 3R)
    dominates.  Asserted as a bracket only, 1.5 ≤ order ≤ 6.5 (P2's
    pointwise order is 3; one pair's error can shrink by cancellation, or
    by the members' own error constants, so one pair's order can lie far
    above it)."""
    base = ImportedCell(surface=str(EXAMPLES / "sphere.stl"), unit="R", gel="sphere", gel_size=3.0, h_cell=0.35,
                        growth=0.3, h_max=0.6, order=2)
    factors = (1.0, 2**0.25, math.sqrt(2.0))
    reference = solve_radial(MATERIAL, STRAIN, 3.0)
    errors = []
    for f in factors:
        p = solved(gridconvergence.scaled(base, f), 2)
        errors.append(point_error(p, reference))
        p.solver.destroy()
    found = orders(errors, factors)
    print(f"errors/u0 fine to coarse {errors}, orders {found}")
    # measured: orders 1.94, 5.37 (not asymptotic); bracket [1.5, 6.5]; the finest error 1.05e-2 u0 < 3e-2
    assert np.all((found >= 1.5) & (found <= 6.5)), found
    assert errors[0] < 3e-2
