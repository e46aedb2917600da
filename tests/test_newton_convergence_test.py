"""SNES's convergence test is the convergence check's criterion
(:meth:`fibrousx.solver.NewtonSolver._converged`): it stops at the check's
own free-residual ratio, and a user's snes_rtol brings SNES's own tests back.
The coarse sphere of tests/test_newton_step_control.py, 55 % volume
contraction."""

from fibrousx.geometry import AxisymmetricCell
from fibrousx.loading import Contraction
from fibrousx.materials import FibrousWang
from fibrousx.problem import CellProblem
from fibrousx.solver import CONVERGED_RELATIVE_TO_REACTION, RESIDUAL_TOLERANCE

MATERIAL = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.04, m=30.0)


def sphere(options=None):
    geometry = AxisymmetricCell.spheroid(alpha=0.0, L=20.0, order=2, h_cell=0.2, growth=0.2)
    return CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 0.0), petsc_options=options)


def test_snes_stops_at_the_checks_own_residual_ratio():
    """Every step ends in CONVERGED_RELATIVE_TO_REACTION, and the free
    residual relative to the reaction that SNES's test last computed is the
    one the check computes after it at the same state (measured equal to
    the last bit), within the tolerance; the check refuses none."""
    p = sphere()
    solver = p.solver
    seen, refused = [], []
    ratio, check = solver._free_to_reaction, solver._check
    solver._free_to_reaction = lambda r: seen.append(ratio(r)) or seen[-1]
    solver._check = lambda result, its: (check(result, its), refused.append(result.reason.startswith("REFUSED")))
    steps = []
    p.solve(report=lambda s: steps.append((s, seen[-2], seen[-1])), nested=False)  # SNES's last, then the check's
    solver.destroy()
    assert steps and not any(refused)
    for step, in_snes, in_check in steps:
        assert step.converged and step.reason == CONVERGED_RELATIVE_TO_REACTION
        assert in_snes == in_check <= RESIDUAL_TOLERANCE
        assert step.residual == in_check


def test_a_given_snes_rtol_brings_back_snes_own_tests():
    """With snes_rtol (1e-10, the old default) SNES stops by its relative or
    absolute test, named as PETSc names them."""
    p = sphere({"snes_rtol": 1e-10})
    steps = p.solve()
    p.solver.destroy()
    assert all(s.converged for s in steps)
    assert {s.reason for s in steps} <= {"CONVERGED_FNORM_RELATIVE", "CONVERGED_FNORM_ABS", "CONVERGED_SNORM_RELATIVE"}
