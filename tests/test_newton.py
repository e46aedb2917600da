"""The cost of Newton's method on a cell, as a bound: a coarse version of the
spheroid of ``benchmarks/bench_newton.py`` (the case whose first step is the
most expensive), with the default full Newton steps, secant predictor and
step control on the largest stretch, by P2 load stepping and by the default
nested iteration."""

from fibrousx.geometry import AxisymmetricCell
from fibrousx.loading import Contraction
from fibrousx.materials import FibrousWang
from fibrousx.problem import CellProblem

MATERIAL = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.04, m=30.0)


def test_newton_iterations_to_the_full_load_stay_bounded():
    """α = 2/3, β = 1 spheroid, h = R/5 at the cell, 55 % volume contraction:
    3 load steps, no cut-back, measured 26 Newton iterations (3, 12, 11;
    30 with growth 4 and 4 steps: 3, 9, 9, 9; before the step control on the
    largest stretch 38: 16, 8, 7, 7).
    PETSc's critical-point line search took 33 (13, 7, 6, 7) but lost the
    quadratic tail (tests/test_cells.py), its backtracking on the energy
    diverged; a default that needs more iterations, or a predictor that
    starts further from the solution, fails here."""
    geometry = AxisymmetricCell.spheroid(alpha=2 / 3, L=20.0, order=2, h_cell=0.2, growth=0.2)
    p = CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 1.0))
    steps = p.solve(nested=False)
    its = [s.iterations for s in steps]
    print(f"Newton iterations {sum(its)} {its}")
    assert all(s.converged for s in steps)
    assert sum(its) <= 28  # measured 26
    # steps from the secant predictor: measured ≤ 12; the first, from the
    # linearised state below the fibres' switch-on: 3
    assert max(its[1:]) <= 13 and its[0] <= 4


def test_the_default_nested_iteration_takes_few_p2_iterations():
    """The default for this law, nested iteration: the P1 load stepping on
    the same mesh as above (measured 25: 3, 11, 11; asserted ≤ 28, its
    steps as the P2 stepping's bounds), then one P2 Newton solve at the
    full load (measured 8, asserted ≤ 9)."""
    geometry = AxisymmetricCell.spheroid(alpha=2 / 3, L=20.0, order=2, h_cell=0.2, growth=0.2)
    p = CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 1.0))
    steps = p.solve()
    p1 = [s.iterations for s in steps if s.degree == 1]
    p2 = [s.iterations for s in steps if s.degree is None]
    print(f"P1 Newton iterations {sum(p1)} {p1}; P2 {p2}")
    assert all(s.converged for s in steps) and len(p2) == 1
    assert sum(p1) <= 28 and max(p1[1:]) <= 13 and p1[0] <= 4
    assert p2[0] <= 9
