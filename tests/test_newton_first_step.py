"""The first load step under step control (:func:`fibrousx.solver.continuation`):
its linearised predictor is computed once, however often the step is cut
back, and a predictor whose linear solve fails is a failed attempt with the
KSP's reason, cut back like any other."""

from types import SimpleNamespace

import numpy as np
import pytest
from mpi4py import MPI

from fibrousx.solver import LinearSolveError, SolveResult, continuation


class Spring:
    """One DOF whose converged state at load t is u = t, stretch 1 + 2u; its
    linearised state overshoots (u = 1.5 t).  A solve over an increment above
    ``largest`` fails (as a Newton solve past a snap would), and with
    ``broken`` the linearised step's linear solve fails."""

    def __init__(self, largest=1.0, broken=False):
        self.u = SimpleNamespace(x=SimpleNamespace(array=np.zeros(1)),
                                 function_space=SimpleNamespace(mesh=SimpleNamespace(comm=MPI.COMM_SELF)))
        self.t, self.largest, self.broken = 0.0, largest, broken
        self.converged_t, self.starts, self.linearised_calls = 0.0, [], 0

    def set_load(self, t):
        self.t = t

    def linearised(self):
        self.linearised_calls += 1
        if self.broken:
            raise LinearSolveError("the linear solver (cg, preconditioner gamg) stopped with DIVERGED_MAX_IT after "
                                   "1 iterations in the linearised step")
        return self.u.x.array + 1.5 * (self.t - self.u.x.array)

    def solve(self):
        self.starts.append(float(self.u.x.array[0]))
        if self.t - self.converged_t > self.largest + 1e-12:
            return SolveResult(False, 4, "DIVERGED_MAX_IT")
        self.u.x.array[:] = self.converged_t = self.t
        return SolveResult(True, 2, "CONVERGED_RELATIVE_TO_REACTION")

    def stretch(self):
        return 1 + 2 * self.u.x.array


def test_the_linearised_predictor_is_computed_once_for_every_retry_of_the_first_step():
    """Bound 0.06 shortens the first step to 0.02 (linearised change 0.75 at
    0.25); solves over more than 0.004 fail, so the first step is cut back
    3 times (0.02, 0.01, 0.005, 0.0025): one linearised solve in all, each
    retry starting from the linearised state scaled to its increment
    (u = 1.5 × increment), the first attempt counting it as an iteration."""
    spring = Spring(largest=0.004)
    steps = continuation(spring, spring.set_load, initial_increment=0.25, max_increment=1.0, growth=4.0,
                         stretch=spring.stretch, max_stretch_change=0.06, min_increment=1e-4)
    assert spring.linearised_calls == 1
    assert [s.increment for s in steps[:4]] == pytest.approx([0.02, 0.01, 0.005, 0.0025])
    assert [s.converged for s in steps[:4]] == [False, False, False, True]
    assert spring.starts[:4] == pytest.approx([0.03, 0.015, 0.0075, 0.00375])
    assert [s.iterations for s in steps[:4]] == [5, 4, 4, 2]


def test_a_failed_linearised_solve_is_a_failed_attempt_cut_back_with_its_reason():
    """The linearised step's linear solve fails: the first attempt (0.25) is
    refused with DIVERGED_LINEAR_SOLVE and the KSP's reason in its message,
    never solved from a bad predictor; the retry (0.125) starts from the last
    converged state and the linearised step is not tried again."""
    spring = Spring(broken=True)
    steps = continuation(spring, spring.set_load, initial_increment=0.25, max_increment=1.0, growth=4.0,
                         stretch=spring.stretch, max_stretch_change=0.06)
    first = steps[0]
    assert not first.converged and first.reason == "DIVERGED_LINEAR_SOLVE" and "DIVERGED_MAX_IT" in first.message
    assert first.increment == pytest.approx(0.25) and first.iterations == 1
    assert steps[1].increment == pytest.approx(0.125) and steps[1].converged
    assert spring.starts[0] == 0.0 and spring.linearised_calls == 1
    assert sum(s.increment for s in steps if s.converged) == pytest.approx(1.0)
