"""The parametric inverse problem (fibrousx.inverse, ``fibrousx invert``).

A prolate spheroid (α = 0.4) in the axisymmetric model, fibrous gel,
volume contraction 0.3 … 0.4; 300 beads at random 3D positions in the shell
1.6 R < ρ < 4 R, mapped into (r, |z|).  Synthetic data come from the forward
solver on a finer and different mesh (h_cell 0.06, growth 0.3) than the
inversion's (h_cell 0.15, growth 0.5): no inverse crime.
"""

import json

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

MATERIAL = {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 10.0, "lambda_c": 1.04, "m": 5.0}
#: ε_a, ε_b, drift t (units of R)
TRUTH = np.array([0.1, 0.3, 0.02, -0.01, 0.03])


def case(h_cell=0.15, growth=0.5, loading=None, solver=None, material=None):
    from fibrousx.case import Case

    d = {"geometry": {"type": "AxisymmetricCell", "R": 1.0, "alpha": 0.4, "L": 8.0, "h_cell": h_cell,
                      "growth": growth, "h_max": 1.5},
         "material": material or MATERIAL, "loading": loading or {"volume_contraction": 0.3, "beta": 0.8}}
    if solver:
        d["solver"] = solver
    return Case.from_dict(d, name="spheroid")


def shell(n=300, seed=1, inner=1.6, outer=4.0):
    """n bead positions at random directions and radii in inner < ρ < outer (units of R)."""
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return d * rng.uniform(inner, outer, n)[:, None]


@pytest.fixture(scope="module")
def data():
    """Bead positions and displacements at TRUTH from the fine mesh."""
    from fibrousx.inverse.model import BeadModel

    x = shell()
    fine = BeadModel(case(0.06, 0.3), x)
    u = fine.displacements(TRUTH)
    fine.destroy()
    return x, u


@pytest.fixture(scope="module")
def coarse():
    from fibrousx.inverse.model import BeadModel

    model = BeadModel(case(), shell(), material=("lambda_c",))
    yield model
    model.destroy()


def beads(x, u, sigma=None):
    from fibrousx.inverse.beads import Beads

    return Beads(x, u, sigma, np.arange(len(x)) + 2, "R")


@pytest.mark.parametrize("name, h0", [("epsilon_a", 0.005), ("epsilon_b", 0.005), ("lambda_c", 0.00125)])
def test_taylor_sensitivities(coarse, name, h0):
    """|d(p + h e) − d(p) − h J e| falls as h² for each PDE parameter: the
    tangent-linear solves are the derivative of the bead displacements."""
    p = coarse.initial()
    j = coarse.names.index(name)
    d0 = coarse.displacements(p)
    J = coarse.jacobian(p)[:, :, j]
    rest = []
    for k in range(4):
        h = h0 * 0.5**k
        step = p.copy()
        step[j] += h
        rest.append(np.abs(coarse.displacements(step) - d0 - h * J).max())
    rates = np.log2(np.array(rest[:-1]) / rest[1:])
    assert rates.min() >= 1.9, (rest, rates)  # measured 1.94-2.04 (the bound 1.9); from h0 = 0.02: 1.84-2.07


def test_recovery_without_noise_on_a_different_mesh(data, coarse):
    """Zero noise: ε_a, ε_b within 1 % of the largest contraction strain
    (ε_b = 0.3), the drift to a small fraction of itself."""
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import fit

    x, u = data
    model = BeadModel(case(), x)
    res = fit(model, beads(x, u))
    model.destroy()
    est = np.array([res["estimates"][k]["value"] for k in model.names])
    strain_error = np.abs(est[:2] - TRUTH[:2]).max() / TRUTH[1]
    assert strain_error < 7e-4, strain_error  # measured 2.4e-4 of ε_b (the issue asks 1e-2), tolerance 7e-4
    assert np.abs(est[2:] - TRUTH[2:]).max() < 2.2e-5  # measured 7.5e-6 (of |t| ≤ 0.03), tolerance 2.2e-5
    assert res["success"] and all(v["identified"] for v in res["estimates"].values())


