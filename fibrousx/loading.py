"""Cell contraction: the affine displacement of the cell–matrix interface.

u = −(ε_a (x − x_c), ε_a (y − y_c), ε_b (z − z_c)) on the interface (NOTES 7),
for a prolate spheroid with long axis z.  Given the volume contraction
c = 1 − V1/V0 and the polarisation β = (1 − (1−ε_b)/(1−ε_a))/c (Sec. 3.2):

    1 − ε_a = ((1 − c)/(1 − βc))^(1/3),   1 − ε_b = (1 − ε_a)(1 − βc),

using V1 = (4π/3)(1−ε_a)²(1−ε_b)R³ (the paper's V1 drops the 1/3).  A sphere
contracting by u0 has ε_a = ε_b = u0/R (NOTES 8).
"""

from __future__ import annotations

from dataclasses import dataclass

from fibrousx import validation
from fibrousx.errors import UserError


class LoadingError(UserError):
    """An impossible contraction."""


@dataclass(frozen=True)
class Contraction:
    """Contractile strains ε_a (radial/short axes) and ε_b (long axis z)."""

    epsilon_a: float = validation.param(float, hi=1, hi_open=True, doc="contractile strain across the long axis")
    epsilon_b: float = validation.param(float, hi=1, hi_open=True, doc="contractile strain along the long axis")

    def __post_init__(self):
        validation.validate(self, LoadingError)

    @classmethod
    def isotropic(cls, strain):
        """A sphere contracting by u0/R = ``strain`` (Fig. 2)."""
        validation.check("Contraction:", "strain", strain, hi=1, hi_open=True, error=LoadingError)
        return cls(strain, strain)

    @classmethod
    def from_volume(cls, volume_contraction, beta):
        """From c = 1 − V1/V0 and β (Figs. 3–4)."""
        c = validation.check("Contraction:", "volume_contraction", volume_contraction, lo=0, hi=1, hi_open=True,
                             error=LoadingError)
        validation.check("Contraction:", "beta", beta, lo=0, hi=1, error=LoadingError)
        one_a = ((1 - c) / (1 - beta * c)) ** (1 / 3)
        return cls(1 - one_a, 1 - one_a * (1 - beta * c))

    @property
    def volume_contraction(self):
        return 1 - (1 - self.epsilon_a) ** 2 * (1 - self.epsilon_b)

    @property
    def beta(self):
        c = self.volume_contraction
        return (1 - (1 - self.epsilon_b) / (1 - self.epsilon_a)) / c if c else 0.0

    def displacement(self, x, centre):
        """The interface displacement at points x (shape (gdim, N)) about the
        cell centre (gdim,), as a list of components; the last coordinate is
        the long axis (z, or z of the axisymmetric (r, z) plane)."""
        strains = [self.epsilon_a] * (len(centre) - 1) + [self.epsilon_b]
        return [-e * (xi - c) for e, xi, c in zip(strains, x, centre)]
