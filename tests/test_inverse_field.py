"""The field control of the inverse problem end to end (``fibrousx invert
--control field``): the cell-surface displacement, the stage drift, the
regularisation weight, checkpoint and resume, the outputs.

A prolate spheroid (α = 0.4) in the axisymmetric model, fibrous gel,
ε_a = 0.1, ε_b = 0.3 (volume contraction 0.51); beads at random 3D
positions in the shell 1.6 R < ρ < 4 R.  Synthetic data from the forward
solver on a finer and different mesh (h_cell 0.06, growth 0.3) than the
inversion's (h_cell 0.15, growth 0.5): no inverse crime.  The case's
loading (volume contraction 0.3, β = 0.8) is the (wrong) start.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

# the parametric tests' gel, truth (ε_a, ε_b, drift), case and beads
from test_inverse import MATERIAL, TRUTH, case, shell

TOML = ('schema = 2\nname = "spheroid"\n[geometry]\ntype = "AxisymmetricCell"\nR = 1.0\nalpha = 0.4\nL = 8.0\n'
        'h_cell = 0.15\ngrowth = 0.5\nh_max = 1.5\n[material]\n'
        + "".join(f"{k} = {v!r}\n" for k, v in MATERIAL.items()).replace("'", '"')
        + "[loading]\nvolume_contraction = 0.3\nbeta = 0.8\n")


@pytest.fixture(scope="module")
def data():
    """200 bead positions and their displacements at TRUTH (drift included) from the fine mesh."""
    from fibrousx.inverse.model import BeadModel

    x = shell(200)
    fine = BeadModel(case(0.06, 0.3), x, comm=MPI.COMM_SELF)
    u = fine.displacements(TRUTH)
    fine.destroy()
    return x, u


def bead_file(path, x, u, sigma=None):
    rows = np.hstack([x, u] + ([np.full((len(x), 1), sigma)] if sigma is not None else []))
    header = "x,y,z,ux,uy,uz" + (",sigma" if sigma is not None else "")
    path.write_text("# units: R\n" + header + "\n" + "\n".join(",".join(f"{v:.12g}" for v in r) for r in rows) + "\n")
    return str(path)


def surface_error(res):
    """Relative L²(Γ) error of the recovered surface displacement against
    the true affine interface data (ε_a, ε_b of TRUTH) on the inversion's mesh."""
    import dolfinx.fem
    import ufl

    from fibrousx.inverse.field import Controls, FieldModel
    from fibrousx.loading import Contraction

    model = FieldModel(case(), shell(5), comm=MPI.COMM_SELF)
    controls = Controls(model)
    key = {tuple(np.round(c, 9)): i for i, c in enumerate(controls.coordinates())}
    stored = res["surface_displacement"]
    m = np.zeros_like(model.g.x.array)
    order = [key[tuple(np.round([*c, k], 9))] for c, k in zip(stored["coordinates"], stored["component"])]
    values = np.zeros(controls.size)
    values[order] = stored["value"]
    m = controls.scatter(values, m)
    exact = np.where(model.control, model.affine(Contraction(*TRUTH[:2])), 0.0)
    F = dolfinx.fem.Function(model.problem.V)

    def norm(a):
        F.x.array[:] = a
        return np.sqrt(dolfinx.fem.assemble_scalar(dolfinx.fem.form(ufl.action(ufl.action(model._mass_form, F), F))))

    out = norm(np.where(model.control, m, 0.0) - exact) / norm(exact)
    model.destroy()
    return out


def invert(tmp_path, x, u, *flags, sigma=None, out="out"):
    """``fibrousx invert --control field`` on the beads (x, u[, σ]) in
    ``tmp_path`` (the same folder on every rank); (exit code, results)."""
    from fibrousx.cli import main

    comm = MPI.COMM_WORLD
    if comm.rank == 0:
        (tmp_path / "case.toml").write_text(TOML)
        bead_file(tmp_path / "beads.csv", x, u, sigma)
    comm.barrier()
    code = main(["invert", str(tmp_path / "case.toml"), "--beads", str(tmp_path / "beads.csv"),
                 "--control", "field", "--out", str(tmp_path / out), *flags])
    return code, (json.loads((tmp_path / out / "results.json").read_text()) if code in (0, 1) else None)