def test_recovery_at_5_percent_noise_through_the_command(data, tmp_path):
    """`fibrousx invert` on a bead file (µm, with a z-symmetric cell of R =
    10 µm given in µm) at Gaussian noise of 5 % of the largest displacement:
    strains within 3 % of the largest, drift within 3 standard errors; the
    output folder has results.json with the cost and both plots."""
    from fibrousx.cli import main

    x, u = data
    R = 10.0  # µm
    rng = np.random.default_rng(5)
    noisy = u + 0.05 * np.abs(u).max() * rng.standard_normal(u.shape)
    rows = "\n".join(",".join(f"{v:.12g}" for v in row) for row in np.hstack([x * R, noisy * R]))
    (tmp_path / "beads.csv").write_text("# units: um\nx,y,z,ux,uy,uz\n" + rows + "\n")
    toml = (tmp_path / "case.toml")
    toml.write_text('schema = 2\nname = "spheroid"\n[geometry]\ntype = "AxisymmetricCell"\nR = 10.0\nalpha = 0.4\n'
                    'L = 80.0\nh_cell = 1.5\ngrowth = 0.5\nh_max = 15.0\n[material]\n'
                    + "".join(f"{k} = {v!r}\n" for k, v in MATERIAL.items()).replace("'", '"')
                    + "[loading]\nvolume_contraction = 0.3\nbeta = 0.8\n")
    assert main(["invert", str(toml), "--beads", str(tmp_path / "beads.csv"), "--out", str(tmp_path / "out")]) == 0
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    est = res["estimates"]
    for k, truth in zip(("epsilon_a", "epsilon_b"), TRUTH):
        # measured ≤ 4.7e-3 of ε_b (seed 5; the issue asks 0.03), tolerance 0.014
        assert abs(est[k]["value"] - truth) < 0.014 * TRUTH[1], (k, est[k])
    for k, truth in zip(("t_x", "t_y", "t_z"), TRUTH[2:] * R):
        assert abs(est[k]["value"] - truth) < 3 * est[k]["std_error"], (k, est[k])  # measured ≤ 0.68 standard errors
    assert res["bead_counts"] == {"beads": 300, "inside_cell": 0, "outside_gel": 0, "outside_mesh": 0, "used": 300}
    cost = res["cost_in_forward_solves"]
    # measured 1.64, 1.90 (the bound 15)
    assert cost["jacobian_assemblies"] <= 5 and cost["linear_solves"] <= 5, cost
    assert (tmp_path / "out" / "fit.png").stat().st_size > 0 and (tmp_path / "out" / "residuals.png").exists()
    assert len(res["beads"]["residual"]) == 300
    assert res["misfit_history"][-1]["misfit"] <= res["misfit_history"][0]["misfit"]


def test_standard_errors_cover_the_truth(coarse):
    """Same-mesh data at TRUTH plus Gaussian noise (σ = 5 % of the largest
    displacement), 400 seeds: the linearised fit about the truth (one solve,
    J once; p̂ = p + (JᵀJ)⁻¹ Jᵀ e, s² = SSR/(N − p)) puts the truth within
    1.96 standard errors in 95 % of the seeds per parameter; 10 full
    nonlinear fits agree with their linearised estimates to 2.5 % of a
    standard error, so the linearisation is what the fit does."""
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import fit

    model = BeadModel(case(), coarse.x)
    d0 = model.displacements(TRUTH)
    J = model.jacobian(TRUTH).reshape(-1, len(TRUTH))
    sigma = 0.05 * np.abs(d0).max()
    rng = np.random.default_rng(11)
    JtJ_inv = np.linalg.inv(J.T @ J)
    hits, shifts = np.zeros(len(TRUTH)), []
    for seed in range(400):
        e = sigma * rng.standard_normal(d0.size)
        dp = JtJ_inv @ (J.T @ e)
        s2 = np.sum((e - J @ dp) ** 2) / (d0.size - len(TRUTH))
        se = np.sqrt(s2 * np.diag(JtJ_inv))
        hits += np.abs(dp) < 1.96 * se
        if seed < 10:
            res = fit(model, beads(model.x, d0 + e.reshape(d0.shape)), x0=TRUTH)
            full = np.array([res["estimates"][k]["value"] for k in model.names]) - TRUTH
            shifts.append(np.abs(full - dp) / se)
    model.destroy()
    coverage = hits / 400
    assert np.all((coverage > 0.92) & (coverage < 0.98)), coverage  # measured 0.935-0.948; binomial sd 0.011
    assert np.max(shifts) < 0.025, np.max(shifts)  # measured 0.0083, tolerance 0.025


