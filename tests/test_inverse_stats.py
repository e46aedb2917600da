"""Statistics of the parametric inversion: the coverage of the
contractility's standard error (fibrousx.inverse.parametric.
contractility_estimate) over noise seeds of same-mesh data (statistics
apart from discretisation error).

The spheroid of tests/test_inverse.py (α = 0.4, fibrous gel, 300 beads in
1.6 R < ρ < 4 R, ε_a = 0.1, ε_b = 0.3 and a drift), data made on the
inversion's own mesh at the truth plus Gaussian noise of 5 % of the largest
bead displacement.  A full nonlinear fit per seed costs a few forward
solves, so the 400 seeds use the Gauss–Newton linearisation about the truth
(one forward solve, one Jacobian, one contractility gradient): p̂ = p +
(JᵀJ)⁻¹Jᵀe, s² = SSR/(N − p), Ĉ = C(u + Σ_j w_j Δp_j) at the tangent state
(the reactions' own nonlinearity kept, residual assemblies only) — the
coverage of a linearised standard error; ten full fits show that the fit's
contractility and standard error are the linearised ones.
"""

import numpy as np
from test_inverse import TRUTH, beads, case, shell

SEEDS = 400
NOISE = 0.05


def test_contractility_standard_error_covers_the_noise_free_value():
    """The noise-free contractility C₀ lies within ±1.96 standard errors of
    the estimate in 95 % of the seeds (binomial sd √(0.95·0.05/400) =
    0.011); the full fits' contractility equals the linearised estimate to a
    small fraction of its standard error, and their standard error the
    linearised one."""
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import contractility_estimate, fit
    from fibrousx.tractions import contractility, nodal_forces

    model = BeadModel(case(), shell())
    n_par = len(model.names)
    d0 = model.displacements(TRUTH)
    J = model.jacobian(TRUTH).reshape(-1, n_par)
    JtJ_inv = np.linalg.inv(J.T @ J)
    at_truth = contractility_estimate(model, TRUTH, JtJ_inv, [True] * n_par)
    C0 = at_truth["value"]
    g = np.array([at_truth["gradient"][k] for k in model.names])
    problem, w = model.problem, model.sensitivities()
    u0 = problem.u.x.array.copy()
    sigma = NOISE * np.abs(d0).max()
    rng = np.random.default_rng(12)
    hits, z, linear = 0, [], []
    for seed in range(SEEDS):
        e = sigma * rng.standard_normal(d0.size)
        dp = JtJ_inv @ (J.T @ e)
        s2 = np.sum((e - J @ dp) ** 2) / (d0.size - n_par)
        se = np.sqrt(s2 * g @ JtJ_inv @ g)
        problem.u.x.array[:] = u0 + sum(dp[j] * w[k] for j, k in enumerate(model.names) if k in w)
        C = contractility(*nodal_forces(problem))
        hits += abs(C - C0) < 1.96 * se
        z.append((C - C0) / se)
        if seed < 10:
            linear.append((e, C, se))
    problem.u.x.array[:] = u0
    coverage = hits / SEEDS
    print("contractility coverage", coverage, "mean z", np.mean(z), "sd z", np.std(z), "C0", C0)
    shifts, ratios = [], []
    for e, C, se in linear:
        res = fit(model, beads(model.x, d0 + e.reshape(d0.shape)), x0=TRUTH)
        shifts.append(abs(res["contractility"]["value"] - C) / se)
        ratios.append(res["contractility"]["std_error"] / se - 1)
    model.destroy()
    print("full fits: |C_fit − C_lin| / SE", max(shifts), "SE_fit/SE_lin − 1", np.abs(ratios).max())
    assert 0.917 < coverage < 0.983, coverage  # measured 0.9625 (z: mean 0.088, sd 0.996); 0.95 ± 3 binomial sd
    assert max(shifts) < 0.035, shifts  # measured 0.0117 standard errors, tolerance 0.035
    assert np.abs(ratios).max() < 0.035, ratios  # measured 0.0107, tolerance 0.035
