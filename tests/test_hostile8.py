"""A demanding user's probes of nested iteration (session 8): what a
nested solve that falls back says, and what it leaves behind."""

import logging

import numpy as np
import pytest
from mpi4py import MPI

from fibrousx.geometry import AxisymmetricCell
from fibrousx.loading import Contraction
from fibrousx.materials import FibrousWang
from fibrousx.problem import CellProblem
from fibrousx.solver import ConvergenceError, SolveResult

MATERIAL = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.04, m=30.0)


def small_problem(**kwargs):
    """The α = 2/3 spheroid at h = R/5, 55 % volume contraction (1454 P2 DOFs)."""
    geometry = AxisymmetricCell.spheroid(alpha=2 / 3, L=10.0, order=2, h_cell=0.2, growth=0.3)
    return CellProblem(geometry, MATERIAL, Contraction.from_volume(0.55, 1.0), **kwargs)


def fallback_warnings(caplog):
    return [r.getMessage() for r in caplog.records
            if r.levelno == logging.WARNING and r.getMessage().startswith("nested iteration:")]


@pytest.mark.mpi
def test_a_failed_p2_solve_says_that_load_stepping_restarts_at_p2(caplog):
    """The P2 solve at the full load made to fail once: the fallback to P2
    load stepping from load 0 is one warning on rank 0 naming the failed
    solve's reason and iterations (before: only the step's line "diverged
    …, cutting back", then load steps from 0 without a word)."""
    p = small_problem()
    solve, calls = p.solver.solve, []

    def failing_once():
        calls.append(1)
        return SolveResult(False, 7, "DIVERGED_MAX_IT") if len(calls) == 1 else solve()

    p.solver.solve = failing_once
    with caplog.at_level(logging.WARNING, logger="fibrousx"):
        steps = p.solve()
    p.solver.destroy()
    said = fallback_warnings(caplog)
    print(said)
    assert steps[-1].converged and [s.converged for s in steps if s.degree is None][0] is False
    if MPI.COMM_WORLD.rank == 0:
        assert len(said) == 1
        assert "P2 Newton solve at the full load from the P1 displacement failed (DIVERGED_MAX_IT after 7" in said[0]
        assert said[0].endswith("load stepping at degree 2 from load 0 instead")
    else:
        assert said == []


@pytest.mark.mpi
def test_a_failed_p1_stepping_says_so_before_p2_stepping(caplog):
    """``snes_type = ksponly`` on the fibrous law with ``nested = True``: the
    P1 load stepping fails (one linear solve per step does not pass the
    check), which is said on rank 0 with its reason before the P2 stepping
    runs (and fails alike: the run's error is the P2 one)."""
    p = small_problem(petsc_options={"snes_type": "ksponly"})
    with caplog.at_level(logging.WARNING, logger="fibrousx"), pytest.raises(ConvergenceError):
        p.solve(nested=True)
    p.solver.destroy()
    said = fallback_warnings(caplog)
    if MPI.COMM_WORLD.rank == 0:
        assert len(said) == 1 and said[0].startswith("nested iteration: the P1 load stepping failed (load stepping "
                                                     "stopped at load factor 0")
    else:
        assert said == []


@pytest.mark.mpi
def test_a_profile_whose_displacement_at_the_cell_is_zero_has_no_u_over_u0():
    """β = 1 (the whole contraction along the long axis): u_r at the
    equator is zero to round-off, so the r profile's u/u0 is None, not
    round-off over round-off (measured u0 = −6.1e-17 against max |u| =
    4.8e-2, tolerance 1e-8 of it; before: a list reaching |u/u0| = 1.3e16 on
    the α = 2/3 spheroid at h = R/10); the z profile's u/u0 starts at 1."""
    from fibrousx.case import Case
    from fibrousx.run import measure

    case = Case.from_dict({"geometry": {"type": "AxisymmetricCell", "R": 1.0, "alpha": 2 / 3, "L": 10.0,
                                        "h_cell": 0.2, "growth": 0.3},
                           "material": {"type": "NeoHookean", "E_b": 1.0, "nu": 0.3},
                           "loading": {"volume_contraction": 0.3, "beta": 1.0}})
    p = CellProblem(case.geometry, case.material, case.contraction, degree=case.degree, boundaries=case.boundaries)
    p.solve()
    m = measure(case, p)
    p.solver.destroy()
    u_r = m["profile_r"]["u"]
    print(f"u_r at the cell {u_r[0]:.2e}, largest {max(abs(u) for u in u_r):.2e}")
    assert m["profile_r"]["u_over_u0"] is None
    assert m["profile_z"]["u_over_u0"][0] == 1.0


