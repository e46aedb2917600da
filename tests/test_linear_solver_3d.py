"""Inexact Newton in 3D (CG to the Eisenstat–Walker forcing term): the
convergence check's own linear solve is to the linear solver's tolerance,
whatever forcing term SNES used last.  On the committed octant of
tests/test_solver_options.py, serial and under mpirun -n 2."""

import pytest
from mpi4py import MPI
from test_solver_options import octant


def relative_linear_residual(solver):
    """‖J δ − r‖₂ / ‖r‖₂ of the check's last linear solve (J the operator it
    used, r its right-hand side, δ its solution)."""
    r, dx = solver._r, solver._dx
    Jdx = r.duplicate()
    solver.snes.getKSP().getOperators()[0].mult(dx, Jdx)
    Jdx.axpy(-1.0, r)
    out = Jdx.norm() / r.norm()
    Jdx.destroy()
    return out


@pytest.mark.mpi
def test_the_check_solves_its_correction_to_ksp_rtol_under_eisenstat_walker():
    """With loose forcing terms (at most 0.5) SNES's last linear solves are
    loose, but the check's correction solves J δ = r to ksp_rtol 1e-8 (in
    CG's preconditioned norm): measured ‖J δ − r‖/‖r‖ 6.6e-9 (serial),
    tolerance 2e-8; the forcing terms stay on for the next solve.  SNES
    stops by the check's own criterion, so the check refuses no state."""
    problem = octant({"snes_ksp_ew": "true", "snes_ksp_ew_rtol0": 0.5, "snes_ksp_ew_rtolmax": 0.5})
    solver = problem.solver
    assert solver.snes.getUseEW()
    refused = []
    check = solver._check
    solver._check = lambda result, its: (check(result, its), refused.append(result.reason.startswith("REFUSED")))
    # the default stepping (step control): before SNES stopped by the check's criterion, its
    # absolute test ended the short first increments at a free residual of 6.2e-8 of the (small)
    # reaction, which the check refused until the increment fell below its minimum
    steps = problem.solve()
    assert all(s.converged for s in steps) and not any(refused)
    residual = relative_linear_residual(solver)
    if MPI.COMM_WORLD.rank == 0:
        print(f"check's linear residual {residual:.2e}, update ratios {[f'{s.update:.1e}' for s in steps]}")
    assert residual <= 2e-8
    assert solver.snes.getUseEW()
    solver.destroy()