def test_lambda_c_not_identified_when_no_fibre_is_stretched_to_it():
    """At 0.5 % contraction no fibre reaches λ1 = λc − λt/2 = 1.035, so the
    beads do not depend on λc at all: it is reported as not identified (no
    value), while the contraction is still recovered."""
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import fit

    x = shell(100)
    model = BeadModel(case(loading={"epsilon_a": 0.005, "epsilon_b": 0.005}), x, material=("lambda_c",))
    truth = np.array([0.004, 0.006, 1.04, 0.0, 0.0, 0.0])
    res = fit(model, beads(x, model.displacements(truth)))
    model.destroy()
    assert res["estimates"]["lambda_c"] == {**res["estimates"]["lambda_c"], "identified": False, "value": None}
    assert abs(res["estimates"]["epsilon_b"]["value"] - 0.006) < 1e-8


@pytest.mark.mpi
def test_same_mesh_fit_under_mpi():
    """Same-mesh data, zero noise, λc freed too: the fit returns the truth
    to 1e-12 on any rank count (values and sensitivities gathered over ranks)."""
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import fit

    x = shell(60, seed=4)
    model = BeadModel(case(h_cell=0.25, growth=0.8), x, material=("lambda_c",), comm=MPI.COMM_WORLD)
    truth = np.array([0.08, 0.25, 1.05, 0.01, 0.0, -0.02])
    res = fit(model, beads(x, model.displacements(truth)))
    model.destroy()
    est = np.array([res["estimates"][k]["value"] for k in model.names])
    assert np.abs(est - truth).max() < 1e-12, est - truth  # measured 4.2e-15 (1 and 2 ranks), tolerance 1e-12


def write(path, text):
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("text, flags, message", [
    ("# units: um\nx,y,z,ux,uy,uz\n20,0,0,0,0,0\nnan,0,0,0,0,0\n30,0,0,1,1,1\n30,0,x,1,1,1\n", [],
     "2 rows with a missing, non-numeric, NaN or infinite value, on lines 4, 6"),
    ("x,y,z,ux,uy,uz\n20,0,0,0,0,0\n", [], "no units"),
    ("# units: um\nx,y,z,ux,uy,uz\n20,0,0,0,0,0\n", ["--units", "nm"], "but --units says nm"),
    ("# units: furlong\nx,y,z,ux,uy,uz\n20,0,0,0,0,0\n", [], "unknown unit 'furlong'"),
    ("# units: um\nx,y,z,ux,uy\n20,0,0,0,0\n", [], "missing column uz"),
    ("# units: um\nx,y,z,ux,uy,uz\n20,0,0,0,0,0\n", [],
     "1 bead (3 displacement components) cannot determine 5 parameters"),
    ("# units: um\nx,y,z,ux,uy,uz\n" + "".join(f"{20 + i},0,0,0,0,0\n" for i in range(8)) + "1,0,0,0,0,0\n0,0,2,0,0,0\n"
     + "900,0,0,0,0,0\n", [], "2 beads lie inside the cell and 1 outside the gel, 3 of 11: more than 20%"),
    ("# units: um\nx,y,z,ux,uy,uz,sigma\n20,0,0,0,0,0,0\n", [], "uncertainties must be positive; not on line 3"),
    ("# units: um\nx,y,z,ux,uy,uz\n20,0,0,0,0,0\n", ["--case-units", "R"], "one is the case's own unit R"),
    ("# units: um\nx,y,z,ux,uy,uz\n" + "".join(f"{20 + i},1,2,0,0,0\n" for i in range(5)), ["--free-material", "E_b"],
     "material parameter 'E_b'"),
])
def test_bad_input_is_one_sentence_before_any_solve(tmp_path, capsys, text, flags, message):
    from fibrousx.cli import main

    toml = write(tmp_path / "case.toml", 'schema = 2\n[geometry]\ntype = "AxisymmetricCell"\nR = 10.0\nL = 80.0\n'
                 'h_cell = 2.0\n[material]\ntype = "NeoHookean"\nE_b = 1.0\nnu = 0.3\n[loading]\nstrain = 0.1\n')
    code = main(["invert", toml, "--beads", write(tmp_path / "b.csv", text), "--out", str(tmp_path / "out"), *flags])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists() and len(list(tmp_path.iterdir())) == 2  # nothing written