def test_discrepancy_principle_recovers_surface_and_drift(data, tmp_path):
    """1 % noise with σ given, Gauss–Newton: the chosen α gives χ² ≈ τ N (τ = 1 + 2√(2/N)); the
    surface displacement within 10 % (relative L²(Γ), the issue's bound), the
    drift recovered; the folder holds the fields, the plots, a solution
    file that `fibrousx sample` reads (its values on Γ are the recovered m)."""
    x, u = data
    sigma = 0.01 * np.abs(u).max()
    noisy = u + sigma * np.random.default_rng(2).standard_normal(u.shape)
    code, res = invert(tmp_path, x, noisy, "--method", "gauss-newton", sigma=sigma)
    assert code == 0, res
    path = res["alpha"]["path"]
    print("path", [(e["alpha"], e["chi2"], e["regularisation"], e["iterations"]) for e in path])
    print("chosen", res["alpha"]["value"], res["alpha"]["criterion"], "chi2/N", res["chi2"] / u.size)
    error = surface_error(res)
    print("surface error", error, "drift", res["drift"], "cost", res["cost"], res["cost_in_forward_solves"])
    assert "discrepancy principle" in res["alpha"]["criterion"]
    tau = 1 + 2 * np.sqrt(2 / u.size)
    assert res["alpha"]["tau"] == pytest.approx(tau)
    # measured (τ = 1.115) 0.0198 after 2 weights, the first chosen (τ = 1: 0.0054 after 3); the search stops
    # within 0.02
    assert abs(res["chi2"] / (tau * u.size) - 1) < 0.02
    # measured 0.062 at τ = 1.115, α = 6.75e3 (at τ = 1: 0.022, α = 2.1e3, L-BFGS-B and Gauss–Newton alike; the
    # larger τ over-smooths), tolerance the 0.10
    assert error < 0.10
    drift_error = np.abs(np.array([res["drift"][k] for k in ("t_x", "t_y", "t_z")]) - TRUTH[2:]).max()
    assert drift_error < 9e-4  # measured 6.2e-5 (τ = 1.115; 3.0e-4 at τ = 1; of |t| ≤ 0.03 R), tolerance 9e-4
    # measured (Gauss–Newton, τ = 1.115: 7 + 8 iterations) 76 Jacobian assemblies, 748 linear solves: 3.0 and 26
    # forward solves from rest, for 2 weights (τ = 1: 3 weights, 3.8 and 37; L-BFGS-B 25 and 39); tolerances 11, 110
    assert res["cost_in_forward_solves"]["jacobian_assemblies"] < 11
    assert res["cost_in_forward_solves"]["linear_solves"] < 110
    for f in ("lcurve.png", "misfit.png", "fit.png", "residuals.png", "solution.npz", "displacement.bp"):
        assert (tmp_path / "out" / f).exists(), f


def test_l_curve_without_uncertainties(data, tmp_path):
    """No σ: α at the L-curve's corner, from a continuation that ends on
    χ²'s plateau (the default, the Laplace–Beltrami basis); the surface
    displacement within 10 % at 1 % noise."""
    x, u = data
    noisy = u + 0.01 * np.abs(u).max() * np.random.default_rng(3).standard_normal(u.shape)
    code, res = invert(tmp_path, x, noisy)
    assert code == 0, res
    path = res["alpha"]["path"]
    print("path", [(e["alpha"], e["chi2"], e["regularisation"], e["iterations"]) for e in path])
    print("chosen", res["alpha"]["value"], res["alpha"]["criterion"])
    error = surface_error(res)
    print("surface error", error)
    alphas = sorted(e["alpha"] for e in path)
    assert res["alpha"]["criterion"].startswith("L-curve") and alphas[0] < res["alpha"]["value"] < alphas[-1]
    # measured 0.030 with the default Laplace–Beltrami basis (7 modes; 5 weights, the corner at the 4th); on every
    # control DOF 0.027 (the corner at the 3rd; L-BFGS-B and Gauss–Newton), tolerance 0.08
    assert error < 0.08


