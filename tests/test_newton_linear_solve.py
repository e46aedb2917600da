"""A linear solve that stops without converging is a failed attempt, cut
back and reported with the KSP's reason, never a silent bad update: the
step control's linearised step (outside SNES) and SNES's own Newton steps.
On the committed octant of tests/test_solver_options.py (CG + GAMG),
serial and under mpirun -n 2."""

import pytest
from test_solver_options import octant

from fibrousx.solver import ConvergenceError


@pytest.mark.mpi
def test_a_diverged_linear_solve_is_a_failed_step_with_its_reason():
    """CG capped at 1 iteration (ksp_max_it 1) at ksp_rtol 1e-8, no
    Eisenstat–Walker: the first attempt (0.5) fails in the linearised step,
    the retry (0.25, from u = 0) in SNES's first Newton iteration, both with
    DIVERGED_LINEAR_SOLVE and the KSP's DIVERGED_MAX_IT after 1 iteration in
    their messages; then the increment falls below the minimum and the error
    names the reason."""
    problem = octant({"ksp_max_it": 1, "snes_ksp_ew": "false"})
    steps = []
    with pytest.raises(ConvergenceError, match="DIVERGED_MAX_IT after 1 iterations in Newton iteration 1"):
        problem.solve(initial_increment=0.5, min_increment=0.25, report=steps.append, nested=False)
    problem.solver.destroy()
    assert [(s.increment, s.converged, s.reason) for s in steps] == [
        (0.5, False, "DIVERGED_LINEAR_SOLVE"), (0.25, False, "DIVERGED_LINEAR_SOLVE")]
    assert "DIVERGED_MAX_IT after 1 iterations in the linearised step" in steps[0].message
    assert "DIVERGED_MAX_IT after 1 iterations in Newton iteration 1" in steps[1].message
    assert "(cg, preconditioner gamg)" in steps[1].message
