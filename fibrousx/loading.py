"""The load on the cell, read from a case's ``[loading]`` table: the affine
contraction of the cell–matrix interface, along the model's axes
(:class:`Contraction`) or along the cell's principal axes
(:class:`PrincipalContraction`), or data given on the cell surface
(:mod:`fibrousx.surface_loads`).

u = −(ε_a (x − x_c), ε_a (y − y_c), ε_b (z − z_c)) on the interface (NOTES 7),
for a prolate spheroid with long axis z.  Given the volume contraction
c = 1 − V1/V0 and the polarisation β = (1 − (1−ε_b)/(1−ε_a))/c (Sec. 3.2):

    1 − ε_a = ((1 − c)/(1 − βc))^(1/3),   1 − ε_b = (1 − ε_a)(1 − βc),

using V1 = (4π/3)(1−ε_a)²(1−ε_b)R³ (the paper's V1 drops the 1/3).  A sphere
contracting by u0 has ε_a = ε_b = u0/R (NOTES 8).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from fibrousx import validation
from fibrousx.cell_shape import DEGENERATE, cell_shape, symmetry_normals
from fibrousx.errors import UserError


class LoadingError(UserError):
    """An impossible contraction or surface load."""


@dataclass(frozen=True)
class Contraction:
    """Contractile strains ε_a (radial/short axes) and ε_b (long axis z)."""

    epsilon_a: float = validation.param(float, hi=1, hi_open=True, doc="contractile strain across the long axis")
    epsilon_b: float = validation.param(float, hi=1, hi_open=True, doc="contractile strain along the long axis")

    #: a Dirichlet condition on the interface (not a traction)
    neumann = False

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

    def check_case(self, geometry, boundaries):
        """Nothing to check: every geometry has a long axis z."""

    def interface_displacement(self, problem):
        """(x ↦ u at full load, for x of shape (3, N); what to report)."""
        gdim, centre = problem.mesh.mesh.geometry.dim, problem.cell_centre
        return (lambda x: np.array(self.displacement(x[:gdim], centre))), {}

    def parameters(self) -> dict:
        return {"epsilon_a": self.epsilon_a, "epsilon_b": self.epsilon_b,
                "volume_contraction": self.volume_contraction, "beta": self.beta}


@dataclass(frozen=True)
class PrincipalContraction:
    """The affine contraction about the cell's centroid c along its principal
    axes e_1, e_2, e_3 (longest first; :mod:`fibrousx.cell_shape`):
    u = −E (x − c), E = Σ ε_k e_k e_kᵀ, so (ε_b, ε_a, ε_a) is the paper's
    prolate contraction (NOTES 7) with its long axis wherever the cell's is.
    ``axis`` gives the long axis instead (needs ε_2 = ε_3): for a cell whose
    principal axes are degenerate (:data:`fibrousx.cell_shape.DEGENERATE`),
    where two axes of unequal strains are refused."""

    epsilons: tuple
    axis: tuple | None = None

    neumann = False

    def __post_init__(self):
        where = "PrincipalContraction:"
        eps = _vector(where, "epsilons", self.epsilons)
        for e in self.epsilons:
            validation.check(where, "epsilons", e, hi=1, hi_open=True, error=LoadingError)
        object.__setattr__(self, "epsilons", tuple(map(float, eps)))
        if self.axis is not None:
            axis = _vector(where, "axis", self.axis)
            if not np.linalg.norm(axis) > 0:
                raise LoadingError(f"{where} axis = {list(self.axis)}: the long axis must be a nonzero vector")
            if eps[1] != eps[2]:
                raise LoadingError(f"{where} axis = {list(self.axis)}: a given axis takes epsilon_a, epsilon_b "
                                   f"(equal strains across it), not epsilons = {list(self.epsilons)}")
            object.__setattr__(self, "axis", tuple(map(float, axis / np.linalg.norm(axis))))

    @classmethod
    def prolate(cls, contraction: Contraction, axis=None):
        """ε_b along the long axis, ε_a across it."""
        return cls((contraction.epsilon_b, contraction.epsilon_a, contraction.epsilon_a), axis)

    @property
    def volume_contraction(self):
        return 1 - math.prod(1 - e for e in self.epsilons)

    def check_case(self, geometry, boundaries):
        """A 3D cell in a matrix; a given axis keeps every symmetry plane."""
        cell_in_matrix(geometry, "axes = 'principal'", dim=3)
        if self.axis is not None:
            n = np.asarray(self.axis)
            for k in symmetry_normals(geometry):
                if not (abs(n[k]) < 1e-12 or abs(abs(n[k]) - 1) < 1e-12):
                    raise LoadingError(f"axis = {[round(v, 6) for v in self.axis]}: {type(geometry).__name__} has the "
                                       f"symmetry plane {'xyz'[k]} = 0: the axis must lie in it or be normal to it")

    def strain_tensor(self, shape) -> np.ndarray:
        """E of the class docstring for the cell's :class:`~fibrousx.cell_shape.CellShape`."""
        e = self.epsilons
        if self.axis is not None:
            n = np.asarray(self.axis)
            return e[1] * np.eye(3) + (e[0] - e[1]) * np.outer(n, n)
        moments, axes = shape.principal
        for i, j in shape.degenerate_pairs():
            if e[i] != e[j]:
                raise LoadingError(f"[loading] axes = 'principal': the cell's principal axes {i + 1} and {j + 1} "
                                   f"are degenerate (second moments {moments[i]:.6g} and {moments[j]:.6g}, within "
                                   f"{DEGENERATE:.0%}) but their strains differ ({e[i]:g}, {e[j]:g}): give the "
                                   "long axis (axis = [x, y, z]) or an isotropic contraction (strain = ...)")
        return axes @ np.diag(e) @ axes.T

    def interface_displacement(self, problem):
        """(x ↦ u at full load; the cell's shape and the strain tensor, in the user's units)."""
        shape = cell_shape(problem.mesh)
        E, c = self.strain_tensor(shape), shape.centroid
        report = {"cell_shape": shape.report(problem.units.length), "strain_tensor": E.tolist()}
        return (lambda x: -E @ (x - c[:, None])), report

    def parameters(self) -> dict:
        return {"axes": "principal", "epsilons": list(self.epsilons), "axis": self.axis and list(self.axis),
                "volume_contraction": float(self.volume_contraction)}


