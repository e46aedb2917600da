"""Gauss–Newton for the field control (fibrousx.inverse.gauss_newton): the
Hessian-vector product against finite differences of the gradient, the
same minimiser as L-BFGS-B at a fraction of its PDE work, 2 ranks equal 1,
the ``--method`` option.

The spheroid of tests/test_inverse_field.py (α = 0.4, axisymmetric,
fibrous gel; data from a finer, different mesh, 1 % noise with σ given).
"""

import numpy as np
import pytest
from mpi4py import MPI
from test_inverse import case, shell
from test_inverse_field import TOML, bead_file, data  # noqa: F401 (data: the fine mesh's beads, a fixture)

#: The fixed weight of the comparisons (with σ given; χ²/N ≈ 1.0 near it).
ALPHA = 700.0


def noisy_beads(x, u, seed=4):
    from fibrousx.inverse.beads import Beads

    sigma = 0.01 * np.abs(u).max()
    noisy = u + sigma * np.random.default_rng(seed).standard_normal(u.shape)
    return Beads(x, noisy, np.full(u.shape, sigma), np.arange(len(x)), "R")


def smooth(model, values):
    import dolfinx.fem

    f = dolfinx.fem.Function(model.problem.V)
    f.interpolate(values)
    return np.where(model.control, f.x.array, 0.0)


@pytest.mark.mpi
def test_hessian_product_against_finite_differences_of_the_gradient():
    """At zero residual (the beads are the model's own prediction at (m, t))
    the Gauss–Newton Hessian is the Hessian: |g(z + h p) − g(z) − h H p|
    falls as h², for a smooth p in m and the drift; the tangent-linear and
    adjoint solves are each other's transpose (⟨J v, y⟩ = ⟨v, Jᵀ y⟩)."""
    from fibrousx.inverse.beads import Beads
    from fibrousx.inverse.field import FieldModel, ScaledMisfit
    from fibrousx.inverse.gauss_newton import GaussNewton
    from fibrousx.sampling import inner

    x = shell(200)
    model = FieldModel(case(), x, alpha=0.1)
    m = model.affine(model.case.contraction) + smooth(
        model, lambda X: np.array([0.03 * np.sin(3 * X[1]) + 0.01, 0.02 * np.cos(2 * X[0])]))
    drift = np.array([0.01, -0.02, 0.015])
    u = model.predicted(m, drift)
    gn = GaussNewton(ScaledMisfit(model, Beads(x, u, np.full(u.shape, 0.01), np.arange(len(x)), "R"), m, drift))
    misfit = gn.misfit
    z = gn.accepted
    p = np.concatenate([misfit.controls.gather(smooth(model, lambda X: np.array(
        [0.02 * np.cos(2 * X[1]), 0.03 * np.sin(X[0] + X[1])]))), [0.01, 0.02, -0.01]]) * misfit.scale
    g0 = gn.objective(z)[1]
    Hp = gn.hessp(z, p)
    rest = [np.linalg.norm(gn.objective(z + h * p)[1] - g0 - h * Hp) for h in 0.2 * 0.5 ** np.arange(4)]
    rates = np.log2(np.array(rest[:-1]) / rest[1:])
    print("Hessian Taylor", rest, rates, np.linalg.norm(Hp))
    assert rates.min() >= 1.9, (rest, rates)  # measured 1.95-2.01 (1 and 2 ranks), tolerance 1.9
    gn.at(z)
    v = smooth(model, lambda X: np.array([np.sin(X[1]), X[0] * X[1]]))
    y = np.random.default_rng(5).standard_normal((len(x), 3))
    left, right = float(np.sum(model.tangent(v) * y)), inner(model.problem.V, v, model.adjoint(y))
    print("dot product", left, right, abs(left - right) / abs(left))
    # measured 5.6e-16 (1 rank), and from run to run 1.1e-15, 3.3e-15, 4.1e-15 on 2 ranks (MUMPS's parallel LU;
    # the former tolerance 3e-15 failed 2 of 10 runs), tolerance 1.2e-14
    assert abs(left - right) < 1.2e-14 * abs(left)
    model.destroy()