def test_a_nested_run_says_when_the_p2_solve_starts_and_what_follows_its_failure(tmp_path, caplog):
    """`fibrousx run` of a nested case: after the last P1 step, one line
    announces the P2 solve at the full load with its DOFs (on a large mesh
    the longest silent stretch of the run); that solve failing
    (``snes_max_it = 7``: it needs 8 iterations here) is not "cutting back"
    but the fallback's warning; a cut-back step says so after its
    iterations (before: "diverged (…), cutting back in 7 Newton
    iterations")."""
    from fibrousx.case import Case
    from fibrousx.run import run

    case = Case.from_dict({"geometry": {"type": "AxisymmetricCell", "R": 1.0, "alpha": 2 / 3, "L": 10.0,
                                        "h_cell": 0.1, "growth": 0.3},
                           "material": {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0,
                                        "lambda_c": 1.04, "m": 30.0},
                           "loading": {"volume_contraction": 0.55, "beta": 1.0},
                           "solver": {"petsc": {"snes_max_it": 7}}})
    with caplog.at_level(logging.INFO, logger="fibrousx"):
        results = run(case, tmp_path / "out", fields=False)
    lines = [r.getMessage() for r in caplog.records]
    announced = [i for i, line in enumerate(lines) if line.startswith(f"[{case.name}] P2 Newton solve at the full")]
    nested = next(i for i, s in enumerate(results["steps"]) if s["degree"] is None)
    print("\n".join(lines[announced[0] - 1:announced[0] + 3]))
    assert results["status"] == "converged" and not results["steps"][nested]["converged"]
    assert len(announced) == 1 and lines[announced[0]].endswith(f"({results['dofs']} dofs)")
    assert "P1 load  1.000" in lines[announced[0] - 1] and "converged" in lines[announced[0] - 1]
    failed_p2, fallback = lines[announced[0] + 1], lines[announced[0] + 2]
    assert "load  1.000 (increment 1): diverged (SNES reason DIVERGED_MAX_IT) in 7 Newton" in failed_p2
    assert "cutting back" not in failed_p2 and fallback.startswith("nested iteration: the P2 Newton solve")
    cut = [line for line in lines if "diverged" in line and line is not failed_p2]
    assert cut and all(line.endswith("; cutting back") for line in cut)


def test_a_sensing_distance_from_a_round_off_u0_is_undefined():
    """u0 at 7.4e-11 of the profile's largest |u| (measured on the β = 1
    equator of an 11 k-DOF octant by P2 load stepping; by nested iteration
    the same case gave 2.0e-13): zero to the convergence check's 1e-8, so
    X_c along that line is None whichever solve ran (before, with a bound
    of 1e-12: "> 5R" after load stepping, None after nested iteration);
    u0 at 1e-6 of it is a displacement (here u/u0 stays above 0.1 to the
    end: X_c is the bound "> 5")."""
    from fibrousx.measures import sensing_distance

    X = np.linspace(1.0, 5.0, 41)
    u = 0.05 * np.exp(-(X - 1.0))  # decaying to 0.05 e^-4 at X = 5; with u0 replaced, u/u0 stays above 0.1
    u[0] = 7.4e-11 * 0.05
    assert sensing_distance(X, u) is None
    u[0] = 1e-6 * 0.05
    assert sensing_distance(X, u) == {"bound": ">", "value": 5.0}