def _vector(where, key, value) -> np.ndarray:
    """Three finite numbers."""
    if not isinstance(value, list | tuple) or len(value) != 3 or not all(
            validation.Check(float).accepts(v) for v in value):
        raise LoadingError(f"{where} {key} = {validation.show(value)}: must be a list of three finite numbers")
    return np.asarray(value, dtype=float)


def cell_in_matrix(geometry, what, dim=None):
    """Refuse a substrate (whose interface moves only radially) and, with
    ``dim``, a geometry of another dimension."""
    name = type(geometry).__name__
    if geometry.interface_components is not None:
        raise LoadingError(f"{what}: applies to a cell in a matrix, not to {name}")
    if dim is not None and geometry.dim != dim:
        raise LoadingError(f"{what}: applies to 3D geometries, not to {name} (its long axis is z)")


#: The forms of the affine contraction's strains in ``[loading]``.
CONTRACTION_FORMS = (("strain",), ("epsilon_a", "epsilon_b"), ("volume_contraction", "beta"), ("epsilons",))
#: ``[loading] axes``: the model's axes (long axis z) or the cell's principal axes.
AXES = ("z", "principal")


def _contraction(table):
    axes, rule = table.pop("axes", "z"), validation.Check(str, choices=AXES)
    if not rule.accepts(axes):
        raise LoadingError(f"axes = {validation.show(axes)}: must be {rule.requirement()}")
    axis = table.pop("axis", None)
    if axes == "z" and (axis is not None or "epsilons" in table):
        raise LoadingError(f"{'axis' if axis is not None else 'epsilons'}: needs axes = 'principal'")
    keys = tuple(sorted(table))
    if keys == ("strain",):
        contraction = Contraction.isotropic(table["strain"])
    elif keys == ("epsilon_a", "epsilon_b"):
        contraction = Contraction(table["epsilon_a"], table["epsilon_b"])
    elif keys == ("beta", "volume_contraction"):
        contraction = Contraction.from_volume(table["volume_contraction"], table["beta"])
    elif keys == ("epsilons",):
        return PrincipalContraction(table["epsilons"], axis)
    else:
        raise LoadingError(f"give one of {' | '.join(', '.join(f) for f in CONTRACTION_FORMS)}; "
                           f"got {', '.join(keys) or 'nothing'}")
    return PrincipalContraction.prolate(contraction, axis) if axes == "principal" else contraction


def _surface(cls):
    def build(table, base):
        from fibrousx import surface_loads

        kind = getattr(surface_loads, cls)
        missing = [f.name for f in dataclasses.fields(kind) if f.name not in table and
                   f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        if missing:  # before the constructor, whose TypeError names no key of [loading]
            raise LoadingError(f"{cls}: give {' and '.join(missing)}")
        if "file" in table and isinstance(table["file"], str):
            table["file"] = str((Path(base) / table["file"]).resolve())
        return kind(**table)
    return build


#: ``[loading] type``: name → (the keys it takes, build(table, base)).
TYPES = {
    "contraction": (("axes", "axis", *dict.fromkeys(k for form in CONTRACTION_FORMS for k in form)),
                    lambda table, base: _contraction(table)),
    "surface_displacement": (("file", "unit", "smoothing", "max_distance"), _surface("SurfaceDisplacement")),
    "traction": (("file", "unit", "smoothing", "max_distance"), _surface("SurfaceTraction")),
    "pressure": (("value",), _surface("Pressure")),
}


def keys(table) -> tuple:
    """The keys ``[loading]`` allows for its ``type`` (default "contraction")."""
    kind = table.get("type", "contraction") if isinstance(table, dict) else "contraction"
    return ("type", *TYPES.get(kind, TYPES["contraction"])[0])


class Load(Protocol):
    """What a ``[loading]`` table builds: a displacement of the cell
    interface (``neumann`` False: :class:`Contraction`, Sec. 2.3) or a
    traction on it (True)."""

    @property
    def neumann(self) -> bool: ...

    def check_case(self, geometry, boundaries) -> None: ...

    def parameters(self) -> dict: ...


def from_table(table: dict, base=".") -> Load:
    """The load of a ``[loading]`` table (files relative to ``base``), checked
    (files read too) before anything is meshed."""
    table = dict(table)
    kind = table.pop("type", "contraction")
    if kind not in TYPES:
        raise LoadingError(f"type = {validation.show(kind)}: choose one of {', '.join(TYPES)}")
    allowed, build = TYPES[kind]
    bad = sorted(set(table) - set(allowed), key=str)
    if bad:
        raise LoadingError(f"unknown key{'s' if len(bad) > 1 else ''} {', '.join(map(repr, bad))} "
                           f"for type = {kind!r}; allowed: {', '.join(allowed)}")
    return build(table, base)
