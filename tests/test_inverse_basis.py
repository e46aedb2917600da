"""The field control in a Laplace–Beltrami surface basis
(fibrousx.inverse.surface_basis): the modes diagonalise the Tikhonov term
and are mass-orthonormal, the reduced Jacobian against finite differences,
the modal fit against the full field's at the same α, 2 ranks equal 1, the
command line end to end with its truncation check, bad options.

The spheroid of tests/test_inverse_field.py (α = 0.4, axisymmetric,
fibrous gel; data from a finer, different mesh, 1 % noise with σ given).
"""

import numpy as np
import pytest
from mpi4py import MPI
from test_inverse import TRUTH, case, shell
from test_inverse_field import data, invert, surface_error  # noqa: F401 (data: a fixture)
from test_inverse_gn import ALPHA, noisy_beads, refused, smooth


@pytest.mark.mpi
def test_modes_are_mass_orthonormal_and_diagonalise_the_regulariser():
    """Φᵀ M Φ = I, and the assembled regulariser ½∫_Γ|∇_Γ m|² at m = Φ c is
    ½ Σ μ_j c_j² for random c (so α means what it does for the full field);
    the default rule keeps the modes of wavelength ≥ the bead spacing."""
    from fibrousx.inverse.field import Controls, FieldModel
    from fibrousx.inverse.surface_basis import SurfaceBasis

    model = FieldModel(case(), shell(200))
    controls = Controls(model)
    basis = SurfaceBasis(model, controls)
    phi, mu = basis.select(doubled=True)
    gram = phi.T @ np.array([basis.mass_times(phi[:, j]) for j in range(phi.shape[1])]).T
    c = np.random.default_rng(0).standard_normal(len(mu))
    reg = model.regularisation(basis.field(c, doubled=True))
    print("modes", basis.per_component, basis.spacing, mu, np.abs(gram - np.eye(len(mu))).max(),
          reg / (0.5 * np.sum(mu * c * c)) - 1)
    assert np.abs(gram - np.eye(len(mu))).max() < 1e-12  # measured 1.2e-15 (1 and 2 ranks), tolerance 1e-12
    assert reg == pytest.approx(0.5 * np.sum(mu * c * c), rel=1e-12)  # measured 4e-16, tolerance 1e-12
    K = basis.per_component[0]
    _, first = basis.select()
    assert 2 * np.pi / np.sqrt(first[K - 1]) >= basis.spacing > 2 * np.pi / np.sqrt(mu[K])
    model.destroy()


def test_large_surfaces_take_the_lowest_modes_by_arpack(monkeypatch):
    """Beyond DENSE_LIMIT control DOFs per component the lowest modes come
    from ARPACK (shift-invert): the same K per component, the same
    eigenvalues and the same modes (up to sign) as the dense solution, and
    M-orthonormal (measured: eigenvalues to 3.3e-15 of the largest, modes
    to 1.3e-14, Φᵀ M Φ to 8.9e-16; tolerances 1e-9, 1e-7, 1e-12: ARPACK's
    own tolerance is machine precision), with the default rule and with
    --modes."""
    from fibrousx.inverse import surface_basis
    from fibrousx.inverse.field import Controls, FieldModel

    model = FieldModel(case(), shell(200))
    controls = Controls(model)
    for modes in (None, 4):
        dense = surface_basis.SurfaceBasis(model, controls, modes)
        with monkeypatch.context() as m:
            m.setattr(surface_basis, "DENSE_LIMIT", 10)
            sparse = surface_basis.SurfaceBasis(model, controls, modes)
        assert sparse.per_component == dense.per_component
        (phi, mu), (phi0, mu0) = sparse.select(doubled=True), dense.select(doubled=True)
        gram = phi.T @ np.array([sparse.mass_times(phi[:, j]) for j in range(phi.shape[1])]).T
        signs = np.sign(np.sum(phi * phi0, axis=0))
        print(modes, sparse.per_component, np.abs(mu - mu0).max() / mu0.max(),
              np.abs(phi * signs - phi0).max() / np.abs(phi0).max(), np.abs(gram - np.eye(len(mu))).max())
        assert np.abs(mu - mu0).max() < 1e-9 * mu0.max()
        assert np.abs(phi * signs - phi0).max() < 1e-7 * np.abs(phi0).max()
        assert np.abs(gram - np.eye(len(mu))).max() < 1e-12
    model.destroy()


