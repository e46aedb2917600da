"""The cell's forces from a parametric inversion (fibrousx.inverse.parametric:
contractility and its standard error) and imported-cell inversions."""

import numpy as np
import pytest

MATERIAL = {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 10.0, "lambda_c": 1.04, "m": 5.0}


def spheroid(h_cell=0.15, growth=0.5, material=None, loading=None):
    from fibrousx.case import Case

    return Case.from_dict({"geometry": {"type": "AxisymmetricCell", "R": 1.0, "alpha": 0.4, "L": 8.0,
                                        "h_cell": h_cell, "growth": growth, "h_max": 1.5},
                           "material": material or MATERIAL,
                           "loading": loading or {"volume_contraction": 0.3, "beta": 0.8}}, name="spheroid")


def shell(n, seed=1, inner=1.6, outer=4.0):
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return d * rng.uniform(inner, outer, n)[:, None]


def test_contractility_gradient_equals_forward_solves():
    """dC/dp along the sensitivities (residual assemblies at u ± h w) equals
    central differences of converged forward solves, for ε_a, ε_b and λc;
    the drift moves no force."""
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import contractility_estimate
    from fibrousx.tractions import contractility, nodal_forces

    model = BeadModel(spheroid(), shell(20), material=("lambda_c",))
    p = model.initial()
    n = len(p)
    est = contractility_estimate(model, p, np.eye(n), [True] * n)
    g = np.array([est["gradient"][k] for k in model.names])
    fd = np.zeros(n)
    for j in range(3):  # ε_a, ε_b, λc
        h = 2e-5 * max(abs(p[j]), 1.0)
        side = []
        for step in (h, -h):
            q = p.copy()
            q[j] += step
            model.solve(q)
            side.append(contractility(*nodal_forces(model.problem)))
        fd[j] = (side[0] - side[1]) / (2 * h)
    model.destroy()
    error = np.abs(g[:3] - fd[:3]) / np.abs(fd[:3])
    # measured 4.9e-9, 3.5e-9, 5.4e-7 (λc: the finite differences' own h² error, 1.35e-5 at h = 1e-4),
    # tolerance 1.6e-6
    assert error.max() < 1.6e-6, error
    assert np.all(g[3:] == 0.0)
    assert est["std_error"] == pytest.approx(np.linalg.norm(g), rel=1e-12)  # Σ = I


PAPER_GEL = {"type": "FibrousWang", "E_b": 1.0, "nu": 0.3, "chi": 50.0, "lambda_c": 1.04, "m": 30.0}


def test_linear_tfm_in_a_fibrous_gel_overestimates_contraction_and_underestimates_force():
    """Bead data of the paper's fibrous gel (20 % volume contraction, β =
    0.8, fine mesh), inverted with the fibrous gel itself and with a linear
    gel at the fibrous gel's E_b (coarse mesh; benchmarks/bench_tfm_bias.py
    at a small size): the fibrous fit recovers the volume contraction and
    the contractility of the fine forward solve; the linear one needs about
    twice the contraction and still pulls with less force."""
    from fibrousx.inverse.beads import Beads
    from fibrousx.inverse.model import BeadModel
    from fibrousx.inverse.parametric import fit
    from fibrousx.loading import Contraction
    from fibrousx.tractions import contractility, nodal_forces

    x = shell(300)
    truth = Contraction.from_volume(0.2, 0.8)
    loading = {"volume_contraction": 0.2, "beta": 0.8}
    fine = BeadModel(spheroid(0.06, 0.3, PAPER_GEL, loading), x)
    u = fine.displacements(np.array([truth.epsilon_a, truth.epsilon_b, 0.02, -0.01, 0.03]))
    C_true = contractility(*nodal_forces(fine.problem))
    fine.destroy()
    found = {}
    for name, material in (("fibrous", PAPER_GEL), ("linear", {"type": "LinearElastic", "E_b": 1.0, "nu": 0.3})):
        model = BeadModel(spheroid(material=material, loading=loading), x)
        res = fit(model, Beads(x, u, None, np.arange(len(x)) + 2, "R"))
        model.destroy()
        eps = res["x"][:2]
        found[name] = (Contraction(*eps).volume_contraction - 0.2, res["contractility"]["value"] / C_true - 1)
    assert abs(found["fibrous"][0]) < 3e-4 and abs(found["fibrous"][1]) < 1e-3  # measured 1e-4, 2e-4
    assert found["linear"][0] > 0.15  # measured +0.222: 42 % instead of 20 %
    assert found["linear"][1] < -0.2  # measured −29.5 % at E_b
