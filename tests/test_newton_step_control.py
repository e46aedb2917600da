"""The load stepping's step control on the largest stretch
(:func:`fibrousx.solver.continuation`) and the resumed Newton iteration of a
refused state (:meth:`fibrousx.solver.NewtonSolver.solve`)."""

from types import SimpleNamespace

import numpy as np
import pytest
from mpi4py import MPI

from fibrousx.geometry import AxisymmetricCell
from fibrousx.loading import Contraction
from fibrousx.materials import FibrousWang
from fibrousx.problem import CellProblem
from fibrousx.solver import SolveResult, continuation

MATERIAL = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.04, m=30.0)


class Spring:
    """One DOF whose converged state at load t is u = t: the stretch is
    1 + 2u, so the largest stretch changes by 2 per unit load.  Its
    linearised state overshoots (u = 1.5 t), as the fibre law's does."""

    def __init__(self):
        self.u = SimpleNamespace(x=SimpleNamespace(array=np.zeros(1)),
                                 function_space=SimpleNamespace(mesh=SimpleNamespace(comm=MPI.COMM_SELF)))
        self.t, self.starts = 0.0, []

    def set_load(self, t):
        self.t = t

    def linearised(self):
        return self.u.x.array + 1.5 * (self.t - self.u.x.array)

    def solve(self):
        self.starts.append(float(self.u.x.array[0]))
        self.u.x.array[:] = self.t
        return SolveResult(True, 2, "CONVERGED_FNORM_ABS")

    def stretch(self):
        return 1 + 2 * self.u.x.array


def test_a_step_predicted_to_exceed_the_bound_is_shortened():
    """Bound 0.06: the linearised first step of 0.25 predicts a stretch change
    of 2 × 1.5 × 0.25 = 0.75, so it is shortened to 0.25 × 0.06 / 0.75 = 0.02
    and starts from the linearised state there (u = 0.03; one iteration
    more); then the increments grow by 4 whatever the iterations (0.08,
    0.32, the rest 0.58), each from the secant prediction (exact here)."""
    spring = Spring()
    steps = continuation(spring, spring.set_load, initial_increment=0.25, max_increment=1.0, growth=4.0,
                         stretch=spring.stretch, max_stretch_change=0.06)
    assert [s.increment for s in steps] == pytest.approx([0.02, 0.08, 0.32, 0.58])
    assert spring.starts == pytest.approx([0.03, 0.1, 0.42, 1.0])
    assert [s.iterations for s in steps] == [3, 2, 2, 2]


def test_a_first_step_within_the_bound_is_attempted_whole():
    """Bound 1: the predicted change 0.75 is within it, so the first step is
    the initial increment (0.25), started from the linearised state."""
    spring = Spring()
    steps = continuation(spring, spring.set_load, stretch=spring.stretch, max_stretch_change=1.0)
    assert steps[0].increment == pytest.approx(0.25) and spring.starts[0] == pytest.approx(0.375)


def test_without_a_bound_the_increments_are_the_iteration_rule_s():
    """No stretch given: the first increment is the initial one (0.25), it
    grows after easy steps (2 ≤ 5 iterations) by 1.5 up to 0.5."""
    spring = Spring()
    steps = continuation(spring, spring.set_load)
    assert [s.increment for s in steps] == pytest.approx([0.25, 0.375, 0.375])
    assert spring.starts[0] == 0.0


@pytest.fixture(scope="module")
def spheroids():
    """The α = 2/3 spheroid of benchmarks/bench_newton.py, coarse (h = R/5 at
    the cell), 55 % volume contraction, with the default step control and
    with the stepping before it (no stretch bound, growth 1.5 after ≤ 5
    iterations, increments ≤ 0.5)."""
    geometry = AxisymmetricCell.spheroid(alpha=2 / 3, L=20.0, order=2, h_cell=0.2, growth=0.2)
    out = {}
    for name, stepping in (("controlled", {}),
                           ("iterations", {"max_stretch_change": None, "growth": 1.5, "max_increment": 0.5})):
        p = CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 1.0))
        steps = p.solve(nested=False, **stepping)
        out[name] = (steps, p.u.x.array.copy(), p.solver.check(1))
        p.solver.destroy()
    return out


def test_the_step_control_converges_to_the_same_field_in_fewer_iterations(spheroids):
    """Same final displacement well within the convergence check's tolerance
    (1e-8): measured max |Δu| / max |u| = 4.3e-11, asserted < 1e-10; both
    states pass the check (measured ≤ 5.7e-10).  Newton iterations measured
    26 (3, 12, 11) against 37 (15, 8, 7, 7), asserted ≤ 28 (with growth 4:
    30, 3, 9, 9, 9, and 1.6e-13)."""
    (controlled, u, check), (plain, u0, check0) = spheroids["controlled"], spheroids["iterations"]
    difference = np.max(np.abs(u - u0)) / np.max(np.abs(u0))
    its, its0 = sum(s.iterations for s in controlled), sum(s.iterations for s in plain)
    print(f"difference {difference:.2e}; Newton iterations {its} {[s.iterations for s in controlled]}, "
          f"before {its0} {[s.iterations for s in plain]}; checks {check} {check0}")
    assert all(s.converged for s in controlled) and all(s.converged for s in plain)
    assert difference < 1e-10
    assert max(check) <= 1e-8 and max(check0) <= 1e-8
    assert its <= 28 and its < its0


def test_a_state_refused_by_the_check_is_iterated_on_not_cut_back():
    """snes_rtol = 1e-4 stops SNES about two iterations short of the check
    (the coarse sphere, 55 % volume contraction): each refused state is
    iterated on from where SNES stopped, so no step is cut back and the
    final state passes the check; the residual norms of a step fall
    monotonically after its first iterations (no repeated entry where SNES
    was resumed)."""
    geometry = AxisymmetricCell.spheroid(alpha=0.0, L=20.0, order=2, h_cell=0.2, growth=0.2)
    p = CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 0.0), petsc_options={"snes_rtol": 1e-4})
    steps = p.solve()
    print([(s.increment, s.iterations, s.reason) for s in steps])
    assert all(s.converged for s in steps)
    assert max(p.solver.check(1)) <= 1e-8
    last = steps[-1].residual_norms
    assert len(last) == steps[-1].iterations + 1 and all(np.diff(np.log(last[-4:])) < 0)
    p.solver.destroy()
