"""Solver options that change the path, not the answer: the energy as SNES's
objective (its derivative is the residual); energy line searches and trust
regions from an admissible start, reuse of GAMG's hierarchy and exact
linear solves (CG to 1e-8 in every Newton iteration instead of the 3D
default's Eisenstat–Walker forcing terms) give the default's converged field
within the convergence tolerance.  On the committed 3D octant of tests/test_mpi.py
(P2, CG + GAMG with more than one level), serial and under mpirun -n 2."""

import numpy as np
import pytest
from conftest import COMMITTED_MESHES
from mpi4py import MPI

pytestmark = pytest.mark.mpi

comm = MPI.COMM_WORLD


def octant(options=None):
    """The committed octant of a spherical shell contracting by 20 %."""
    from fibrousx import meshing
    from fibrousx.geometry import OctantCell
    from fibrousx.loading import Contraction
    from fibrousx.materials import FibrousWang
    from fibrousx.problem import CellProblem

    meshing.PINNED[:] = [COMMITTED_MESHES]
    geometry = OctantCell(L=4.0, outer="sphere", order=2, h_cell=0.35, growth=0.5, h_max=1.0)
    material = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.02, m=30.0)
    return CellProblem(geometry, material, Contraction.isotropic(0.2), comm=comm, petsc_options=options)


def probes():
    """60 points in the shell 1 < ρ < 4 of the octant (the same on every
    rank, whatever the partition: it differs between meshes read)."""
    rng = np.random.default_rng(14)
    directions = np.abs(rng.normal(size=(60, 3)))
    return directions / np.linalg.norm(directions, axis=1)[:, None] * rng.uniform(1.1, 3.5, (60, 1))


def displacements(problem):
    from fibrousx import measures

    return measures.point_values(problem.u, probes())


@pytest.fixture(scope="module")
def default_solution():
    problem = octant()
    steps = problem.solve()
    assert all(s.converged for s in steps)
    u = displacements(problem)
    problem.solver.destroy()
    return u, sum(s.iterations for s in steps)


def test_objective_is_the_energy_whose_derivative_is_the_residual():
    """Π(x ± εv) from SNES's objective, R·v from its function, v zero at the
    Dirichlet DOFs, at a state that meets the Dirichlet data at half load:
    the central difference converges to R·v at order 2.  Measured (serial):
    errors 1.8e-6, 4.4e-7, 1.1e-7 for |R·v| = 2.2e-2 at ε = 4e-3, 2e-3, 1e-3,
    orders 2.00; tolerance order ≥ 1.9 and error ≤ 1.5e-5 |R·v| (measured 5.1e-6)."""
    from fibrousx import compat

    problem = octant()
    solver = problem.solver
    problem.set_load(0.5)
    centre = problem.cell_centre
    # the half-load interface displacement, decaying as 1/ρ² (as the linear solution of a sphere)
    problem.u.interpolate(lambda x: 0.5 * np.array(problem.contraction.displacement(x, centre))
                          / np.linalg.norm(x, axis=0) ** 3)
    x = solver.x
    problem.u.x.petsc_vec.copy(x)
    compat.set_bc(x, problem.bcs, None, 1.0)  # exactly g at the Dirichlet DOFs
    v = x.duplicate()
    coords = problem.V.tabulate_dof_coordinates()[: problem.V.dofmap.index_map.size_local]
    v.array[:] = (0.01 * np.sin(3 * coords @ [1.0, 2.0, 3.0])[:, None] * [1.0, -0.5, 0.3]).ravel()
    v.array[~solver._free] = 0.0
    F = x.duplicate()
    solver.snes.computeFunction(x, F)
    slope = F.dot(v)
    errors = []
    for eps in (4e-3, 2e-3, 1e-3):
        plus, minus = x.copy(), x.copy()
        plus.axpy(eps, v)
        minus.axpy(-eps, v)
        difference = (solver.snes.computeObjective(plus) - solver.snes.computeObjective(minus)) / (2 * eps)
        errors.append(abs(difference - slope))
        plus.destroy()
        minus.destroy()
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    if comm.rank == 0:
        print(f"R·v {slope:.3e}, errors {errors}, orders {orders}")
    solver.destroy()
    assert abs(slope) > 1e-3
    assert np.all(orders >= 1.9)
    assert errors[-1] <= 1.5e-5 * abs(slope)


@pytest.mark.parametrize("options", [
    {"snes_ksp_ew": "false"},
    {"pc_gamg_reuse_interpolation": "true"},
    {"snes_linesearch_type": "bt"},
    {"snes_type": "newtontr"},
], ids=["exact-linear-solves", "gamg-reuse", "energy-backtracking", "trust-region"])
def test_option_gives_the_default_field_within_the_convergence_tolerance(default_solution, options):
    """At 60 points: max |u − u_default| ≤ 5e-11 of max |u| for every option
    (measured, serial and 2 ranks); tolerance 1e-8, the update tolerance of
    the convergence check."""
    u_default, _ = default_solution
    problem = octant(options)
    steps = problem.solve()
    u = displacements(problem)
    difference = np.max(np.abs(u - u_default)) / np.max(np.abs(u_default))
    if comm.rank == 0:
        print(f"{options}: {sum(s.iterations for s in steps)} Newton iterations, difference {difference:.2e}")
    problem.solver.destroy()
    assert all(s.converged for s in steps[-1:])
    assert difference <= 1e-8