@pytest.mark.mpi
def test_reduced_jacobian_against_finite_differences():
    """|F(x + h p) − F(x) − h J p| falls as h² (F the modal residual vector
    of the bead misfit and the Tikhonov term, J its Jacobian by one tangent
    solve per mode, with the drift), on 1 and 2 ranks."""
    from fibrousx.inverse.field import Controls, FieldModel
    from fibrousx.inverse.surface_basis import ModalMisfit, SurfaceBasis, direct_solver

    x = shell(200)
    model = FieldModel(case(), x, alpha=ALPHA)
    basis = SurfaceBasis(model, Controls(model))
    u = model.predicted(model.affine(model.case.contraction) + smooth(
        model, lambda X: np.array([0.03 * np.sin(3 * X[1]) + 0.01, 0.02 * np.cos(2 * X[0])])), [0.01, -0.02, 0.015])
    beads = noisy_beads(x, u)
    misfit = ModalMisfit(model, beads, basis, None, None)
    model.linear_solver = direct_solver(model)
    x0 = misfit.x0
    F0 = misfit.residuals(x0)
    u0 = model.problem.u.x.array.copy()
    J = misfit.jacobian(x0)
    p = np.random.default_rng(1).standard_normal(len(x0)) * 0.05
    rest = [np.linalg.norm(misfit.residuals(x0 + h * p) - F0 - h * J @ p) for h in 0.25 * 0.5 ** np.arange(4)]
    rates = np.log2(np.array(rest[:-1]) / rest[1:])
    print("taylor", rest, rates)
    assert rates.min() > 1.9  # measured 1.99–2.00
    # least_squares may end on rejected trials: the accepted point's state is
    # kept after four other evaluations (a KeyError before)
    misfit.at(x0)
    assert np.array_equal(model.problem.u.x.array, u0)
    model.linear_solver.destroy()
    model.destroy()


def test_modal_fit_against_the_full_field_fit(data):  # noqa: F811
    """At the same α (700) the modal fit (the default K: 4 + 3 modes)
    reaches the full field's minimiser (Gauss–Newton over all 48 control
    DOFs) to within the truncation: m within 1.1 % (relative L²(Γ)), J
    within 0.1 %, in a fraction of the forward solves; 2K modes close half
    of the gap or more."""
    from fibrousx.inverse.field import Controls, FieldModel
    from fibrousx.inverse.gauss_newton import fit_gauss_newton
    from fibrousx.inverse.surface_basis import SurfaceBasis, fit_modal

    x, u = data
    beads = noisy_beads(x, u)
    model = FieldModel(case(), x, alpha=ALPHA)
    controls = Controls(model)
    basis = SurfaceBasis(model, controls)
    full = fit_gauss_newton(model, beads, controls=controls)
    before = dict(model.counts)
    fits = [fit_modal(model, beads, basis=basis, doubled=d) for d in (False, True)]
    cost = {k: v - before.get(k, 0) for k, v in fits[-1]["counts"].items()}
    m_full = controls.gather(full["m"])

    def l2(a):
        return np.sqrt(a @ basis.mass_times(a))

    diff = [l2(controls.gather(f["m"]) - m_full) / l2(m_full) for f in fits]
    J = [f["data"] + ALPHA * f["regularisation"] for f in (full, *fits)]
    print("modal", diff, J, [f["iterations"] for f in fits], full["iterations"], full["counts"], cost)
    # measured 3.7e-3 (7 modes; the full field's Gauss–Newton minimiser), tolerance 1.1e-2
    assert diff[0] < 0.011 and diff[1] < 0.5 * diff[0]
    assert J[0] <= J[1] < (1 + 1e-3) * J[0] and J[0] <= J[2] <= J[1] * (1 + 1e-9)  # measured 3.4e-4
    model.destroy()


@pytest.mark.mpi
def test_modal_fit_two_ranks_equal_one(data):  # noqa: F811
    """The modal fit (α fixed) on all ranks equals the serial fit on each
    rank's own copy of the mesh: the eigenproblem on rank 0, one global
    vector of amplitudes."""
    from fibrousx.inverse.field import Controls, FieldModel
    from fibrousx.inverse.surface_basis import SurfaceBasis, fit_modal

    x, u = data
    beads = noisy_beads(x, u)
    out = []
    for comm in (MPI.COMM_SELF, MPI.COMM_WORLD):
        model = FieldModel(case(), x, alpha=ALPHA, comm=comm)
        controls = Controls(model)
        res = fit_modal(model, beads, basis=SurfaceBasis(model, controls))
        order = np.lexsort(controls.coordinates().T[::-1])
        out.append((controls.gather(res["m"])[order], res["drift"], res["data"]))
        model.destroy()
    (m1, d1, j1), (m2, d2, j2) = out
    print("mpi", np.abs(m1 - m2).max() / np.abs(m1).max(), np.abs(d1 - d2).max(), abs(j1 - j2) / j1)
    assert np.abs(m1 - m2).max() < 1e-8 * np.abs(m1).max()  # measured ≤ 1e-10 (1 rank: 0), tolerance 1e-8
    assert np.abs(d1 - d2).max() < 1e-10 and abs(j1 - j2) < 1e-9 * j1


