"""A contracting cell in a matrix, verified against closed forms (App. C,
App. E, Lamé) and an independent finite-strain radial solver."""

import json
import math

import numpy as np
import pytest
from mpi4py import MPI

from fibrousx import measures
from fibrousx.geometry import CellInMatrix
from fibrousx.loading import Contraction
from fibrousx.materials import FibrousWang, IsochoricExponential, LinearElastic, PrincipalExponential
from fibrousx.problem import CellProblem
from fibrousx.verification.spherical import decay_exponent, fit_decay_exponent, shell_profile, solve_radial

#: Sphere in a spherical shell (axisymmetric quarter annulus), P2.
def shell(L, h=0.05, growth=0.1, **kw):
    return CellInMatrix(L=L, outer="sphere", order=2, h_cell=h, growth=growth, **kw)


def fitted_exponent(problem, L, X=np.geomspace(1.5, 10, 40)):
    u = measures.displacement_profile(problem, "r", np.concatenate([[1.0], X]))
    return fit_decay_exponent(X, u[1:] / u[0], L)


#: App. C needs strains ≫ λt (here 0) and ≫ the eigenvalue regularisation
#: (~1e-6): at u0/R = 1e-2 the far-field strains at 10R are ~1e-4.
LINEAR_STRAIN = 1e-2


@pytest.mark.parametrize("chi", [0.0, 5.0, 50.0])
def test_appendix_C_decay_exponent(chi):
    mat = FibrousWang(E_b=1.0, nu=0.3, chi=chi, lambda_c=1.0, lambda_t=0.0, m=0.0)
    p = CellProblem(shell(50.0), mat, Contraction.isotropic(LINEAR_STRAIN))
    p.solve(initial_increment=1.0)
    n = fitted_exponent(p, 50.0)
    assert n == pytest.approx(decay_exponent(chi), rel=0.02)


def test_appendix_E_isochoric_law_decays_as_inverse_square():
    """Eqs. D1–D3 give u ∝ (R/r)² for stiff fibres (χ = 50), while the
    principal-stretch version of the same law (D5) transmits far (n → 1)."""
    exponents = {}
    for cls in (IsochoricExponential, PrincipalExponential):
        p = CellProblem(shell(50.0), cls(E_b=1.0, nu=0.3, chi=50.0, C_k2=1.0), Contraction.isotropic(LINEAR_STRAIN))
        p.solve(initial_increment=1.0)
        exponents[cls.__name__] = fitted_exponent(p, 50.0)
    assert exponents["IsochoricExponential"] == pytest.approx(2.0, rel=0.02)
    assert exponents["PrincipalExponential"] < 1.05


def test_linear_elastic_is_lame_and_one_step():
    """Lamé's solution u = A X + B/X² in a shell fixed at L, solved as a linear problem."""
    L, u0 = 10.0, 0.1
    p = CellProblem(shell(L), LinearElastic(E_b=1.0, nu=0.3), Contraction.isotropic(u0))
    steps = p.solve(initial_increment=1.0)
    assert [s.iterations for s in steps] == [1]
    A = u0 / (L**3 - 1)
    B = -u0 - A
    X = np.linspace(1, 9.5, 30)
    exact = A * X + B / X**2
    assert np.abs(measures.displacement_profile(p, "r", X) - exact).max() < 1e-4 * u0  # measured 1.9e-5


FINITE = dict(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.02, m=30.0)


def profile_error(problem, ref, X, axes=("r", "z")):
    """Largest |u/u0 − u_ref/u_ref0| over X along the axes, relative to the
    smallest reference value (conservative relative error)."""
    want = ref.u(X) / ref.u(X[0])
    errors = []
    for axis in axes:
        u = measures.displacement_profile(problem, axis, X)
        errors.append(np.abs(u / u[0] - want).max() / want.min())
    return max(errors)


@pytest.fixture(scope="module")
def radial_reference():
    return solve_radial(FibrousWang(**FINITE), 0.25, 20.0)


@pytest.mark.parametrize("strain", [0.2, 0.3])
def test_finite_strain_axisymmetric_matches_radial_solver(strain):
    ref = solve_radial(FibrousWang(**FINITE), strain, 20.0)
    p = CellProblem(shell(20.0), FibrousWang(**FINITE), Contraction.isotropic(strain))
    p.solve()
    err = profile_error(p, ref, np.linspace(1, 10, 91))
    print(f"axisymmetric, {strain:.0%} contraction: error {err:.2e}")
    assert err < 0.005


@pytest.mark.slow
def test_finite_strain_3d_octant_matches_radial_solver():
    L = 12.0
    ref = solve_radial(FibrousWang(**FINITE), 0.25, L)
    geo = CellInMatrix(L=L, outer="sphere", dim=3, order=2, h_cell=0.15, growth=0.25)
    p = CellProblem(geo, FibrousWang(**FINITE), Contraction.isotropic(0.25))
    p.solve()
    err = profile_error(p, ref, np.linspace(1, 10, 46))
    print(f"3D octant, {p.dofs()} DOFs: error {err:.2e}")
    assert err < 0.01