# the optimiser, the gradient at which the run is interrupted, the fewest iterations in all, tolerances on m (of
# its largest value) and χ² (relative): L-BFGS restarts from the checkpoint's m without its memory, so both
# minima agree to the optimiser's tolerance only. Measured: L-BFGS 8.6e-6, 9.4e-6 and 1.8e-6, 4.1e-7 (two runs);
# 1.1e-5, 1.5e-6 (a third run); Gauss–Newton, whose stopping test is relative to the first gradient of each start,
# 1.6e-5 and 7.2e-7; the Laplace–Beltrami basis (interrupted at a tangent solve, the 3rd iteration's first; 7
# iterations in all, 6 uninterrupted) 3.0e-16 and 5.7e-16: the restart reaches the same Gauss–Newton fixed point to
# round-off; tolerances 1e-14 (a few ulps of the forward solves' round-off).
@pytest.mark.parametrize("method, interrupt, fewest, m_tolerance, chi2_tolerance", [
    ("lbfgs", 12, 10, 3e-5, 5e-6),
    ("gauss-newton", 4, 5, 5e-5, 2.2e-6),
    ("laplace-beltrami", 15, 5, 1e-14, 1e-14),  # the start is no iterate of the history (as for the others)
])
def test_resume_continues_to_the_same_answer(data, tmp_path, monkeypatch, method, interrupt, fewest, m_tolerance,
                                             chi2_tolerance):
    """An inversion interrupted at a gradient (a tangent solve in the
    basis) leaves a checkpoint and no results folder; --resume ends where
    an uninterrupted run ends."""
    from fibrousx.inverse import checkpoint
    from fibrousx.inverse.field import FieldModel

    x, u = data
    sigma = 0.01 * np.abs(u).max()
    noisy = u + sigma * np.random.default_rng(4).standard_normal(u.shape)
    modal = method == "laplace-beltrami"
    flags = ["--alpha", "700", "--basis" if modal else "--method", method]
    code, whole = invert(tmp_path, x, noisy, *flags, sigma=sigma, out="whole")
    assert code == 0
    where = "tangent" if modal else "gradient"
    original, calls = getattr(FieldModel, where), [0]

    def interrupted(self, *args):
        calls[0] += 1
        if calls[0] == interrupt:
            raise KeyboardInterrupt
        return original(self, *args)

    monkeypatch.setattr(FieldModel, where, interrupted)
    code, _ = invert(tmp_path, x, noisy, *flags, sigma=sigma, out="part")
    assert code == 130 and not (tmp_path / "part").exists()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".part")) == [
        ".part.checkpoint.history", ".part.checkpoint.npz"]
    monkeypatch.setattr(FieldModel, where, original)
    code, resumed = invert(tmp_path, x, noisy, *flags, "--resume", sigma=sigma, out="part")
    assert code == 0 and not checkpoint.path_for(tmp_path / "part").exists()
    a, b = np.array(whole["surface_displacement"]["value"]), np.array(resumed["surface_displacement"]["value"])
    print("resume", method, np.abs(a - b).max() / np.abs(a).max(), abs(whole["chi2"] - resumed["chi2"]) / whole["chi2"],
          len(whole["misfit_history"]), len(resumed["misfit_history"]))
    iterations = [h["iteration"] for h in resumed["misfit_history"]]
    assert iterations[0] == 1 and len(iterations) >= fewest
    assert iterations == sorted(set(iterations)), iterations  # the basis's resumed start was recorded twice
    assert np.abs(a - b).max() < m_tolerance * np.abs(a).max()
    assert abs(whole["chi2"] - resumed["chi2"]) < chi2_tolerance * whole["chi2"]


@pytest.fixture
def shared(tmp_path_factory):
    """A fresh folder, the same on every rank."""
    comm = MPI.COMM_WORLD
    return Path(comm.bcast(str(tmp_path_factory.mktemp("field")) if comm.rank == 0 else None, root=0))


@pytest.mark.mpi
def test_solution_file_holds_the_fitted_field(data, shared):
    """`fibrousx sample` on the field inversion's folder at the beads gives
    the fitted displacements less the drift (on any rank count: the whole
    command, checkpoint and outputs, under mpirun)."""
    from fibrousx.cli import main

    x, u = data
    tmp_path = shared
    code, res = invert(tmp_path, x, u, "--alpha", "1e-3", "--max-iterations", "40")
    assert code == 0
    if MPI.COMM_WORLD.rank == 0:
        (tmp_path / "p.csv").write_text("x,y,z\n" + "\n".join(",".join(f"{v:.17g}" for v in p) for p in x) + "\n")
    MPI.COMM_WORLD.barrier()
    assert main(["sample", str(tmp_path / "out"), "--points", str(tmp_path / "p.csv"),
                 "--out", str(tmp_path / "s.csv")]) == 0
    MPI.COMM_WORLD.barrier()  # rank 0 writes s.csv
    sampled = np.loadtxt(tmp_path / "s.csv", delimiter=",", skiprows=1)[:, 3:]
    fitted = np.array(res["beads"]["fitted"]) - np.array([res["drift"][k] for k in ("t_x", "t_y", "t_z")])
    assert np.abs(sampled - fitted).max() < 5e-10 * np.abs(fitted).max()  # measured 1.4e-10 (10 digits), tol. 5e-10


