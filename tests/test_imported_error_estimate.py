"""The on-request error estimate of a user's case (issue 11 §4,
fibrousx.error_estimate): the two-mesh formula on a sequence of known
order, and a case run with ``[measures] error_estimate`` whose estimates
are checked against the radial reference solution."""

import math

import numpy as np
import pytest

from fibrousx import error_estimate
from fibrousx.case import Case, CaseError
from fibrousx.materials import FibrousWang
from fibrousx.run import run
from fibrousx.verification.spherical import solve_radial

FINITE = dict(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.02, m=30.0)


@pytest.mark.parametrize("direction", ["coarser", "finer"])
def test_two_mesh_error_of_a_sequence_of_the_assumed_order(direction):
    """φ(h) = 2 − 0.5 h (X_t) and a profile u(X, h) = −1/X² + 0.3 h² X
    at h = 0.2 and at √2 h or h/√2: with the formal order equal to the true
    one, Richardson's estimate is exact, so the estimate is the safety
    factor 3 times the true error (of the profile: its largest, at 3 X0)."""
    h = 0.2
    other = h * error_estimate.FACTORS[direction]
    X = np.linspace(1.0, 5.0, 200)

    def measures(h, censor=False):
        return {"X_t_over_R": 2 - 0.5 * h, "X_c_over_R": {"bound": ">", "value": 9.0} if censor else 4.0,
                "profile_r": {"X_over_R": X, "u": -1 / X**2 + 0.3 * h**2 * X}}

    own = error_estimate.headline(measures(h, censor=True))
    there = error_estimate.headline(measures(other), {k: v[2] for k, v in own.items()})
    records = error_estimate.two_mesh_errors(own, there, direction)
    assert records["u_r"]["error"] == pytest.approx(3 * 0.3 * h**2 * 3.0, rel=1e-12)
    assert records["u_r"]["X_over_R"] == [1.0, 1.5, 2.0, 3.0]
    assert records["u_r"]["value"][2] == pytest.approx(-1 / 4 + 0.3 * h**2 * 2, rel=1e-4)
    assert records["X_t_over_R"]["error"] == pytest.approx(3 * 0.5 * h, rel=1e-12)
    assert records["X_t_over_R"]["order_assumed"] == 1.0 and records["u_r"]["ratio"] == math.sqrt(2)
    assert records["X_c_over_R"]["error"] is None  # censored on one mesh


def test_a_bad_error_estimate_key_is_one_sentence():
    """A value not "coarser"/"finer", and a coarser mesh the geometry refuses (h_cell 0.4R × √2 is more
    than half the cell's semi-axis): refused by Case, before any mesh."""
    case = {"geometry": {"type": "AxisymmetricCell", "L": 20.0, "outer": "sphere", "h_cell": 0.4, "growth": 0.8},
            "material": {"type": "FibrousWang", **FINITE}, "loading": {"epsilon_a": 0.25, "epsilon_b": 0.25},
            "measures": {"error_estimate": "both"}}
    with pytest.raises(CaseError, match=r"\[measures\] error_estimate = 'both'"):
        Case.from_dict(case)
    case["measures"]["error_estimate"] = "coarser"
    with pytest.raises(CaseError, match=r"error_estimate = 'coarser': the coarser mesh .* refused: .*too coarse"):
        Case.from_dict(case)
    case["measures"]["error_estimate"] = "finer"
    assert Case.from_dict(case).error_estimate == "finer"


def test_a_case_with_an_error_estimate_bounds_its_true_error(tmp_path):
    """A sphere in a fixed spherical shell (axisymmetric, L = 20R, h_cell
    0.3R, growth 0.6, P2), fibrous law, 25 % contraction, with
    ``error_estimate = "coarser"``: results.json holds the estimate of u
    along each profile line (X0 to 3 X0) and of X_t; each exceeds the
    true error (against the radial BVP: the largest over 1 ≤ X ≤ 3 for u)
    and is within 2× of its measured ratio to it."""
    case = Case.from_dict({
        "geometry": {"type": "AxisymmetricCell", "L": 20.0, "outer": "sphere", "h_cell": 0.3, "growth": 0.6},
        "material": {"type": "FibrousWang", **FINITE}, "loading": {"epsilon_a": 0.25, "epsilon_b": 0.25},
        "measures": {"error_estimate": "coarser"}})
    results = run(case, tmp_path / "out", fields=False, quiet=True)
    estimate = results["error_estimate"]
    ref = solve_radial(FibrousWang(**FINITE), 0.25, 20.0)
    X = np.linspace(1.0, 3.0, 81)
    true = {}
    for line in ("r", "z"):
        profile = results["measures"][f"profile_{line}"]
        true[f"u_{line}"] = np.abs(np.interp(X, profile["X_over_R"], profile["u"]) - ref.u(X)).max()
    true["X_t_over_R"] = abs(results["measures"]["X_t_over_R"] - ref.transmission_distance(1.02))
    ratios = {name: estimate["measures"][name]["error"] / true[name] for name in true}
    print("estimate / true error:", {name: f"{estimate['measures'][name]['error']:.2e} / {true[name]:.2e}"
                                     for name in true})
    # measured: estimate/true error 3.2 (u along r), 4.9 (u along z), 8.0 (X_t); asserted ≥ 1 (a bound) and at
    # most twice the measured ratio (6.5, 10, 16): the safety factor 3 over Richardson, times the formal orders'
    # misfit on this mesh
    upper = {"u_r": 6.5, "u_z": 10.0, "X_t_over_R": 16.0}
    assert all(1 <= ratios[name] <= upper[name] for name in upper), ratios
    assert estimate["other_mesh"]["h_cell"] == pytest.approx(0.3 * math.sqrt(2))
