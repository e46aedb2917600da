"""Newton's method at a material point converges quadratically where
principal stretches coincide: this is what a wrong equal-stretch limit of
the tangent would break (NOTES, numerical traps).

Unknown: a symmetric stretch U (6 components); equation: its Biot stress
sym P(U) equals that of a target state U*."""

import numpy as np
import pytest

from fibrousx import pointwise
from fibrousx.materials import FibrousWang

PAIRS = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
BASIS = np.zeros((6, 3, 3))
for q, (k, l) in enumerate(PAIRS):
    BASIS[q, k, l] = BASIS[q, l, k] = 1.0


def biot(P):
    S = 0.5 * (P + P.T)
    return np.array([S[k, l] for k, l in PAIRS])


def newton(mat, U_target, U_start, tol=1e-13, max_iter=12):
    target = biot(pointwise.first_piola_stress(mat, U_target))
    x = np.array([U_start[k, l] for k, l in PAIRS])
    history = []
    for _ in range(max_iter):
        U = np.einsum("q,qij->ij", x, BASIS)
        U[np.diag_indices(3)] = x[:3]
        r = biot(pointwise.first_piola_stress(mat, U)) - target
        history.append(np.linalg.norm(r) / mat.E_b)
        if history[-1] < tol:
            break
        A = pointwise.first_elasticity(mat, U)
        K = np.stack([biot(np.einsum("iJkL,kL->iJ", A, BASIS[q])) for q in range(6)], axis=1)
        x = x - np.linalg.solve(K, r)
    return np.array(history)


STATES = {
    "identity": np.eye(3),
    "uniaxial": np.diag([1.2, 0.95, 0.95]),
    "equibiaxial": np.diag([1.1, 1.1, 0.85]),
    "spherically symmetric": np.diag([1.3, 0.88, 0.88]),
}


@pytest.mark.parametrize("state", STATES)
def test_quadratic_convergence_at_coincident_stretches(state, rng):
    """Measured: 6, 7, 6, 8 iterations (identity, uniaxial, equibiaxial,
    spherical) to below 1e-13 E_b; last orders 2.00, 1.98, 1.96, 2.09.
    Asserted: at most 10 iterations, last order > 1.7 (a Jacobian wrong in the
    equal-stretch limit gives order 1)."""
    with pytest.warns(UserWarning):  # λ1 < 1: fibres active at F = I as well
        mat = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.02, lambda_t=0.255, m=30.0)
    U_star = STATES[state]
    dU = rng.uniform(-1, 1, (3, 3))
    history = newton(mat, U_star, U_star + 0.01 * (dU + dU.T))
    assert history[-1] < 1e-13, history
    assert len(history) <= 10, history
    # observed order of the last steps that are above round-off
    r = history[history > 1e-12]
    orders = np.log(r[2:] / r[1:-1]) / np.log(r[1:-1] / r[:-2])
    assert len(orders) >= 1 and orders[-1] > 1.7, (history, orders)