def test_tractions_in_the_results(data, tmp_path):
    """The surface forces of the fitted state (:mod:`fibrousx.tractions`)
    in results.json: they balance (zero net force), and the contractility
    recovered from noise-free beads (a small α) is that of the forward
    solution at the true (affine) interface data on the inversion's mesh,
    an independent value; the traction field is written."""
    from fibrousx import tractions
    from fibrousx.inverse.model import BeadModel

    x, u = data
    code, res = invert(tmp_path, x, u, "--alpha", "1e-6", "--max-iterations", "40")
    assert code == 0
    t = res["tractions"]
    forces = np.array(t["forces"])
    truth = BeadModel(case(), x[:5], comm=MPI.COMM_SELF)
    truth.solve(TRUTH)
    expected = tractions.surface_forces(truth.problem, "cell").summary()["contractility"]
    truth.destroy()
    print("tractions", t["net_force"], t["contractility"], expected, t["contractility"] / expected - 1)
    # measured −6.0e-4 in the default surface basis (15.296 against 15.305; −7.7e-4 by full-field Gauss–Newton
    # capped at 30 iterations; at α = 1e-3 the regularisation biases it by −18 %), tolerance 2.3e-3
    assert t["contractility"] == pytest.approx(expected, rel=2.3e-3)
    assert np.abs(t["net_force"]).max() < 1e-6 * np.abs(forces).sum()
    assert (tmp_path / "out" / "tractions.bp").is_dir()


@pytest.mark.parametrize("flags, beads, message", [
    (["--control", "field", "--alpha", "-1"], 40, "--alpha -1: the regularisation weight must be a finite number ≥ 0"),
    (["--control", "field", "--alpha", "nan"], 40, "--alpha nan: the regularisation weight"),
    (["--control", "field"], 10, "10 beads for the field control, which needs at least 30"),
    (["--alpha", "1"], 40, "--alpha belongs to the field control: add --control field"),
    (["--resume"], 40, "--resume belongs to the field control"),
    (["--control", "field", "--free-material", "lambda_c"], 40, "the field control fits the cell-surface"),
    (["--control", "field", "--resume"], 40, "--resume: no checkpoint"),
    (["--control", "field", "--max-iterations", "0"], 40, "--max-iterations 0: give at least 1"),
])
def test_bad_input_is_one_sentence_before_any_solve(tmp_path, capsys, flags, beads, message):
    from fibrousx.cli import main

    (tmp_path / "case.toml").write_text(TOML)
    x = shell(beads)
    code = main(["invert", str(tmp_path / "case.toml"), "--beads", bead_file(tmp_path / "b.csv", x, 0 * x),
                 "--out", str(tmp_path / "out"), *flags])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.csv", "case.toml"]  # nothing written


@pytest.mark.mpi
def test_two_ranks_equal_one(data):
    """The field fit (α fixed, 15 iterations) on all ranks equals the serial
    fit on each rank's own copy of the mesh: the optimiser sees one global
    vector."""
    from fibrousx.inverse.beads import Beads
    from fibrousx.inverse.field import Controls, FieldModel, fit_field

    x, u = data
    b = Beads(x, u, None, np.arange(len(x)), "R")
    out = []
    for comm in (MPI.COMM_SELF, MPI.COMM_WORLD):
        model = FieldModel(case(), x, alpha=1e-3, comm=comm)
        controls = Controls(model)
        res = fit_field(model, b, max_iterations=15, controls=controls)
        c = controls.coordinates()
        order = np.lexsort(c.T[::-1])
        out.append((controls.gather(res["m"])[order], res["drift"], res["data"]))
        model.destroy()
    (m1, d1, j1), (m2, d2, j2) = out
    print("mpi", np.abs(m1 - m2).max(), np.abs(d1 - d2).max(), abs(j1 - j2) / j1)
    # measured (2 ranks, two runs) 4.7e-12, 8.2e-13 of the largest m; 6.3e-15, 5.8e-15 (drift); 7.4e-12, 1.4e-11
    # (χ²); tolerances 2e-11, 2e-14, 5e-11
    assert np.abs(m1 - m2).max() < 2e-11 * np.abs(m1).max()
    assert np.abs(d1 - d2).max() < 2e-14 and abs(j1 - j2) < 5e-11 * j1


def test_a_failing_forward_solve_names_the_state(tmp_path, capsys):
    """A case whose Newton cannot converge (one iteration allowed, load steps
    no smaller than 0.2): exit 1, the surface displacement it failed at,
    results.json with "status": "failed"."""
    from fibrousx.cli import main

    (tmp_path / "case.toml").write_text(
        'schema = 2\n[geometry]\ntype = "AxisymmetricCell"\nR = 1.0\nL = 8.0\nh_cell = 0.3\ngrowth = 0.8\n'
        '[material]\ntype = "NeoHookean"\nE_b = 1.0\nnu = 0.3\n[loading]\nstrain = 0.2\n[solver]\n'
        'min_increment = 0.2\n[solver.petsc]\nsnes_max_it = 1\n')
    x = shell(40)
    code = main(["invert", str(tmp_path / "case.toml"), "--beads", bead_file(tmp_path / "b.csv", x, 0 * x),
                 "--control", "field", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1 and "the forward solve failed at a cell-surface displacement of largest component 0.2" in err, err
    assert json.loads((tmp_path / "out" / "results.json").read_text())["status"] == "failed"