def fit(method, x, u, comm=MPI.COMM_SELF):
    """(result, the model's controls' coordinates) of one fit at ALPHA."""
    from fibrousx.inverse.field import Controls, FieldModel
    from fibrousx.inverse.field_inversion import METHODS

    model = FieldModel(case(), x, alpha=ALPHA, comm=comm)
    controls = Controls(model)
    res = METHODS[method](model, noisy_beads(x, u), controls=controls)
    res["values"], res["coordinates"] = controls.gather(res["m"]), controls.coordinates()
    res["J"] = res["data"] + ALPHA * res["regularisation"]
    model.destroy()
    return res


def test_gauss_newton_and_lbfgs_reach_the_same_minimiser(data):  # noqa: F811
    """Both optimisers end at the same m and drift (each to its tolerance),
    Gauss–Newton with a lower J, in fewer forward solves, Jacobian
    assemblies and linear solves."""
    x, u = data
    gn, lbfgs = fit("gauss-newton", x, u), fit("lbfgs", x, u)
    dm = np.abs(gn["values"] - lbfgs["values"]).max() / np.abs(lbfgs["values"]).max()
    dd = np.abs(gn["drift"] - lbfgs["drift"]).max()
    print("same minimiser", dm, dd, gn["J"], lbfgs["J"], gn["counts"], lbfgs["counts"], gn["iterations"],
          lbfgs["iterations"], gn["message"])
    assert dm < 4.5e-5  # measured 1.5e-5 of the largest m on Γ (L-BFGS-B's J is the higher), tolerance 4.5e-5
    assert dd < 4e-7  # measured 1.3e-7 (units of R), tolerance 4e-7
    assert gn["J"] <= lbfgs["J"]  # measured 473.3454889 against 473.3454895
    # measured 8 against 130 forward solves, 52 against 343 Jacobian assemblies, 258 against 603 linear solves
    for key, factor in (("forward_solves", 5), ("jacobian_assemblies", 3), ("linear_solves", 1.5)):
        assert factor * gn["counts"][key] < lbfgs["counts"][key], key


@pytest.mark.mpi
def test_gauss_newton_two_ranks_equal_one(data):  # noqa: F811
    """Gauss–Newton on all ranks (one global vector: every rank runs the same
    trust-region iteration) ends where the serial fit on a copy of the mesh
    ends."""
    x, u = data
    out = []
    for comm in (MPI.COMM_SELF, MPI.COMM_WORLD):
        res = fit("gauss-newton", x, u, comm)
        order = np.lexsort(res["coordinates"].T[::-1])
        out.append((res["values"][order], res["drift"], res["J"], res["iterations"]))
    (m1, d1, j1, k1), (m2, d2, j2, k2) = out
    print("mpi", np.abs(m1 - m2).max() / np.abs(m1).max(), np.abs(d1 - d2).max(), abs(j1 - j2) / j1, k1, k2)
    # measured (2 ranks, 7 iterations each) 5.8e-7 of the largest m, 1.6e-10 (drift), 3.9e-11 (J), twice; an
    # earlier version (no predictor after a refused step) 1.2e-11, 5.0e-15, 9.6e-16: where round-off moves the inner
    # CG's stopping test (the forcing term) by one iteration, the runs agree to the optimiser's tolerance, not to
    # round-off; tolerances 2e-6, 5e-10, 1.2e-10
    assert np.abs(m1 - m2).max() < 2e-6 * np.abs(m1).max()
    assert np.abs(d1 - d2).max() < 5e-10 and abs(j1 - j2) < 1.2e-10 * j1


@pytest.mark.parametrize("flags, message", [
    (["--control", "field", "--method", "newton"], "--method newton: choose from lbfgs, gauss-newton"),
    (["--method", "gauss-newton"], "--method belongs to the field control: add --control field"),
])
def test_bad_method_is_one_sentence_before_any_solve(tmp_path, capsys, flags, message):
    refused(tmp_path, capsys, flags, message)


def refused(tmp_path, capsys, flags, message):
    """``fibrousx invert`` with ``flags`` on 40 beads: exit 2, ``message`` in one line, nothing written."""
    from fibrousx.cli import main

    (tmp_path / "case.toml").write_text(TOML)
    x = shell(40)
    code = main(["invert", str(tmp_path / "case.toml"), "--beads", bead_file(tmp_path / "b.csv", x, 0 * x),
                 "--out", str(tmp_path / "out"), *flags])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.csv", "case.toml"]  # nothing written
