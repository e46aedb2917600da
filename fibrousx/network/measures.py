"""What Fig. 1a–b shows of a network: length-weighted fibre orientation
distributions, the fibres in tension (the "aligned family", axial strain
above 1 %) and the window's principal stretch direction."""

from __future__ import annotations

import numpy as np


def angles(vectors) -> np.ndarray:
    """Directions of segment vectors (n, 2) in degrees, in [0°, 180°)."""
    v = np.asarray(vectors)
    return np.degrees(np.arctan2(v[:, 1], v[:, 0])) % 180.0


def orientation_histogram(angles, lengths, bins=18):
    """Length-weighted probability density (per degree) of angles in
    [0°, 180°): (bin centres, density)."""
    density, edges = np.histogram(np.asarray(angles) % 180.0, bins=bins, range=(0.0, 180.0),
                                  weights=lengths, density=True)
    return 0.5 * (edges[:-1] + edges[1:]), density


def orientation_tensor(angles, lengths):
    """Length-weighted ⟨n ⊗ n⟩ → (principal angle in degrees, order
    parameter S = λ₁ − λ₂ ∈ [0, 1]; 0 for an isotropic network)."""
    a = np.radians(angles)
    w = np.asarray(lengths) / np.sum(lengths)
    c2, s2 = np.sum(w * np.cos(2 * a)), np.sum(w * np.sin(2 * a))
    return float(np.degrees(0.5 * np.arctan2(s2, c2)) % 180.0), float(np.hypot(c2, s2))


def principal_direction(F) -> float:
    """Angle (degrees, in [0°, 180°)) of the largest principal stretch of the
    2×2 deformation gradient ``F`` in the deformed configuration (eigenvector of
    b = F Fᵀ); 45° for infinitesimal simple shear, ½ arctan(2/γ) at shear γ."""
    vals, vecs = np.linalg.eigh(np.asarray(F) @ np.asarray(F).T)
    v = vecs[:, np.argmax(vals)]
    return float(np.degrees(np.arctan2(v[1], v[0])) % 180.0)


def affine_fit(X, x) -> np.ndarray:
    """Least-squares F of x ≈ F X + c over points X (n, 2) → x (n, 2)."""
    A = np.column_stack([X, np.ones(len(X))])
    coef, *_ = np.linalg.lstsq(A, x, rcond=None)
    return coef[:2].T


def aligned(axial_strain, threshold=0.01) -> np.ndarray:
    """Mask of the elements stretched by more than ``threshold`` (Fig. 1b's red fibres)."""
    return np.asarray(axial_strain) > threshold


def initial_modulus(strain, stress) -> float:
    """Secant stiffness of the first increment of a curve from the origin."""
    return float(stress[1] / strain[1])


def crossing(x, y, level) -> float:
    """The first x where y rises through ``level`` (linear interpolation;
    the x before the first defined y if that is already above; nan if y
    never reaches it)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    above = np.flatnonzero(np.nan_to_num(y, nan=-np.inf) >= level)
    if len(above) == 0:
        return float("nan")
    i = above[0]
    if i == 0 or not np.isfinite(y[i - 1]):
        return float(x[max(i - 1, 0)])
    return float(np.interp(level, y[i - 1:i + 1], x[i - 1:i + 1]))


def knee_strain(strain, stress, factor=10.0) -> float:
    """The strain where the tangent stiffness first reaches ``factor`` times
    its initial value (the secant of the first increment); nan if never."""
    strain, stress = np.asarray(strain), np.asarray(stress)
    slope = np.diff(stress) / np.diff(strain)
    return crossing(0.5 * (strain[1:] + strain[:-1]), slope / initial_modulus(strain, stress), factor)
