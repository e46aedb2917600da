"""The automatic tangent against App. B's hand-derived tangent (numpy) and
against central differences of the stress, at ≥ 1000 random deformations
and at the states where principal stretches coincide (NOTES 5, traps)."""

import numpy as np
import pytest
from conftest import random_deformations
from scipy.spatial.transform import Rotation

from fibrousx import pointwise
from fibrousx.kinematics import principal_stretches_numpy
from fibrousx.materials import FibrousWang, PrincipalExponential
from fibrousx.verification import appendix_b as ab

#: Bound on the relative stress and tangent errors against App. B where the
#: principal stretches are distinct (smallest gap ≥ GAP): measured ≤ 3.9e-9
#: (stress) and ≤ 2.9e-9 (tangent) over the four materials.
TOL = 1e-8
GAP = 1e-2
#: The same against central differences of P (h = 1e-7): measured ≤ 7.4e-9.
TOL_FD = 2e-8
#: Nearly coincident stretches (gaps 1e-4 to 1e-2), where the trigonometric
#: eigenvalue formula is ill-conditioned: measured ≤ 8.7e-8 (App. B) and
#: ≤ 4.7e-8 (differences).
TOL_NEAR = 2e-7
#: Exactly coincident stretches (the special states): measured ≤ 7.3e-9.
TOL_COINCIDENT = 2e-8

MATERIALS = {
    "wide transition, m=1.4": FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.1, lambda_t=0.1, m=1.4),
    "paper, m=30": FibrousWang(E_b=2.0, nu=0.3, chi=50.0, lambda_c=1.02, m=30.0),
    "m=0": FibrousWang(E_b=1.0, nu=0.45, chi=5.0, lambda_c=1.04, m=0.0),
    "exponential": PrincipalExponential(E_b=1.0, nu=0.3, chi=0.25, C_k2=5.0),
}

SPECIAL = {
    "identity": np.eye(3),
    "uniaxial": np.diag([1.2, 0.95, 0.95]),
    "uniaxial transition": np.diag([1.1, 0.96, 0.96]),
    "equibiaxial": np.diag([1.16, 1.16, 0.8]),
    "equibiaxial 1.2": np.diag([1.2, 1.2, 0.75]),
    "equitriaxial": 1.12 * np.eye(3),
    "spherical, hoop equal": np.diag([1.3, 0.88, 0.88]),
    "spherical expansion": np.diag([0.8, 1.1, 1.1]),
    "1e-9 apart": np.diag([1.2, 1.2 + 1e-9, 0.9]),
    "1e-6 apart": np.diag([1.2, 1.2 + 1e-6, 0.9]),
}


def branches(mat):
    """Stretch intervals that cover each branch of the fibre law."""
    law = mat.fibre_law
    if hasattr(law, "lambda_1"):
        return ((law.lambda_1, law.lambda_2), (law.lambda_2, law.lambda_2 + 0.05))
    return ((1.0, 1.1),)


def reference(mat, F):
    sigma, C = ab.material_jacobian(F, mat.shear_modulus, mat.bulk_modulus, mat.fibre_law)
    return sigma, C


def errors(mat, Fs, axisymmetric=False):
    """Relative errors (stress, tangent) per F."""
    sig = pointwise.cauchy_stress(mat, Fs, axisymmetric=axisymmetric)
    A = pointwise.first_elasticity(mat, Fs, axisymmetric=axisymmetric)
    es, et = [], []
    for F, s, a in zip(Fs, sig, A):
        sr, Cr = reference(mat, F)
        es.append(np.linalg.norm(s - sr) / max(np.linalg.norm(sr), mat.E_b))
        et.append(np.linalg.norm(ab.jacobian_from_first_elasticity(F, a, s) - Cr) / np.linalg.norm(Cr))
    return np.array(es), np.array(et)