def test_command_line_with_the_basis(data, tmp_path):  # noqa: F811
    """``--basis laplace-beltrami`` (the default): the discrepancy principle (τ = 1 +
    2√(2/N)) by the modal fit; the surface displacement within the issue's
    10 %, the drift recovered; results.json holds the basis (modes, rule)
    and its truncation check (2K modes at the chosen α)."""
    x, u = data
    sigma = 0.01 * np.abs(u).max()
    noisy = u + sigma * np.random.default_rng(2).standard_normal(u.shape)
    code, res = invert(tmp_path, x, noisy, "--basis", "laplace-beltrami", sigma=sigma)
    assert code == 0, res
    error = surface_error(res)
    basis = res["basis"]
    print("basis", res["alpha"]["criterion"], res["chi2"] / u.size, error, res["drift"], basis,
          res["cost_in_forward_solves"])
    tau = 1 + 2 * np.sqrt(2 / u.size)
    assert "discrepancy principle" in res["alpha"]["criterion"] and res["alpha"]["tau"] == pytest.approx(tau)
    assert abs(res["chi2"] / (tau * u.size) - 1) < 0.02
    assert error < 0.10  # measured 0.055 (τ = 1.115 over-smooths: L-BFGS-B at τ = 1 had 0.022), the 0.10
    drift_error = np.abs(np.array([res["drift"][k] for k in ("t_x", "t_y", "t_z")]) - TRUTH[2:]).max()
    assert drift_error < 1.5e-4  # measured 5.0e-5 R, tolerance 1.5e-4
    assert basis["modes"] == 7 and basis["truncation"]["modes"] == 14
    assert basis["truncation"]["relative_change_m"] < 6e-3  # measured 2.1e-3, tolerance 6e-3
    # measured 2.96 Jacobian assemblies and 7.3 linear solves of forward solves from rest for 3 weights (17
    # iterations; the full field's Gauss–Newton 3.8 and 37), tolerances 9 and 22
    assert res["cost_in_forward_solves"]["jacobian_assemblies"] < 9
    assert res["cost_in_forward_solves"]["linear_solves"] < 22


@pytest.mark.parametrize("flags, message", [
    (["--control", "field", "--basis", "fourier"], "--basis fourier: choose from none, laplace-beltrami"),
    (["--control", "field", "--basis", "laplace-beltrami", "--modes", "0"], "--modes 0: give a whole number ≥ 1"),
    (["--control", "field", "--basis", "none", "--modes", "5"], "--modes 5: the modes belong to a surface basis"),
    (["--control", "field", "--method", "lbfgs", "--modes", "5"], "--modes 5: the modes belong to a surface basis"),
    (["--control", "field", "--basis", "laplace-beltrami", "--method", "lbfgs"],
     "--method lbfgs: a surface basis is fitted by Gauss–Newton"),
    (["--basis", "laplace-beltrami"], "--basis belongs to the field control: add --control field"),
    (["--modes", "4"], "--modes belongs to the field control"),
])
def test_bad_basis_options_are_one_sentence_before_any_solve(tmp_path, capsys, flags, message):
    refused(tmp_path, capsys, flags, message)


def test_bead_spacing_in_a_volume_a_plane_and_on_a_line():
    """(V/N)^(1/3) for beads filling a volume, (A/N)^(1/2) for beads in one
    plane (a slice; its hull has no volume), refused on a line."""
    from fibrousx.inverse.model import InverseError
    from fibrousx.inverse.surface_basis import bead_spacing

    g = np.arange(5.0)
    cube = np.stack(np.meshgrid(g, g, g), axis=-1).reshape(-1, 3)
    assert bead_spacing(cube) == pytest.approx((64 / 125) ** (1 / 3), rel=1e-12)
    square = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    plane = np.column_stack([square @ np.array([[0.6, 0.8], [-0.8, 0.6]]), np.full(25, 2.0)])  # rotated in z = 2
    assert bead_spacing(plane) == pytest.approx((16 / 25) ** 0.5, rel=1e-12)
    with pytest.raises(InverseError, match="the beads lie on a line"):
        bead_spacing(np.outer(g, [1.0, 2.0, 3.0]))