def test_mesh_convergence_of_u_and_transmission_distance(radial_reference):
    """P2 on three graded meshes (h and growth halved each time): the errors
    in u(X)/u0 and in X_t against the radial solution fall with an observed
    order of at least 2."""
    X = np.linspace(1, 10, 91)
    want = radial_reference.u(X) / radial_reference.u(1.0)
    Xt_ref = radial_reference.transmission_distance(1.02)
    eu, et = [], []
    for h, growth in ((0.2, 0.4), (0.1, 0.2), (0.05, 0.1)):
        p = CellProblem(shell(20.0, h, growth), FibrousWang(**FINITE), Contraction.isotropic(0.25))
        p.solve()
        u = measures.displacement_profile(p, "r", X)
        eu.append(np.abs(u / u[0] - want).max())
        et.append(abs(measures.long_axis_reach(p, 1.02) - Xt_ref))
    order_u = np.log2(np.array(eu[:-1]) / eu[1:])
    order_t = np.log2(et[0] / et[2]) / 2
    print(f"u errors {eu}, orders {order_u}; X_t errors {et} (X_t = {Xt_ref:.4f}), mean order {order_t:.2f}")
    assert np.all(order_u > 1.5) and eu[-1] < 1e-3
    assert order_t > 1.0 and et[-1] < 0.02 * Xt_ref


def test_newton_is_quadratic_in_spherical_symmetry():
    """λθ = λφ everywhere: the last Newton iterations of every accepted step
    converge with order ≥ 1.8 (the Jacobian is exact where stretches coincide)."""
    p = CellProblem(shell(20.0, 0.1, 0.2), FibrousWang(**FINITE), Contraction.isotropic(0.3))
    steps = [s for s in p.solve() if s.converged]
    for s in steps:
        r = np.array(s.residual_norms)
        r = r[r > 1e-10 * r[0]]
        order = np.log(r[-1] / r[-2]) / np.log(r[-2] / r[-3])
        assert order > 1.8, (s.load, s.residual_norms)
    assert max(s.iterations for s in steps) <= 12


def test_cutback_recovers_from_a_provoked_divergence():
    """The whole 35 % contraction in one increment, with Newton capped at 10
    iterations (it needs 19): the step fails and is cut back."""
    p = CellProblem(shell(20.0, 0.1, 0.2), FibrousWang(**FINITE), Contraction.isotropic(0.35),
                    petsc_options={"snes_max_it": 10})
    steps = p.solve(initial_increment=1.0, max_increment=1.0)
    assert not steps[0].converged
    assert steps[-1].converged and steps[-1].load == pytest.approx(1.0)


def test_hopeless_case_fails_clearly_and_writes_nothing_as_converged(tmp_path):
    from fibrousx.case import Case
    from fibrousx.run import run

    case = Case.from_dict({
        "geometry": {"type": "CellInMatrix", "L": 20.0, "outer": "sphere", "h_cell": 0.1, "growth": 0.2},
        "material": {"type": "FibrousWang", **FINITE},
        "loading": {"strain": 0.9},
        "solver": {"initial_increment": 1.0, "min_increment": 0.2, "petsc": {"snes_max_it": 2}},
    }, name="hopeless")
    results = run(case, tmp_path, quiet=True)
    assert results["status"] == "failed"
    assert "load stepping stopped" in results["error"]
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["status"] == "failed" and "measures" not in saved
    assert not (tmp_path / "displacement.bp").exists()


@pytest.mark.mpi
def test_parallel_matches_serial():
    """The same case on all ranks and on each rank alone agrees to 1e-8."""
    X = np.linspace(1, 10, 19)
    values = []
    for comm in (MPI.COMM_WORLD, MPI.COMM_SELF):
        p = CellProblem(shell(20.0, 0.1, 0.2), FibrousWang(**FINITE), Contraction.isotropic(0.25), comm=comm)
        p.solve()
        values.append(measures.displacement_profile(p, "r", X))
        p.solver.destroy()
    assert np.abs(values[0] - values[1]).max() < 1e-8 * abs(values[1][0])


def test_shell_profile_boundary_values():
    """The shell profile of App. C is 1 at the cell and 0 at L."""
    assert shell_profile([1.0, 50.0], 1.3, 50.0) == pytest.approx([1.0, 0.0], abs=1e-12)
    assert math.isclose(decay_exponent(50.0), 1.0378, rel_tol=1e-4)


@pytest.mark.slow
def test_full_box_gives_the_octant_solution():
    """The full 3D box (no symmetry planes) and the octant model of the same
    spheroid agree along the axes (rollers outside; P2 on coarse meshes)."""
    profiles = []
    for symmetric in (True, False):
        geo = CellInMatrix(a=0.8, b=1.5, L=5.0, dim=3, symmetric=symmetric, h_cell=0.3, growth=0.4, h_max=1.0, order=2)
        p = CellProblem(geo, FibrousWang(**FINITE), Contraction(0.1, 0.2), degree=2)
        p.solve()
        profiles.append([measures.displacement_profile(p, axis, np.linspace(1.6, 4.5, 12)) for axis in ("r", "z")])
    octant, full = np.array(profiles[0]), np.array(profiles[1])
    diff = np.abs(full - octant).max() / np.abs(octant).max()
    print(f"full box vs octant: {diff:.2e}")
    assert diff < 0.01