@pytest.mark.parametrize("name", MATERIALS)
def test_random_deformations_against_appendix_B(name, rng):
    mat = MATERIALS[name]
    Fs = random_deformations(rng, 1000, extra_stretches=branches(mat))
    lam = principal_stretches_numpy(Fs)
    for lo, hi in branches(mat):
        assert np.count_nonzero((lam > lo) & (lam < hi)) > 100  # every branch sampled
    es, et = errors(mat, Fs)
    gap = np.diff(np.sort(lam, axis=1), axis=1).min(axis=1)
    distinct = gap >= GAP
    assert np.count_nonzero(distinct) > 400
    assert es.max() < TOL, f"stress error {es.max():.2e}"
    assert et[distinct].max() < TOL, f"tangent error {et[distinct].max():.2e} at distinct stretches"
    assert et.max() < TOL_NEAR, f"tangent error {et.max():.2e} at nearly coincident stretches"


@pytest.mark.parametrize("name", MATERIALS)
def test_random_deformations_against_central_differences(name, rng):
    """A = ∂P/∂F against (P(F + h E_kL) − P(F − h E_kL)) / 2h.  Points within
    20h of a joint of the fibre law (where f''' jumps) are left out; h is
    small because the narrow transition (λt = 0.005) has f'''' ~ 1e6 E_f."""
    mat = MATERIALS[name]
    Fs = random_deformations(rng, 1000, extra_stretches=branches(mat))
    h = 1e-7
    joints = sorted({lo for lo, _ in branches(mat)})
    lam = principal_stretches_numpy(Fs)
    far = np.all([np.abs(lam - x).min(axis=1) > 20 * h for x in joints], axis=0)
    Fs = Fs[far]
    assert len(Fs) > 950
    E = np.eye(9).reshape(9, 3, 3)
    plus = (Fs[:, None] + h * E[None]).reshape(-1, 3, 3)
    minus = (Fs[:, None] - h * E[None]).reshape(-1, 3, 3)
    dP = (pointwise.first_piola_stress(mat, plus) - pointwise.first_piola_stress(mat, minus)) / (2 * h)
    A_fd = dP.reshape(len(Fs), 3, 3, 3, 3).transpose(0, 3, 4, 1, 2)  # [n, k, L, i, J] -> [n, i, J, k, L]
    A = pointwise.first_elasticity(mat, Fs)
    err = np.linalg.norm((A - A_fd).reshape(len(Fs), -1), axis=1) / np.linalg.norm(A.reshape(len(Fs), -1), axis=1)
    gap = np.diff(np.sort(principal_stretches_numpy(Fs), axis=1), axis=1).min(axis=1)
    assert err[gap >= GAP].max() < TOL_FD, f"max error {err[gap >= GAP].max():.2e}"
    assert err.max() < TOL_NEAR, f"max error {err.max():.2e}"


@pytest.mark.parametrize("state", SPECIAL)
@pytest.mark.parametrize("name", ["wide transition, m=1.4", "paper, m=30", "exponential"])
def test_coincident_stretches(name, state, rng):
    mat = MATERIALS[name]
    if state == "identity" and name == "exponential":
        pytest.skip("f'' of Eq. D7 jumps at λ = 1: the tangent at F = I is one-sided")
    Q = Rotation.random(random_state=rng).as_matrix()
    es, et = errors(mat, np.array([SPECIAL[state], Q @ SPECIAL[state] @ Q.T]))
    assert es.max() < TOL_COINCIDENT and et.max() < TOL_COINCIDENT, (es, et)


def test_coincident_stretches_at_a_joint():
    """Two equal stretches exactly at λ2, where f''' jumps: the regularised
    stretches split by ~ε there, so the equal-stretch limit becomes a divided
    difference of f' across the joint, off by O(ε Δf''') (measured 4.2e-6,
    tolerance 1e-5; the stress 5.0e-11, tolerance 1.5e-10)."""
    mat = MATERIALS["wide transition, m=1.4"]
    es, et = errors(mat, np.array([np.diag([1.15, 1.15, 0.8])]))
    assert es.max() < 1.5e-10 and et.max() < 1e-5, (es, et)


