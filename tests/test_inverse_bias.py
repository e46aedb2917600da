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
