"""Nested iteration (:meth:`fibrousx.problem.CellProblem.solve` with
``nested``): load stepping with P1 elements on the same mesh, then one P2
Newton solve at the full load from the interpolated P1 displacement."""

import numpy as np
import pytest
from mpi4py import MPI

from fibrousx.geometry import AxisymmetricCell
from fibrousx.loading import Contraction
from fibrousx.materials import FibrousWang
from fibrousx.problem import CellProblem
from fibrousx.solver import SolveResult

MATERIAL = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.04, m=30.0)


def relative_difference(u, u0):
    """max |u − u0| / max |u0| over all ranks."""
    comm = MPI.COMM_WORLD
    return (comm.allreduce(np.max(np.abs(u - u0), initial=0.0), op=MPI.MAX)
            / comm.allreduce(np.max(np.abs(u0), initial=0.0), op=MPI.MAX))


@pytest.fixture(scope="module")
def spheroids():
    """The α = 2/3 spheroid of benchmarks/bench_newton.py, coarse (h = R/5 at
    the cell), 55 % volume contraction: the default load stepping at P2 and
    the nested solve, one problem from the same start (so that under MPI
    both fields have the same partition); (steps, final displacement, the
    check's ratios)."""
    geometry = AxisymmetricCell.spheroid(alpha=2 / 3, L=20.0, order=2, h_cell=0.2, growth=0.2)
    p = CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 1.0))
    out = {}
    for nested in (False, True):
        p.u.x.array[:] = 0.0
        p.set_load(0.0)
        steps = p.solve(nested=nested)
        out[nested] = (steps, p.u.x.array.copy(), p.solver.check(1))
    p.solver.destroy()
    return out


@pytest.mark.mpi
def test_nested_iteration_reaches_the_same_field_with_one_p2_solve(spheroids):
    """The nested solve's P1 steps (degree 1) reach the full load, then one
    P2 solve there (degree None) converges to the P2 load stepping's field
    well within the convergence check's tolerance (measured max |Δu| / max
    |u| = 4.3e-11, asserted < 1.5e-10) in fewer P2 Newton iterations
    (measured 8 after 25 P1 ones (3, 11, 11), against 26 (3, 12, 11),
    asserted ≤ 9)."""
    (plain, u0, check0), (nested, u, check) = spheroids[False], spheroids[True]
    coarse, fine = [s for s in nested if s.degree == 1], [s for s in nested if s.degree is None]
    difference = relative_difference(u, u0)
    its0 = sum(s.iterations for s in plain)
    print(f"difference {difference:.2e}; P2 Newton iterations {[s.iterations for s in fine]} against "
          f"{its0} {[s.iterations for s in plain]}; P1 {[s.iterations for s in coarse]}; checks {check} {check0}")
    assert all(s.converged for s in nested) and coarse[-1].load == pytest.approx(1.0)
    assert len(fine) == 1 and fine[0].load == 1.0
    assert difference < 1.5e-10
    assert max(check) <= 1e-8
    assert fine[0].iterations <= 9 and fine[0].iterations < its0


def test_a_failed_p2_solve_falls_back_to_load_stepping_at_p2(spheroids):
    """The P2 solve at the full load made to fail (its first solve returns
    a divergence): the load stepping then runs at P2 from the start, its
    steps after the failed one, and ends at the P2 load stepping's field
    (the same computation from the same start: measured difference 0,
    asserted 0)."""
    geometry = AxisymmetricCell.spheroid(alpha=2 / 3, L=20.0, order=2, h_cell=0.2, growth=0.2)
    p = CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 1.0))
    solve, calls = p.solver.solve, []

    def failing_once():
        calls.append(1)
        return SolveResult(False, 1, "DIVERGED_MAX_IT") if len(calls) == 1 else solve()

    p.solver.solve = failing_once
    steps = p.solve(nested=True)
    plain, u0, _ = spheroids[False]
    difference = relative_difference(p.u.x.array, u0)
    p.solver.destroy()
    fine = [s for s in steps if s.degree is None]
    print(f"difference {difference:.2e}; {[(s.load, s.converged, s.iterations) for s in fine]}")
    assert not fine[0].converged and fine[0].load == 1.0
    assert [(s.load, s.iterations) for s in fine[1:]] == [(s.load, s.iterations) for s in plain]
    assert difference == 0.0


