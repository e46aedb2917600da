"""App. B's spatial tangent, implemented by hand in numpy (Eqs. 3, B1–B4).

This is the independent check of the automatic derivatives of the UFL energy:
it shares nothing with :mod:`fibrousx.materials` but the 1-D fibre law.
C^MJ is Abaqus' material Jacobian, the Jaumann-rate tangent of the Kirchhoff
stress divided by J.  (Eq. B1 calls τ "the second Piola–Kirchhoff stress
τ = σ/J"; it is the Kirchhoff stress τ = Jσ.)
"""

from __future__ import annotations

import numpy as np

I3 = np.eye(3)


def _sym_kl(T):
    """Minor symmetrisation in the last index pair."""
    return 0.5 * (T + T.transpose(0, 1, 3, 2))


def bulk_stress_tangent(F, mu, kappa):
    """σ^b (Eq. 3) and C^b (Eq. B2) of the neo-Hookean part."""
    J = np.linalg.det(F)
    Bb = F @ F.T * J ** (-2.0 / 3.0)
    sigma = kappa * (J - 1) * I3 + mu / J * (Bb - np.trace(Bb) / 3 * I3)
    d, B = I3, Bb
    C = (mu / J) * (
        0.5 * (np.einsum("ik,jl->ijkl", d, B) + np.einsum("ik,jl->ijkl", B, d)
               + np.einsum("il,jk->ijkl", d, B) + np.einsum("il,jk->ijkl", B, d))
        - 2.0 / 3.0 * np.einsum("ij,kl->ijkl", d, B)
        - 2.0 / 3.0 * np.einsum("ij,kl->ijkl", B, d)
        + 2.0 / 9.0 * np.trace(B) * np.einsum("ij,kl->ijkl", d, d)
    ) + kappa * (2 * J - 1) * np.einsum("ij,kl->ijkl", d, d)
    return sigma, C


def fibre_stress_tangent(F, law, coincide=1e-7):
    """σ^f (Eq. 3) and C^f (Eq. B2), with the equal-stretch limit Eq. B4
    (NOTES 5) where two stretches differ by less than ``coincide``."""
    J = np.linalg.det(F)
    lam2, n = np.linalg.eigh(F @ F.T)
    lam = np.sqrt(lam2)
    df, d2f = law.df(lam), law.d2f(lam)
    s = df * lam / J  # σ_a, Eq. B3
    ds = (lam * d2f + df) / J  # dσ_a/dλ_a
    nn = [np.outer(n[:, a], n[:, a]) for a in range(3)]
    sigma = sum(s[a] * nn[a] for a in range(3))
    C = np.zeros((3, 3, 3, 3))
    for a in range(3):
        C += (lam[a] ** 2 * d2f[a] - lam[a] * df[a]) / J * np.einsum("i,j,k,l->ijkl", *(n[:, a],) * 4)
        for b in range(3):
            if a == b:
                continue
            if abs(lam[a] - lam[b]) < coincide:
                G = 0.5 * ds[a] * lam[a] - s[a]  # Eq. B4
            else:
                G = (s[b] * lam2[a] - s[a] * lam2[b]) / (lam2[b] - lam2[a])
            na, nb = n[:, a], n[:, b]
            C += G * (np.einsum("i,j,k,l->ijkl", na, nb, na, nb) + np.einsum("i,j,k,l->ijkl", na, nb, nb, na))
    C += np.einsum("ik,jl->ijkl", I3, sigma) + np.einsum("ik,jl->ijkl", sigma, I3)
    return sigma, C


def material_jacobian(F, mu, kappa, law=None):
    """σ and the minor-symmetrised C^MJ = C^b + C^f of App. B."""
    sigma, C = bulk_stress_tangent(F, mu, kappa)
    if law is not None:
        sf, Cf = fibre_stress_tangent(F, law)
        sigma, C = sigma + sf, C + Cf
    return sigma, _sym_kl(C)


def first_elasticity_from_jacobian(F, C_MJ, sigma):
    """A_iJkL from a minor-symmetric C^MJ (inverse of the map below)."""
    J = np.linalg.det(F)
    tau = J * sigma
    spin = _sym_kl(np.einsum("ik,jl->ijkl", I3, sigma) + np.einsum("ik,jl->ijkl", sigma, I3))
    c = J * (C_MJ - spin)
    Fi = np.linalg.inv(F)
    return np.einsum("Jj,Ll,ijkl->iJkL", Fi, Fi, c + np.einsum("ik,jl->ijkl", I3, tau))


def jacobian_from_first_elasticity(F, A, sigma):
    """C^MJ from A_iJkL = ∂P_iJ/∂F_kL (the automatic tangent):
    c^τC_ijkl = F_jJ F_lL A_iJkL − δ_ik τ_jl,
    C^MJ = c^τC/J + sym_kl(δ_ik σ_jl + σ_ik δ_jl)."""
    J = np.linalg.det(F)
    tau = J * sigma
    c = np.einsum("jJ,lL,iJkL->ijkl", F, F, A) - np.einsum("ik,jl->ijkl", I3, tau)
    C = c / J + np.einsum("ik,jl->ijkl", I3, sigma) + np.einsum("ik,jl->ijkl", sigma, I3)
    return _sym_kl(C)
