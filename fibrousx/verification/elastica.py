"""The elastica: an inextensible, shear-rigid cantilever under a dead tip
force perpendicular to its straight reference axis (Timoshenko & Gere §7.7).

Clamped at s = 0 along x, force P along +y at s = L; α = P L²/EI.
With φ the slope, EI φ'' = −P cos φ and φ'(L) = 0, so
½ φ'² = (P/EI)(sin φ_L − sin φ) and

    √α = ∫₀^{φ_L} dφ / √(2 (sin φ_L − sin φ)),
    x_L / L = √(2 sin φ_L / α),
    y_L / L = (1/√(2α)) ∫₀^{φ_L} sin φ dφ / √(sin φ_L − sin φ).

The integrands' 1/√ endpoint singularity is removed by sin φ = sin φ_L (1 − v²).
"""

from __future__ import annotations

import math

from scipy.integrate import quad
from scipy.optimize import brentq


def _integral(phi_L, g):
    """∫₀^{φ_L} g(φ) dφ / √(sin φ_L − sin φ) with sin φ = sin φ_L (1 − v²)."""
    s = math.sin(phi_L)

    def integrand(v):
        sin_phi = s * (1 - v * v)
        cos_phi = math.sqrt(max(1 - sin_phi**2, 0.0))
        # dφ = 2 s v dv / cos φ;  √(s − sin φ) = √s v
        return g(sin_phi) * 2 * math.sqrt(s) / cos_phi

    return quad(integrand, 0.0, 1.0, limit=200, epsabs=0.0, epsrel=1e-9)[0]


def tip_slope(alpha: float) -> float:
    """φ_L of the cantilever with load parameter α = P L²/EI."""
    if alpha <= 0:
        raise ValueError("alpha must be positive")
    f = lambda phi: _integral(phi, lambda s: 1.0) / math.sqrt(2) - math.sqrt(alpha)  # noqa: E731
    return brentq(f, 1e-9, math.pi / 2 - 1e-4, xtol=1e-14)  # α up to ~100


def tip_position(alpha: float) -> tuple[float, float]:
    """(x_L/L, y_L/L) of the elastica tip."""
    phi = tip_slope(alpha)
    return math.sqrt(2 * math.sin(phi) / alpha), _integral(phi, lambda s: s) / math.sqrt(2 * alpha)