def test_a_composed_snes_starting_at_the_full_load_is_checked(spheroids):
    """Nonlinear GMRES with a Newton step as its (right) preconditioner
    assembles and factorises J in the preconditioner's KSP only; the P2
    solve at the full load starts without the linearised step that gives
    the outer KSP its operator, so the check's correction needs it set
    (before: PETSc error 75, a KSP without operators).  Measured P2 Newton
    iterations 8 (asserted ≤ 9), the field as the default stepping's
    (measured 4.3e-11, asserted < 1.5e-10)."""
    geometry = AxisymmetricCell.spheroid(alpha=2 / 3, L=20.0, order=2, h_cell=0.2, growth=0.2)
    options = {"snes_type": "ngmres", "npc_snes_type": "newtonls", "npc_snes_max_it": 1,
               "npc_snes_linesearch_type": "basic", "npc_ksp_type": "preonly", "npc_pc_type": "lu",
               "npc_pc_factor_mat_solver_type": "mumps"}
    p = CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 1.0), petsc_options=options)
    steps = p.solve(nested=True)
    difference = relative_difference(p.u.x.array, spheroids[False][1])
    check = p.solver.check(1)
    p.solver.destroy()
    print(f"difference {difference:.2e}; {[(s.degree, s.iterations) for s in steps]}; check {check}")
    assert all(s.converged for s in steps) and max(check) <= 1e-8
    assert steps[-1].iterations <= 9 and difference < 1.5e-10


SMALL_CASE = {"geometry": {"type": "AxisymmetricCell", "R": 1.0, "alpha": 2 / 3, "L": 20.0, "h_cell": 0.2,
                           "growth": 0.2},
              "material": {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0},
              "loading": {"volume_contraction": 0.55, "beta": 1.0}}


@pytest.mark.parametrize("solver, message", [
    ({"nested": True, "degree": 1}, r"\[solver\] nested = true needs degree = 2"),
    ({"nested": "yes"}, r"\[solver\] nested = 'yes': must be true or false"),
])
def test_a_case_refuses_nested_iteration_it_cannot_do(solver, message):
    """Nested iteration at degree 1 (nothing to nest: before, ``nested`` was
    ignored there) and a nested flag that is not a boolean are one sentence."""
    from fibrousx.case import Case, CaseError

    with pytest.raises(CaseError, match=message):
        Case.from_dict({**SMALL_CASE, "solver": solver})
    with pytest.raises(ValueError, match="needs degree 2"):
        CellProblem(AxisymmetricCell(L=5.0, h_cell=0.5, growth=0.5), MATERIAL, Contraction.from_volume(0.1, 0.0),
                    degree=1).solve(nested=True)


def test_a_nested_case_records_its_p1_and_p2_steps(tmp_path, spheroids):
    """`[solver] nested = true` (and the default, for this fibre law) runs the
    case by nested iteration: results.json says so under solver, its steps are the P1 ones (degree 1) then one P2
    solve at the full load, and the measures are those of the P2 load
    stepping (the same field to 1.5e-10: the reach X_t within 1e-6 R)."""
    import json

    import fibrousx.run
    from fibrousx.case import Case

    results = {}
    for nested in (False, True, None):  # None: the default, nested for this fibre law
        case = Case.from_dict({**SMALL_CASE, "name": f"n{nested}",
                               "solver": {} if nested is None else {"nested": nested}})
        fibrousx.run.run(case, tmp_path / str(nested), fields=False, quiet=True)
        results[nested] = json.loads((tmp_path / str(nested) / "results.json").read_text())
    nested = results[True]
    assert nested["status"] == "converged" and nested["solver"]["nested"] is True
    assert results[False]["solver"]["nested"] is False and results[None]["solver"]["nested"] is True
    assert [s["iterations"] for s in results[None]["steps"]] == [s["iterations"] for s in nested["steps"]]
    degrees = [s["degree"] for s in nested["steps"]]
    assert degrees[-1] is None and set(degrees[:-1]) == {1} and nested["steps"][-1]["load"] == 1.0
    assert [s["iterations"] for s in nested["steps"]] == [s.iterations for s in spheroids[True][0]]
    p1 = sum(s.iterations for s in spheroids[True][0] if s.degree == 1)
    assert nested["newton_iterations_by_degree"] == {"1": p1, "2": nested["newton_iterations"] - p1}
    assert results[False]["newton_iterations_by_degree"] == {"2": results[False]["newton_iterations"]}
    # a sweep reuses a result only for the same case: nested, when given, is part of it
    assert len({results[n]["case_hash"] for n in results}) == 3 and "nested" not in results[None]["case"]
    reach, reach0 = nested["measures"]["X_t_over_R"], results[False]["measures"]["X_t_over_R"]
    print(f"X_t/R nested {reach}, load stepping {reach0}")
    assert reach == pytest.approx(reach0, abs=1e-6)
