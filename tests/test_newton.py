"""The cost of Newton's method on a cell: the critical-point line search
(the default for a problem with an energy, :func:`fibrousx.solver.default_options`)
against full Newton steps, on a coarse version of the spheroid of
``benchmarks/bench_newton.py``."""

import numpy as np
import pytest

from fibrousx.geometry import CellInMatrix
from fibrousx.loading import Contraction
from fibrousx.materials import FibrousWang
from fibrousx.problem import CellProblem

MATERIAL = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.04, m=30.0)


def _solve(**options):
    """Coarse α = 2/3, β = 1 spheroid (h = R/5 at the cell), 55 % volume
    contraction: (steps, final displacement)."""
    geometry = CellInMatrix.spheroid(alpha=2 / 3, L=20.0, order=2, h_cell=0.2, growth=0.2)
    p = CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 1.0), petsc_options=options or None)
    steps = p.solve()
    u = p.u.x.array.copy()
    p.solver.destroy()
    return steps, u


@pytest.fixture(scope="module")
def solves():
    return _solve(), _solve(snes_linesearch_type="basic")


def test_line_search_saves_newton_iterations_and_keeps_the_solution(solves):
    """Same load steps, fewer Newton iterations (so fewer Jacobians and
    factorisations) than full steps, and the same converged field."""
    (steps, u), (full_steps, u_full) = solves
    assert all(s.converged for s in steps + full_steps)
    its, full_its = sum(s.iterations for s in steps), sum(s.iterations for s in full_steps)
    print(f"Newton iterations: line search {its} {[s.iterations for s in steps]}, "
          f"full steps {full_its} {[s.iterations for s in full_steps]}")
    assert len(steps) == len(full_steps)
    # measured 33 (13, 7, 6, 7) against 38 (16, 8, 7, 7)
    assert its <= 35 and its < full_its
    # both pass NewtonSolver.check (1e-8); measured difference 1e-11 relative
    assert np.max(np.abs(u - u_full)) <= 1e-8 * np.max(np.abs(u_full))


def test_steps_after_the_first_are_short(solves):
    """From the secant predictor a step takes ≤ 7 iterations (measured 7, 6, 7);
    only the first step, from the undeformed state, where the fibres switch on,
    takes more (measured 13)."""
    (steps, _), _ = solves
    assert max(s.iterations for s in steps[1:]) <= 7
