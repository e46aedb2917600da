"""Converged means converged (issue 10, section 2).

The solver's own check refuses what SNES calls converged when it is not
(a single linear solve of a nonlinear problem, a loose absolute tolerance),
and the results do not depend on the units of the moduli or the lengths,
because the problem is solved in units of E_b and R.  One small
axisymmetric case (a spherical fibrous cell in a box, P1, 17 Newton
iterations), one compiled form set: the material parameters are Constants,
the geometries differ only in their unit.
"""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from fibrousx import meshing
from fibrousx.case import Case
from fibrousx.run import run
from fibrousx.solver import RESIDUAL_TOLERANCE, UPDATE_TOLERANCE, take_petsc_options

pytestmark = pytest.mark.mpi  # 11 s under mpirun -n 2


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A folder shared by the ranks, holding the mesh cache and the runs."""
    comm = MPI.COMM_WORLD
    path = comm.bcast(str(tmp_path_factory.mktemp("convergence")) if comm.rank == 0 else None, root=0)
    cache, meshing.CACHE = meshing.CACHE, meshing.Path(path) / "meshes"
    yield meshing.Path(path)
    meshing.CACHE = cache


def sphere(R=1.0, E_b=1.0, petsc=None, **solver):
    """A spherical cell (F(X) is measured for spheres) contracting by 20 %
    in a box of 6 R."""
    return Case.from_dict({
        "geometry": {"type": "AxisymmetricCell", "R": R, "alpha": 0.0, "L": 6.0 * R, "h_cell": 0.25 * R,
                     "growth": 0.5, "h_max": 2.0 * R},
        "material": {"type": "FibrousWang", "E_b": E_b, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0},
        "loading": {"strain": 0.2},
        "solver": {"degree": 1, "petsc": petsc or {}, **solver},
    }, name="sphere")


def solve(folder, case, name):
    return run(case, folder / name, quiet=True, fields=False)


#: Two attempts (increments 0.5 and 0.25), then load stepping gives up.
TWO_ATTEMPTS = {"initial_increment": 0.5, "min_increment": 0.25}


def failed_naming(results, *criteria):
    """Failed, no measures, and the error names the criteria and states both
    ratios with their tolerances."""
    error = results.get("error", "")
    return (results["status"] == "failed" and "measures" not in results
            and f"{' and '.join(criteria)} check" in error
            and f"of the reaction (tolerance {RESIDUAL_TOLERANCE:g})" in error
            and f"of the displacement (tolerance {UPDATE_TOLERANCE:g})" in error)


def test_a_linear_solve_of_a_nonlinear_problem_is_not_converged(folder):
    """ksponly makes one Newton step and SNES calls it converged (before the
    check: u/u0 wrong by 0.21, X_t/R 3.34 for 4.18).  The free residual after
    it is 0.84 and 0.92 of the reaction at the two loads (measured), so both
    steps are refused and load stepping fails, naming the criterion."""
    results = solve(folder, sphere(petsc={"snes_type": "ksponly"}, **TWO_ATTEMPTS), "ksponly")
    assert failed_naming(results, "residual", "update"), results.get("error")
    assert [s["reason"] for s in results["steps"]] == ["REFUSED_RESIDUAL"] * 2
    assert min(s["residual"] for s in results["steps"]) > 0.3  # measured 0.84, 0.92


@pytest.mark.parametrize("where", ["case", "command line"])
def test_a_loose_absolute_tolerance_is_not_converged(folder, where):
    """snes_atol = 1e3 (in units of E_b R²) stops SNES before its first
    iteration (before the check: "converged"), at the state the load
    stepping starts from: the linearised state of the step control on the
    largest stretch (one Newton step from u = 0).  Its free residual is 0.92
    of the reaction and its next Newton correction 0.10 of the displacement
    (measured; asserted > 0.03): refused, from the case file and the
    command line."""
    petsc = {"snes_atol": 1e3} if where == "case" else {}
    if where == "command line":
        assert take_petsc_options(["-fibrousx_snes_atol", "1e3"]) == []
    try:
        results = solve(folder, sphere(petsc=petsc, **TWO_ATTEMPTS), "atol")
    finally:
        PETSc.Options().delValue("fibrousx_snes_atol")
    assert failed_naming(results, "residual", "update"), results.get("error")
    assert all(s["iterations"] == 1 and s["update"] > 0.03 for s in results["steps"])


@pytest.fixture(scope="module")
def reference(folder):
    results = solve(folder, sphere(), "reference")
    assert results["status"] == "converged"
    return results


def profile(results, name="z"):
    p = results["measures"][f"profile_{name}"]
    return np.asarray(p["X_over_R"]), np.asarray(p["u_over_u0"]), np.asarray(p["u"])


def relative_difference(a, b):
    return np.abs(np.asarray(a) - b).max() / np.abs(b).max()


def test_converged_steps_pass_the_check_with_a_margin(reference):
    """The accepted steps of the reference case: free residual ≤ 2.0e-9 of
    the reaction, next Newton correction ≤ 1.5e-10 of u (measured, the last
    of the step control's 3 steps, which SNES's convergence test, the
    check's criterion, ends one iteration before SNES's old relative and
    absolute tests: 6 for 7; 7.4e-10 and 4.3e-11 before), below the
    tolerances (1e-8)."""
    steps = reference["steps"]
    assert steps and all(s["converged"] for s in steps)
    assert max(s["residual"] for s in steps) < 6e-9  # measured 2.0e-9
    assert max(s["update"] for s in steps) < 4.5e-10  # measured 1.5e-10


@pytest.mark.parametrize("E_b", [1e-12, 1e-6, 1e6, 1e12])
def test_results_do_not_depend_on_the_modulus_unit(folder, reference, E_b):
    """E_b from 1e-12 to 1e12: the same Newton history, u/u0, X_c and X_t,
    and F0 in proportion to E_b, to round-off.  Before the problem was
    nondimensional, E_b = 1e-12 met PETSc's absolute tolerance early and
    "converged" in 4 iterations to u/u0 wrong by 0.087 and X_t/R = 3.72
    for 4.18."""
    results = solve(folder, sphere(E_b=E_b), f"E_b={E_b:g}")
    assert results["status"] == "converged"
    assert [s["iterations"] for s in results["steps"]] == [s["iterations"] for s in reference["steps"]]
    m, ref = results["measures"], reference["measures"]
    assert relative_difference(profile(results)[2], profile(reference)[2]) < 3e-15  # measured ≤ 9.4e-16
    assert m["aligned_cells"] == ref["aligned_cells"]
    assert m["X_t_over_R"] == pytest.approx(ref["X_t_over_R"], rel=1e-15)  # measured 0
    assert m["X_c_over_R"] == pytest.approx(ref["X_c_over_R"], rel=2e-15)  # measured ≤ 5.6e-16
    F0 = m["force_profile"]["F0"] / E_b
    assert F0 == pytest.approx(ref["force_profile"]["F0"], rel=1e-13)  # measured ≤ 2.8e-14


@pytest.mark.parametrize("R", [1e-5, 1e-3, 1e3])
def test_results_do_not_depend_on_the_length_unit(folder, reference, R):
    """Every length times R: the same X/R, u/u0, X_c and X_t, u in
    proportion to R and F0 to R², to round-off.  Before, R = 1e-5 failed in
    gmsh (OpenCASCADE's bounding boxes are loose by 1e-7 absolute) and
    R = 1e-3 differed by 1.5e-10 in u/u0 and 7.8e-10 in F0."""
    results = solve(folder, sphere(R=R), f"R={R:g}")
    assert results["status"] == "converged"
    m, ref = results["measures"], reference["measures"]
    (X, u_over_u0, u), (X_ref, u_over_u0_ref, u_ref) = profile(results), profile(reference)
    assert relative_difference(X, X_ref) < 1e-15  # measured 3.0e-16
    assert relative_difference(u_over_u0, u_over_u0_ref) < 4e-15  # measured ≤ 1.2e-15
    assert relative_difference(u / R, u_ref) < 4e-15  # measured ≤ 1.2e-15
    assert m["aligned_cells"] == ref["aligned_cells"]
    assert m["X_t_over_R"] == pytest.approx(ref["X_t_over_R"], rel=1e-15)  # measured ≤ 2.2e-16
    assert m["X_c_over_R"] == pytest.approx(ref["X_c_over_R"], rel=2e-15)  # measured ≤ 6.7e-16
    F0 = m["force_profile"]["F0"] / R**2
    assert F0 == pytest.approx(ref["force_profile"]["F0"], rel=1e-13)  # measured ≤ 2.8e-14