def test_prestressed_reference_state_tangent():
    """λ1 < 1 puts fibres in tension at F = I, where all three stretches
    coincide: the equal-stretch limit B4 is what the tangent must contain
    (measured: stress 1.6e-11, tangent 9.8e-11; tolerance 3e-10)."""
    with pytest.warns(UserWarning):
        mat = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.02, lambda_t=0.255, m=30.0)
    es, et = errors(mat, np.array([np.eye(3), np.diag([1.05, 1.05, 1.0])]))
    assert es.max() < 3e-10 and et.max() < 3e-10, (es, et)


AXI_COMPONENTS = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 2)]


@pytest.mark.parametrize("F", [np.diag([1.2, 0.8, 1.2]), np.diag([1.3, 0.9, 0.9]), np.eye(3),
                               np.array([[1.2, 0.1, 0], [0.05, 0.9, 0], [0, 0, 1.1]])])
def test_axisymmetric_stretches_and_tangent(F):
    """The 2×2-block + hoop eigenvalues: stress exact, and the tangent on the
    components an axisymmetric problem varies (rz block and hoop).  Measured
    ≤ 1.4e-11 (stress) and ≤ 4.6e-11 (tangent); tolerance 1.5e-10."""
    with pytest.warns(UserWarning):
        mat = FibrousWang(E_b=1.0, nu=0.3, chi=50.0, lambda_c=1.02, lambda_t=0.255, m=30.0)
    s = pointwise.cauchy_stress(mat, F, axisymmetric=True)
    A = pointwise.first_elasticity(mat, F, axisymmetric=True)
    sr, Cr = reference(mat, F)
    Ar = ab.first_elasticity_from_jacobian(F, Cr, sr)
    M = np.array([[A[i, j, k, l] for (k, l) in AXI_COMPONENTS] for (i, j) in AXI_COMPONENTS])
    Mr = np.array([[Ar[i, j, k, l] for (k, l) in AXI_COMPONENTS] for (i, j) in AXI_COMPONENTS])
    assert np.linalg.norm(s - sr) / max(np.linalg.norm(sr), 1.0) < 1.5e-10
    assert np.linalg.norm(M - Mr) / np.linalg.norm(Mr) < 1.5e-10


def test_principal_stretches_match_numpy(rng):
    """Regularised closed-form stretches against LAPACK, and finite at F = I."""
    import basix.ufl
    import dolfinx
    import ufl
    from mpi4py import MPI

    from fibrousx import compat
    from fibrousx.kinematics import Kinematics

    Fs = np.concatenate([random_deformations(rng, 200), [np.eye(3), np.diag([1.1, 1.1, 0.9])]])
    mesh = dolfinx.mesh.create_unit_interval(MPI.COMM_SELF, len(Fs))
    V = dolfinx.fem.functionspace(mesh, basix.ufl.element("DG", "interval", 0, shape=(3, 3)))
    Fh = dolfinx.fem.Function(V)
    Fh.x.array.reshape(-1, 9)[V.dofmap.list[:, 0]] = Fs.reshape(-1, 9)
    lam = ufl.as_vector(Kinematics(Fh).principal_stretches())
    values = compat.expression(lam, np.array([[0.5]])).eval(mesh, np.arange(len(Fs), dtype=np.int32))
    got = np.sort(np.asarray(values).reshape(len(Fs), 3), axis=1)
    want = np.sort(principal_stretches_numpy(Fs), axis=1)
    assert np.all(np.isfinite(got))
    # measured 5.0e-7 (the regularisation ε = 1e-6 shifts coincident ones by ≤ ε; tolerance 1e-6)
    # and 3.7e-11 without them (tolerance 1.2e-10)
    assert np.abs(got - want).max() < 1e-6
    assert np.abs(got - want)[:-2].max() < 1.2e-10
