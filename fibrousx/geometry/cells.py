"""A spheroidal cell cavity (x/a)² + (y/a)² + ((z − z_c)/b)² = 1 in a matrix
(Sec. 3.1–3.3, Figs. 2–4, 6a–c), one class per model:

- :class:`AxisymmetricCell`: the (r, z) quarter of a box [0, L]² (a cylinder
  when revolved) or of a ball ρ ≤ L, the plane z = 0 a symmetry plane;
- :class:`CellPairAxisymmetric`: two cells on a common axis, centre distance
  d, the plane z = 0 midway between them a symmetry plane;
- :class:`OctantCell`: the octant [0, L]³ (or of the ball ρ ≤ L) with the
  symmetry planes x, y, z = 0;
- :class:`FullBoxCell`: the whole cell in the box [−L, L]³, no symmetry.

3D boundary names say their plane: ``sym_x`` is x = 0, ``outer_x`` x = L
(both x = ±L in the full box).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fibrousx import validation
from fibrousx.geometry.base import CELL, Boundary, Geometry, GeometryError, length, symmetry

_BALL = ("box", "sphere")


def _rollers(names, tags):
    """Outer coordinate planes, rollers (the paper's "symmetry"), normal to axis k."""
    return tuple(Boundary(n, t, k, "roller") for k, (n, t) in enumerate(zip(names, tags)))


#: A spherical outer boundary is fixed (a roller there is a fixed radial displacement).
OUTER_SPHERE = Boundary("outer", 8, None, "fixed")


@dataclass(frozen=True, kw_only=True)
class SpheroidalCell(Geometry):
    """What the spheroidal cell models share: semi-axes a (across) and b
    (along the long axis z), the matrix size L; :meth:`spheroid` gives a and b
    from the size R and shape α."""

    a: float = length(1.0, "semi-axis of the cell across its long axis")
    b: float = length(1.0, "semi-axis along the long axis z")
    L: float = length(20.0, "size of the matrix")

    EXTENT = ("L",)
    LENGTHS = Geometry.LENGTHS + ("a", "b", "L")
    #: the model holds the whole cell (no symmetry plane)
    whole = False
    #: the outer boundary is the sphere ρ = L
    ball = False

    @classmethod
    def spheroid(cls, *, R=1.0, alpha=0.0, **kw):
        """Prolate spheroid of size R = a^(2/3) b^(1/3) and shape α = 1 − a/b (NOTES 6)."""
        validation.check(f"{cls.__name__}:", "R", R, lo=0, lo_open=True, error=GeometryError)
        validation.check(f"{cls.__name__}:", "alpha", alpha, lo=0, hi=1, hi_open=True, error=GeometryError)
        return cls(a=R * (1 - alpha) ** (1 / 3), b=R * (1 - alpha) ** (-2 / 3), **kw)

    @property
    def R(self):
        return self.a ** (2 / 3) * self.b ** (1 / 3)

    @property
    def cell_centre(self):
        return (0.0,) * self.dim

    def check(self):
        super().check()
        name = type(self).__name__
        if self.ball and self.a != self.b:
            raise GeometryError(f"{name}: outer = 'sphere' needs a spherical cell (a = b)")
        extent = max(self.a, self.cell_centre[-1] + self.b)
        if extent >= self.L:
            raise GeometryError(f"{name}: the cell (extent {extent:g}) does not fit in the matrix L = {self.L:g}")
        if self.h_cell > min(self.a, self.b) / 2:
            raise GeometryError(f"{name}: h_cell = {self.h_cell:g} is too coarse for a cell of semi-axes "
                                f"{self.a:g}, {self.b:g}")

    def _refinement(self):
        a, b, z0, L = self.a, self.b, self.cell_centre[-1], self.L
        if self.dim == 2:  # the cell's arc x = a sin t, z = z0 + b cos t in the (r, z) quarter
            t = np.linspace(0, np.pi if z0 else np.pi / 2, 1001)
            entity = np.column_stack([a * np.sin(t), z0 + b * np.cos(t)])
            S0 = float(np.sum(np.linalg.norm(np.diff(entity, axis=0), axis=1)))
            lo, hi = (0.0, 0.0), (L, L)
        else:  # the spheroid's octant, or all of it
            theta = np.linspace(0, np.pi if self.whole else np.pi / 2, 61)
            phi = np.linspace(0, 2 * np.pi if self.whole else np.pi / 2, 241 if self.whole else 61)
            T, P = np.meshgrid(theta, phi, indexing="ij")
            entity = np.column_stack([(a * np.sin(T) * np.cos(P)).ravel(), (a * np.sin(T) * np.sin(P)).ravel(),
                                      (b * np.cos(T)).ravel()])
            dA = a * np.sin(theta) * np.sqrt((b * np.sin(theta)) ** 2 + (a * np.cos(theta)) ** 2)
            S0 = float(np.trapezoid(dA, theta) * (phi[-1] - phi[0]))
            lo, hi = ((-L,) * 3, (L,) * 3) if self.whole else ((0.0,) * 3, (L,) * 3)

        def inside(p):
            q = (p[:, :-1] ** 2).sum(axis=1) / a**2 + (p[:, -1] - z0) ** 2 / b**2
            return (q > 1) & ((p**2).sum(axis=1) <= L**2 if self.ball else True)

        return lo, hi, inside, entity, S0

    def _cut_cell(self, gmsh, domain):
        """Cut the cell (a dilated unit disc or ball at the cell centre) out of ``domain``."""
        occ = gmsh.model.occ
        c = self.cell_centre
        if self.dim == 2:
            cav = occ.addDisk(0, c[1], 0, 1, 1)
            occ.dilate([(2, cav)], 0, c[1], 0, self.a, self.b, 1)
        else:
            cav = occ.addSphere(0, 0, 0, 1)
            occ.dilate([(3, cav)], 0, 0, 0, self.a, self.a, self.b)
        occ.cut([(self.dim, domain)], [(self.dim, cav)])
        occ.synchronize()

    def _quarter(self, gmsh):
        """The domain [0, L]^dim, or its part in the ball ρ ≤ L."""
        occ = gmsh.model.occ
        L = self.L
        if self.dim == 2:
            domain = occ.addDisk(0, 0, 0, L, L) if self.ball else occ.addRectangle(0, 0, 0, L, L)
            if self.ball:
                quad = occ.addRectangle(0, 0, 0, L, L)
                domain = occ.intersect([(2, domain)], [(2, quad)])[0][0][1]
            return domain
        domain = occ.addBox(0, 0, 0, L, L, L)
        if self.ball:
            ball = occ.addSphere(0, 0, 0, L)
            domain = occ.intersect([(3, ball)], [(3, domain)])[0][0][1]
        return domain

    def _name_planes(self, gmsh, planes, outer):
        """Name the faces of a quarter/octant model: on the plane x_k = 0
        ``planes[k]``, on x_k = L ``outer[k]``, other faces reaching ρ = L
        "outer", the rest the cell; refine towards the cell."""
        L, dim = self.L, self.dim
        eps = 1e-4 * L  # OCC bounding boxes are loose by ~1e-6 L
        groups = {b.name: [] for b in self.boundaries}
        for tag, box in self.bounding_boxes(gmsh):
            lo, hi = box[:dim], box[3:3 + dim]
            name = next((planes[k] for k in range(dim) if hi[k] < eps), None)
            name = name or next((outer[k] for k in range(dim) if lo[k] > L - eps), None)
            groups[name or ("outer" if max(hi) > L - eps else "cell")].append(tag)
        self._finish(gmsh, groups)

    def _finish(self, gmsh, groups):
        self.size_field(gmsh, groups["cell"], self.dim - 1)
        self.name_groups(gmsh, groups, [t for _, t in gmsh.model.getEntities(self.dim)])

    def profile_lines(self) -> dict:
        """Lines for displacement profiles: name → (start on the cell, unit
        direction, length); the first (along the long axis z) is the main one."""
        c = np.asarray(self.cell_centre)
        ez, ex = np.eye(self.dim)[-1], np.eye(self.dim)[0]
        return {"z": (tuple(c + self.b * ez), tuple(ez), self.L - c[-1] - self.b),
                "r": (tuple(c + self.a * ex), tuple(ex), self.L - self.a)}


@dataclass(frozen=True, kw_only=True)
class AxisymmetricCell(SpheroidalCell):
    """A spheroidal cell in the (r, z) quarter of a box [0, L]² (``outer =
    "box"``; rollers on r = L and z = L) or of a ball (``outer = "sphere"``,
    the spherical shell R ≤ ρ ≤ L, fixed at ρ = L; needs a = b)."""

    outer: str = validation.param(str, choices=_BALL, default="box", doc="shape of the matrix")

    @property
    def ball(self):
        return self.outer == "sphere"

    @property
    def boundaries(self):
        """The cell; the axis r = 0 and the plane z = 0, rollers; the outer
        boundary, rollers on r = L and z = L (a box) or fixed (a sphere)."""
        outer = (OUTER_SPHERE,) if self.ball else _rollers(("outer_r", "outer_z"), (4, 5))
        return (CELL, symmetry("axis", 2, 0), symmetry("sym_z", 3, 1), *outer)

    def build(self, gmsh):
        self._cut_cell(gmsh, self._quarter(gmsh))
        self._name_planes(gmsh, ("axis", "sym_z"), ("outer_r", "outer_z"))


@dataclass(frozen=True, kw_only=True)
class CellPairAxisymmetric(SpheroidalCell):
    """Two spheroidal cells on the axis r = 0 at centre distance ``d``
    (Fig. 6a–c), axisymmetric: the (r, z) quarter [0, L]² holds the cell
    centred at z = d/2, the plane z = 0 midway between the cells is a
    symmetry plane; rollers on r = L and z = L."""

    d: float = length(10.0, "centre distance of the two cells")

    LENGTHS = SpheroidalCell.LENGTHS + ("d",)
    boundaries = (CELL, symmetry("axis", 2, 0), symmetry("mid_plane", 3, 1), *_rollers(("outer_r", "outer_z"), (4, 5)))

    @property
    def cell_centre(self):
        return (0.0, self.d / 2)

    def check(self):
        validation.validate(self, GeometryError)  # the fields before comparing them
        if self.d <= 2 * self.b:
            raise GeometryError(f"{type(self).__name__}: cells overlap: centre distance d = {self.d:g} "
                                f"<= 2b = {2 * self.b:g}")
        super().check()

    def build(self, gmsh):
        self._cut_cell(gmsh, self._quarter(gmsh))
        self._name_planes(gmsh, ("axis", "mid_plane"), ("outer_r", "outer_z"))


@dataclass(frozen=True, kw_only=True)
class OctantCell(SpheroidalCell):
    """A spheroidal cell in the octant [0, L]³ (``outer = "box"``; rollers on
    x, y, z = L) or in the octant of the ball ρ ≤ L (``outer = "sphere"``;
    fixed; needs a = b); the planes x, y, z = 0 are symmetry planes."""

    outer: str = validation.param(str, choices=_BALL, default="box", doc="shape of the matrix")

    dim = 3
    axisymmetric = False

    @property
    def ball(self):
        return self.outer == "sphere"

    @property
    def boundaries(self):
        outer = (OUTER_SPHERE,) if self.ball else _rollers(("outer_x", "outer_y", "outer_z"), (4, 7, 5))
        return (CELL, symmetry("sym_x", 2, 0), symmetry("sym_y", 6, 1), symmetry("sym_z", 3, 2), *outer)

    def build(self, gmsh):
        self._cut_cell(gmsh, self._quarter(gmsh))
        self._name_planes(gmsh, ("sym_x", "sym_y", "sym_z"), ("outer_x", "outer_y", "outer_z"))


@dataclass(frozen=True, kw_only=True)
class FullBoxCell(SpheroidalCell):
    """The whole spheroidal cell in the box [−L, L]³, for cases without
    symmetry; rollers on the faces x = ±L (``outer_x``), y = ±L, z = ±L."""

    dim = 3
    axisymmetric = False
    whole = True
    boundaries = (CELL, *_rollers(("outer_x", "outer_y", "outer_z"), (4, 7, 5)))

    def build(self, gmsh):
        L = self.L
        self._cut_cell(gmsh, gmsh.model.occ.addBox(-L, -L, -L, 2 * L, 2 * L, 2 * L))
        eps = 1e-4 * L  # OCC bounding boxes are loose by ~1e-6 L
        groups = {b.name: [] for b in self.boundaries}
        for tag, box in self.bounding_boxes(gmsh):
            face = [n for k, n in enumerate(("outer_x", "outer_y", "outer_z"))
                    if box[k] > L - eps or box[3 + k] < -L + eps]
            groups[face[0] if face else "cell"].append(tag)
        self._finish(gmsh, groups)