def test_a_failing_forward_solve_names_the_parameters(tmp_path, capsys):
    """A case whose Newton cannot converge (one iteration allowed, load steps
    no smaller than 0.2): exit 1, the parameters it failed at, results.json
    with "status": "failed"."""
    from fibrousx.cli import main

    toml = write(tmp_path / "case.toml", 'schema = 2\n[geometry]\ntype = "AxisymmetricCell"\nR = 1.0\nL = 8.0\n'
                 'h_cell = 0.3\ngrowth = 0.8\n[material]\ntype = "NeoHookean"\nE_b = 1.0\nnu = 0.3\n[loading]\n'
                 'strain = 0.2\n[solver]\nmin_increment = 0.2\n[solver.petsc]\nsnes_max_it = 1\n')
    beads = "# units: R\nx,y,z,ux,uy,uz\n" + "".join(f"{2 + i * 0.1},0.5,0.5,0,0,0\n" for i in range(5))
    code = main(["invert", toml, "--beads", write(tmp_path / "b.csv", beads), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 1 and "the forward solve failed at epsilon_a = 0.2, epsilon_b = 0.2" in err, err
    assert json.loads((tmp_path / "out" / "results.json").read_text())["status"] == "failed"


@pytest.fixture(scope="module")
def field():
    """The field control on the inversion's mesh, 200 beads in 1.0 R < ρ < 4 R
    outside the cell (some in cells touching it: the direct term counts),
    α = 1e-3; random data (the gradient does not care what the data are)."""
    from fibrousx.inverse.beads import inside_cell_or_outside_gel
    from fibrousx.inverse.field import FieldModel

    rng = np.random.default_rng(1)
    d = rng.standard_normal((400, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    x = d * rng.uniform(1.0, 4.0, 400)[:, None]
    c = case()
    inside, _ = inside_cell_or_outside_gel(c.geometry, np.column_stack([np.hypot(x[:, 0], x[:, 1]), np.abs(x[:, 2])]))
    x = x[~inside][:200]
    model = FieldModel(c, x, alpha=1e-3, comm=MPI.COMM_WORLD)
    assert len(model.sampler.outside) <= 3  # between the curved cell and its mesh
    yield model, beads(x, 0.05 * rng.standard_normal(x.shape))
    model.destroy()


def smooth(model, values):
    import dolfinx.fem

    f = dolfinx.fem.Function(model.problem.V)
    f.interpolate(values)
    return np.where(model.control, f.x.array, 0.0)


@pytest.mark.mpi
def test_field_gradient_taylor(field):
    """The adjoint gradient of the regularised misfit with respect to the
    cell-surface displacement: |J(m + h δ) − J(m) − h ⟨dJ/dm, δ⟩| falls as
    h², at a non-affine m, for a smooth δ; the beads in cells touching the
    cell give a direct term."""
    from fibrousx.sampling import inner

    model, data = field
    V = model.problem.V
    m = model.affine(model.case.contraction) + smooth(
        model, lambda X: np.array([0.03 * np.sin(3 * X[1]) + 0.01, 0.02 * np.cos(2 * X[0])]))
    delta = smooth(model, lambda X: np.array([0.02 * np.cos(2 * X[1]), 0.03 * np.sin(X[0] + X[1])]))
    J0, r = model.misfit(m, data)
    grad = model.gradient(m, data)
    direct = model.sampler.transpose(np.einsum("nij,ni->nj", model.map.Q, r)).array
    assert V.mesh.comm.allreduce(float(np.abs(direct[model.control]).max(initial=0.0)), op=MPI.MAX) > 0
    dJ = inner(V, grad, delta)
    rest = [abs(model.misfit(m + h * delta, data)[0] - J0 - h * dJ) for h in 0.2 * 0.5 ** np.arange(4)]
    rates = np.log2(np.array(rest[:-1]) / rest[1:])
    assert rates.min() >= 1.9, (rest, rates)  # measured 1.96-2.00 (the bound 1.9)


@pytest.mark.mpi
def test_riesz_representative_in_the_surface_mass_inner_product(field):
    """For grad = M_Γ f (f on the control DOFs), the Riesz representative is f."""
    import dolfinx.fem
    import dolfinx.fem.petsc
    import ufl

    model, _ = field
    problem = model.problem
    mesh = problem.mesh.mesh
    f = smooth(model, lambda X: np.array([1 + X[1] ** 2, np.sin(X[0])]))
    F = dolfinx.fem.Function(problem.V)
    F.x.array[:] = f
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=problem.mesh.facet_tags)(problem.mesh.tag("cell"))
    r = ufl.SpatialCoordinate(mesh)[0]
    b = dolfinx.fem.petsc.assemble_vector(
        dolfinx.fem.form(ufl.inner(F, ufl.TestFunction(problem.V)) * 2 * np.pi * r * ds))
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    out = dolfinx.fem.Function(problem.V)
    b.copy(out.x.petsc_vec)
    out.x.scatter_forward()
    grad = np.where(model.control, out.x.array, 0.0)
    G = model.riesz(grad)
    error = np.abs(G - f)[model.control].max(initial=0.0)
    assert error < 4e-11, error  # measured 1.2e-11 (CG to rtol 1e-12), tolerance 4e-11


def test_field_inversion_recovers_the_surface_displacement(data):
    """The field control at 1 % noise, α = 1e-3, from the case's (wrong)
    affine contraction: L-BFGS-B on the cell-surface displacement recovers
    the fine mesh's affine interface data (ε_a = 0.1, ε_b = 0.3) to a
    relative L²(Γ) error ≤ 10 % (the issue's bound), and the misfit ends near
    the noise level ½ N σ²."""
    import dolfinx.fem
    import ufl

    from fibrousx.inverse.field import FieldModel, fit_field
    from fibrousx.loading import Contraction

    x, u = data
    rng = np.random.default_rng(2)
    near = np.linalg.norm(x, axis=1) < 3.0  # the beads nearer the cell
    x, u = x[near], u[near] - TRUTH[2:]  # no drift in the field control
    sigma = 0.01 * np.abs(u).max()
    model = FieldModel(case(), x, alpha=1e-3)
    res = fit_field(model, beads(x, u + sigma * rng.standard_normal(u.shape)))
    error = np.where(model.control, res["m"] - model.affine(Contraction(*TRUTH[:2])), 0.0)
    exact = np.where(model.control, model.affine(Contraction(*TRUTH[:2])), 0.0)
    F = dolfinx.fem.Function(model.problem.V)

    def norm(a):
        F.x.array[:] = a
        return np.sqrt(dolfinx.fem.assemble_scalar(dolfinx.fem.form(ufl.action(ufl.action(model._mass_form, F), F))))

    relative = norm(error) / norm(exact)
    model.destroy()
    assert relative < 0.055, relative  # measured 0.018 (the issue asks 0.10), tolerance 0.055
    assert res["misfit_history"][-1] < 1.5 * 0.5 * u.size * sigma**2  # measured 1.09 ½Nσ², tolerance 1.5
