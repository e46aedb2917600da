"""Parametrised gmsh geometries with named boundaries (Sec. 3, Figs. 2–6).

Each geometry is a frozen dataclass: its fields are the parameters (lengths
in the user's unit; gmsh builds :meth:`Geometry.nondimensional`, in units of
the cell size R), :meth:`check` rejects impossible
geometry before gmsh runs, and :meth:`build` adds the model to an initialised
gmsh session.  Each boundary is declared once, as a :class:`Boundary` record
(name, physical tag, plane normal or curved, default condition, imposed
symmetry) in :attr:`Geometry.boundaries`; the builder names the physical groups
from these records, and the mesh read back finds a boundary by the physical
name stored in its file (:mod:`fibrousx.meshing`), which also generates and
caches meshes.  Nothing here needs gmsh or DOLFINx until :meth:`build`.

Axisymmetric models live in the (r, z) plane (x = r, y = z), with the
symmetry axis at r = 0.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from fibrousx import validation
from fibrousx.errors import UserError


class GeometryError(UserError):
    """Impossible or inconsistent geometry parameters."""


#: Boundary kinds (NOTES 9): u = 0, zero normal displacement and tangential
#: traction, traction-free.
BOUNDARY_KINDS = ("fixed", "roller", "free")
#: The physical tag of the matrix region (the dimension tells it from the cell's boundary tag 1).
MATRIX_TAG = 1


@dataclass(frozen=True)
class Boundary:
    """One named boundary of a geometry: its gmsh physical ``tag``; the
    displacement component ``normal`` to it if it is a coordinate plane (None:
    curved); its ``default`` kind (None for the cell interface, which the
    contraction moves); ``imposed``: a symmetry axis or plane, a roller
    whatever the case asks."""

    name: str
    tag: int
    normal: int | None
    default: str | None
    imposed: bool = False


def _cell(tag=1):
    """The cell interface, moved by the contraction (Sec. 2.3)."""
    return Boundary("cell", tag, None, None)


def _symmetry(name, tag, normal):
    return Boundary(name, tag, normal, "roller", imposed=True)


def _length(default, doc=""):
    """A positive length (finite)."""
    return validation.param(float, 0, lo_open=True, default=default, doc=doc)


#: Area of the equilateral triangle and volume of the regular tetrahedron of
#: edge h, over h^dim: the element a size field h asks for.
_ELEMENT_MEASURE = {2: math.sqrt(3) / 4, 3: 1 / (6 * math.sqrt(2))}


@dataclass(frozen=True, kw_only=True)
class Geometry:
    """Common mesh-size parameters: size ``h_cell`` at the cell (default R/10),
    growing linearly by ``growth`` per unit distance up to ``h_max``; geometric
    ``order`` 1 or 2 (2 for P2 elements on curved boundaries)."""

    h_cell: float = _length(0.1, "element size at the cell")
    growth: float = _length(0.2, "growth of the element size per unit distance from the cell")
    h_max: float = _length(5.0, "largest element size")
    order: int = validation.param(int, choices=(1, 2), default=1, doc="geometric order of the mesh")

    #: the parameters that set the domain's size
    EXTENT = ()
    dim = 2
    axisymmetric = True
    #: displacement components prescribed on the cell interface (None: all)
    interface_components = None
    #: the fields that are lengths (``growth`` is a length per length)
    LENGTHS = ("h_cell", "h_max")

    def check(self):
        validation.validate(self, GeometryError)

    #: the boundaries of the model (:class:`Boundary` records)
    boundaries = ()

    def boundary(self, name) -> Boundary:
        """The record of the named boundary."""
        return next(b for b in self.boundaries if b.name == name)

    def __post_init__(self):
        self.check()

    # -- the element count before gmsh runs ---------------------------------
    def size(self, d):
        """The size field at distance d from the refined entity (the cell):
        h = min(h_cell + growth d, h_max), as :meth:`_size_field` gives gmsh."""
        return np.minimum(self.h_cell + self.growth * np.asarray(d, dtype=float), self.h_max)

    def estimated_elements(self, resolution=None) -> float:
        """The number of triangles (2D) or tetrahedra (3D) gmsh makes, from
        the size field: N = ∫ dΩ / (c h(d)^dim), with c h^dim the measure of
        the equilateral element of edge h.  Written N = ∫ S(d)/(c h(d)^dim) dd,
        S(d) the measure of the level set {dist = d} in the domain: away from
        the cell S comes from the distances of a regular grid of points
        (``resolution`` per axis), near it from the refined entity's measure
        S0 and the grid's volume within d0 = two grid spacings, so a size of
        1e-9 costs nothing to estimate.  Needs neither gmsh nor a mesh.
        Measured against gmsh 4.13 (Mesh.Algorithm 6) on eleven geometries
        (cells, spheroids, a pair and a shell in 2D, the 3D octant and full
        box, both substrates): estimate/gmsh from 0.80 to 1.36."""
        with np.errstate(over="ignore", invalid="ignore"):  # a domain of 1e300 gives inf, not a warning
            return self._estimated_elements(resolution)

    def _estimated_elements(self, resolution):
        from scipy.spatial import cKDTree

        lo, hi, inside, entity, S0 = self._refinement()
        n = resolution or (200 if self.dim == 2 else 30)
        axes = [np.linspace(a, b, n, endpoint=False) + (b - a) / (2 * n) for a, b in zip(lo, hi)]
        points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, self.dim)
        points = points[inside(points)]
        cell = float(np.prod((np.asarray(hi) - np.asarray(lo)) / n))
        d = cKDTree(entity).query(points)[0]
        d0 = np.float64(2 * max((b - a) / n for a, b in zip(lo, hi)))
        c = _ELEMENT_MEASURE[self.dim]
        far = float(np.sum(cell / (c * self.size(d[d > d0]) ** self.dim)))
        V0 = cell * np.count_nonzero(d <= d0)
        s = d0 * np.geomspace(1e-16, 1.0, 2000)
        S = np.maximum(S0 + 2 * (V0 - S0 * d0) * s / d0**2, 0.0)  # S(0) = S0, ∫_0^d0 S = V0
        near = float(np.trapezoid(S / (c * self.size(s) ** self.dim), s))
        return far + near

    def _refinement(self):
        """(box lower corner, upper corner, inside(points) → mask, points on
        the entity the size field refines towards, that entity's measure)."""
        raise NotImplementedError

    def parameters(self) -> dict:
        return {"type": type(self).__name__, **dataclasses.asdict(self)}

    def nondimensional(self):
        """The same geometry with every length in units of R: what gmsh builds
        and the problem solves, so that no absolute tolerance (OpenCASCADE's
        1e-7, by which its bounding boxes are loose; DOLFINx's point search)
        depends on the user's length unit."""
        R = self.R
        return dataclasses.replace(self, **{name: getattr(self, name) / R for name in self.LENGTHS})

    # -- gmsh helpers -------------------------------------------------------
    def _size_field(self, gmsh, entities, dim):
        f = gmsh.model.mesh.field
        dist = f.add("Distance")
        f.setNumbers(dist, "CurvesList" if dim == 1 else ("SurfacesList" if dim == 2 else "PointsList"), entities)
        f.setNumber(dist, "Sampling", 200)
        size = f.add("MathEval")
        f.setString(size, "F", f"Min({self.h_cell} + {self.growth}*F{dist}, {self.h_max})")
        f.setAsBackgroundMesh(size)
        for opt in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
            gmsh.option.setNumber(f"Mesh.{opt}", 0)

    def _name_groups(self, gmsh, groups, volume):
        """One physical group per :class:`Boundary` record, named and tagged
        by it (``groups``: name → gmsh entities), and the matrix region."""
        for b in self.boundaries:
            if not groups.get(b.name):
                raise GeometryError(f"{type(self).__name__}: boundary '{b.name}' came out empty")
            gmsh.model.addPhysicalGroup(self.dim - 1, groups[b.name], b.tag, name=b.name)
        gmsh.model.addPhysicalGroup(self.dim, volume, MATRIX_TAG, name="matrix")

    def _classify(self, gmsh):
        """Boundary entities of the model by their bounding boxes."""
        out = []
        for d, tag in gmsh.model.getEntities(self.dim - 1):
            out.append((tag, gmsh.model.getBoundingBox(d, tag)))
        return out


@dataclass(frozen=True, kw_only=True)
class CellInMatrix(Geometry):
    """A spheroidal cell cavity (x/a)² + (y/a)² + ((z − z0)/b)² = 1 in a matrix.

    ``dim = 2``: axisymmetric (r, z) quarter domain [0, L] × [0, L] (a
    cylinder when revolved), or with ``outer = "sphere"`` the quarter annulus
    R_cell ≤ ρ ≤ L (a spherical shell; needs a = b); z = 0 is a symmetry plane.
    ``dim = 3``: the octant [0, L]³ (or of the ball ρ ≤ L) with symmetry
    planes x, y, z = 0, or with ``symmetric = False`` the full box [−L, L]³
    around the whole cell, for cases without symmetry.
    ``z0 > 0`` (axisymmetric) puts the cell centre on the axis at z0, the plane
    z = 0 being the mid-plane to a mirror cell: a pair of cells at centre
    distance 2 z0 (Fig. 6a–c).
    """

    a: float = _length(1.0, "semi-axis of the cell across its long axis")
    b: float = _length(1.0, "semi-axis along the long axis z")
    L: float = _length(20.0, "size of the matrix")
    z0: float = validation.param(float, 0, default=0.0, doc="height of the cell centre (a pair of cells)")
    outer: str = validation.param(str, choices=("box", "sphere"), default="box", doc="shape of the matrix")
    dim: int = validation.param(int, choices=(2, 3), default=2, doc="2 (axisymmetric) or 3")
    symmetric: bool = validation.param(bool, default=True, doc="model a quarter/octant (False: the full 3D box)")

    EXTENT = ("L",)
    LENGTHS = Geometry.LENGTHS + ("a", "b", "L", "z0")

    @property
    def boundaries(self):
        """Cell; axis (the plane x = 0 in 3D) and symmetry planes, rollers;
        the outer boundary, rollers on a box (the paper's "symmetry"), fixed on
        a sphere (a roller there is a fixed radial displacement)."""
        d = self.dim - 1  # the z component
        box = (Boundary("outer_r", 4, 0, "roller"), *((Boundary("outer_y", 7, 1, "roller"),) if self.dim == 3 else ()),
               Boundary("outer_z", 5, d, "roller"))
        if not self.symmetric:
            return (_cell(), *box)
        outer = (Boundary("outer", 8, None, "fixed"),) if self.outer == "sphere" else box
        planes = ((_symmetry("sym_y", 6, 1),) if self.dim == 3 else ()) + (_symmetry("sym_z", 3, d),)
        return (_cell(), _symmetry("axis", 2, 0), *planes, *outer,
                *((_symmetry("axis_top", 9, 0),) if self.z0 else ()))

    @property
    def axisymmetric(self):
        return self.dim == 2

    @classmethod
    def spheroid(cls, *, R=1.0, alpha=0.0, **kw):
        """Prolate spheroid of size R = a^(2/3) b^(1/3) and shape α = 1 − a/b (NOTES 6)."""
        validation.check("CellInMatrix:", "R", R, lo=0, lo_open=True, error=GeometryError)
        validation.check("CellInMatrix:", "alpha", alpha, lo=0, hi=1, hi_open=True, error=GeometryError)
        return cls(a=R * (1 - alpha) ** (1 / 3), b=R * (1 - alpha) ** (-2 / 3), **kw)

    @property
    def R(self):
        return self.a ** (2 / 3) * self.b ** (1 / 3)

    @property
    def cell_centre(self):
        return (0.0, self.z0) if self.dim == 2 else (0.0, 0.0, 0.0)

    def check(self):
        super().check()
        name = type(self).__name__
        if self.outer == "sphere" and (self.a != self.b or self.z0):
            raise GeometryError(f"{name}: outer = 'sphere' needs a spherical cell (a = b) at the origin")
        if not self.symmetric and (self.dim != 3 or self.outer != "box"):
            raise GeometryError(f"{name}: symmetric = False is the full 3D box (dim = 3, outer = 'box')")
        if self.z0 and self.dim != 2:
            raise GeometryError(f"{name}: z0 = {self.z0!r} is for dim = 2 only")
        if self.z0 and self.z0 <= self.b:
            raise GeometryError(f"{name}: cells overlap: centre distance 2 z0 = {2 * self.z0:g} <= 2b = {2 * self.b:g}")
        extent = max(self.a, self.z0 + self.b)
        if extent >= self.L:
            raise GeometryError(f"{name}: the cell (extent {extent:g}) does not fit in the matrix L = {self.L:g}")
        if self.h_cell > min(self.a, self.b) / 2:
            raise GeometryError(f"{name}: h_cell = {self.h_cell:g} is too coarse for a cell of semi-axes {self.a:g}, {self.b:g}")

    def _refinement(self):
        a, b, z0, L = self.a, self.b, self.z0, self.L
        if self.dim == 2:  # the cell's arc x = a sin t, z = z0 + b cos t in the (r, z) quarter
            t = np.linspace(0, np.pi if z0 else np.pi / 2, 1001)
            entity = np.column_stack([a * np.sin(t), z0 + b * np.cos(t)])
            S0 = float(np.sum(np.linalg.norm(np.diff(entity, axis=0), axis=1)))
            lo, hi = (0.0, 0.0), (L, L)
        else:  # the spheroid's octant, or all of it
            theta = np.linspace(0, np.pi / 2 if self.symmetric else np.pi, 61)
            phi = np.linspace(0, np.pi / 2 if self.symmetric else 2 * np.pi, 61 if self.symmetric else 241)
            T, P = np.meshgrid(theta, phi, indexing="ij")
            entity = np.column_stack([(a * np.sin(T) * np.cos(P)).ravel(), (a * np.sin(T) * np.sin(P)).ravel(),
                                      (b * np.cos(T)).ravel()])
            dA = a * np.sin(theta) * np.sqrt((b * np.sin(theta)) ** 2 + (a * np.cos(theta)) ** 2)
            S0 = float(np.trapezoid(dA, theta) * (phi[-1] - phi[0]))
            lo, hi = ((0.0,) * 3, (L,) * 3) if self.symmetric else ((-L,) * 3, (L,) * 3)

        def inside(p):
            q = (p[:, :-1] ** 2).sum(axis=1) / a**2 + (p[:, -1] - z0) ** 2 / b**2
            return (q > 1) & ((p**2).sum(axis=1) <= L**2 if self.outer == "sphere" else True)

        return lo, hi, inside, entity, S0

    def build(self, gmsh):
        occ = gmsh.model.occ
        L = self.L
        if self.dim == 2:
            domain = occ.addDisk(0, 0, 0, L, L) if self.outer == "sphere" else occ.addRectangle(0, 0, 0, L, L)
            if self.outer == "sphere":
                quad = occ.addRectangle(0, 0, 0, L, L)
                domain = occ.intersect([(2, domain)], [(2, quad)])[0][0][1]
            cav = occ.addDisk(0, self.z0, 0, 1, 1)
            occ.dilate([(2, cav)], 0, self.z0, 0, self.a, self.b, 1)
            occ.cut([(2, domain)], [(2, cav)])
        elif not self.symmetric:
            domain = occ.addBox(-L, -L, -L, 2 * L, 2 * L, 2 * L)
            cav = occ.addSphere(0, 0, 0, 1)
            occ.dilate([(3, cav)], 0, 0, 0, self.a, self.a, self.b)
            occ.cut([(3, domain)], [(3, cav)])
        else:
            domain = occ.addBox(0, 0, 0, L, L, L)
            if self.outer == "sphere":
                ball = occ.addSphere(0, 0, 0, L)
                domain = occ.intersect([(3, ball)], [(3, domain)])[0][0][1]
            cav = occ.addSphere(0, 0, 0, 1)
            occ.dilate([(3, cav)], 0, 0, 0, self.a, self.a, self.b)
            occ.cut([(3, domain)], [(3, cav)])
        occ.synchronize()
        groups = {k: [] for k in ("cell", "axis", "sym_z", "outer_r", "outer_z", "sym_y", "outer_y", "outer", "axis_top")}
        eps = 1e-4 * L  # OCC bounding boxes are loose by ~1e-6 L
        for tag, (x0, y0, z0, x1, y1, z1) in self._classify(gmsh):
            if not self.symmetric:
                faces = {"outer_r": (x0, x1), "outer_y": (y0, y1), "outer_z": (z0, z1)}
                face = [n for n, (lo, hi) in faces.items() if lo > L - eps or hi < -L + eps]
                groups[face[0] if face else "cell"].append(tag)
                continue
            if self.dim == 2:
                if x1 < eps:
                    groups["axis_top" if self.z0 and y0 > self.z0 else "axis"].append(tag)
                elif y1 < eps:
                    groups["sym_z"].append(tag)
                elif x0 > L - eps:
                    groups["outer_r"].append(tag)
                elif y0 > L - eps:
                    groups["outer_z"].append(tag)
                elif max(x1, y1) > L - eps:
                    groups["outer"].append(tag)
                else:
                    groups["cell"].append(tag)
            else:
                if x1 < eps:
                    groups["axis"].append(tag)  # plane x = 0
                elif y1 < eps:
                    groups["sym_y"].append(tag)
                elif z1 < eps:
                    groups["sym_z"].append(tag)
                elif x0 > L - eps:
                    groups["outer_r"].append(tag)  # plane x = L
                elif y0 > L - eps:
                    groups["outer_y"].append(tag)
                elif z0 > L - eps:
                    groups["outer_z"].append(tag)
                elif max(x1, y1, z1) > L - eps:
                    groups["outer"].append(tag)
                else:
                    groups["cell"].append(tag)
        self._size_field(gmsh, groups["cell"], self.dim - 1)
        volume = [t for _, t in gmsh.model.getEntities(self.dim)]
        self._name_groups(gmsh, groups, volume)

    def profile_lines(self) -> dict:
        """Lines for displacement profiles: name → (start on the cell, unit
        direction, length); the first is the main one."""
        c = self.cell_centre
        if self.dim == 2:
            return {"z": ((0.0, c[1] + self.b), (0.0, 1.0), self.L - c[1] - self.b),
                    "r": ((self.a, c[1]), (1.0, 0.0), self.L - self.a)}
        return {"z": ((0.0, 0.0, self.b), (0.0, 0.0, 1.0), self.L - self.b),
                "r": ((self.a, 0.0, 0.0), (1.0, 0.0, 0.0), self.L - self.a)}


@dataclass(frozen=True, kw_only=True)
class Substrate(Geometry):
    """A gel disc of radius L and thickness H with a circular cell patch of
    radius R on its top surface (axisymmetric, (r, z) ∈ [0, L] × [−H, 0];
    Sec. 3.4, NOTES 13)."""

    R: float = _length(1.0, "radius of the cell patch")
    H: float = _length(2.0, "thickness of the gel")
    L: float = _length(10.0, "radius of the gel disc")

    EXTENT = ("L", "H")
    #: the bottom clamped to the glass, all other surfaces traction-free
    boundaries = (_cell(), _symmetry("axis", 2, 0), Boundary("bottom", 3, 1, "fixed"), Boundary("side", 4, 0, "free"),
                  Boundary("free_top", 5, 1, "free"))
    LENGTHS = Geometry.LENGTHS + ("R", "H", "L")
    interface_components = (0,)  # the patch's radial displacement only
    cell_centre = (0.0, 0.0)

    def check(self):
        super().check()
        if self.R >= self.L:
            raise GeometryError(f"Substrate: the cell patch R = {self.R:g} does not fit on the disc L = {self.L:g}")
        if self.h_cell > min(self.R, self.H) / 2:
            raise GeometryError(f"Substrate: h_cell = {self.h_cell:g} is too coarse for R = {self.R:g}, H = {self.H:g}")

    def _refinement(self):  # the patch's edge point (R, 0) of the (r, z) section
        return (0.0, -self.H), (self.L, 0.0), lambda p: np.ones(len(p), dtype=bool), np.array([[self.R, 0.0]]), 0.0

    def build(self, gmsh):
        geo = gmsh.model.geo
        p = [geo.addPoint(*xy, 0) for xy in ((0, -self.H), (self.L, -self.H), (self.L, 0), (self.R, 0), (0, 0))]
        lines = [geo.addLine(p[i], p[(i + 1) % 5]) for i in range(5)]
        loop = geo.addCurveLoop(lines)
        surf = geo.addPlaneSurface([loop])
        geo.synchronize()
        bottom, side, free_top, cell, axis = lines
        self._size_field(gmsh, [p[3]], 0)
        self._name_groups(gmsh, {"bottom": [bottom], "side": [side], "free_top": [free_top], "cell": [cell],
                                 "axis": [axis]}, [surf])

    def profile_lines(self) -> dict:
        return {"surface": ((self.R, 0.0), (1.0, 0.0), self.L - self.R)}


@dataclass(frozen=True, kw_only=True)
class SubstratePair(Geometry):
    """Two circular cell patches of radius R, centre distance d, on the top
    surface z = 0 of a gel slab of thickness H (3D; Fig. 6d–e).  A quarter
    model: x = 0 is the mid-plane between the cells and y = 0 the plane
    through both centres (both symmetry planes); the slab extends to x = Lx,
    y = Ly.  The patch at (d/2, 0, 0) pulls in-plane towards its centre."""

    R: float = _length(1.0, "radius of each cell patch")
    d: float = _length(10.0, "centre distance of the patches")
    H: float = _length(2.0, "thickness of the gel")
    Lx: float = _length(15.0, "extent of the quarter slab along the line of the cells")
    Ly: float = _length(10.0, "extent of the quarter slab across it")

    dim = 3
    axisymmetric = False
    EXTENT = ("Lx", "Ly", "H")
    #: the bottom clamped, the outer sides and the rest of the top free
    boundaries = (_cell(), _symmetry("sym_x", 2, 0), _symmetry("sym_y", 3, 1), Boundary("side_x", 4, 0, "free"),
                  Boundary("side_y", 5, 1, "free"), Boundary("bottom", 6, 2, "fixed"),
                  Boundary("free_top", 7, 2, "free"))
    LENGTHS = Geometry.LENGTHS + ("R", "d", "H", "Lx", "Ly")
    interface_components = (0, 1)

    @property
    def cell_centre(self):
        return (self.d / 2, 0.0, 0.0)

    def check(self):
        super().check()
        if self.d <= 2 * self.R:
            raise GeometryError(f"SubstratePair: cells overlap: d = {self.d:g} <= 2R = {2 * self.R:g}")
        if self.d / 2 + self.R >= self.Lx or self.R >= self.Ly:
            raise GeometryError(f"SubstratePair: the patches do not fit on the slab (Lx = {self.Lx:g}, Ly = {self.Ly:g})")
        if self.h_cell > min(self.R, self.H) / 2:
            raise GeometryError(f"SubstratePair: h_cell = {self.h_cell:g} is too coarse for R = {self.R:g}, H = {self.H:g}")

    def _refinement(self):  # the half patch on the top surface z = 0, y >= 0
        r, psi = np.meshgrid(np.linspace(0, self.R, 101), np.linspace(0, np.pi, 201), indexing="ij")
        entity = np.column_stack([(self.d / 2 + r * np.cos(psi)).ravel(), (r * np.sin(psi)).ravel(),
                                  np.zeros(r.size)])
        return ((0.0, 0.0, -self.H), (self.Lx, self.Ly, 0.0), lambda p: np.ones(len(p), dtype=bool), entity,
                math.pi * self.R**2 / 2)

    def build(self, gmsh):
        occ = gmsh.model.occ
        box = occ.addBox(0, 0, -self.H, self.Lx, self.Ly, self.H)
        disk = occ.addDisk(self.d / 2, 0, 0, self.R, self.R)
        top = occ.addRectangle(0, 0, 0, self.Lx, self.Ly)
        half = occ.intersect([(2, disk)], [(2, top)])[0]
        occ.fragment([(3, box)], half)
        occ.synchronize()
        eps = 1e-4 * self.Lx  # OCC bounding boxes are loose by ~1e-6 L
        groups = {k: [] for k in ("cell", "sym_x", "sym_y", "side_x", "side_y", "bottom", "free_top")}
        for tag, (x0, y0, z0, x1, y1, z1) in self._classify(gmsh):
            if x1 < eps:
                groups["sym_x"].append(tag)
            elif y1 < eps:
                groups["sym_y"].append(tag)
            elif x0 > self.Lx - eps:
                groups["side_x"].append(tag)
            elif y0 > self.Ly - eps:
                groups["side_y"].append(tag)
            elif z1 < -self.H + eps:
                groups["bottom"].append(tag)
            elif x1 - x0 < 2 * self.R + eps and y1 < self.R + eps:
                groups["cell"].append(tag)
            else:
                groups["free_top"].append(tag)
        self._size_field(gmsh, groups["cell"], 2)
        self._name_groups(gmsh, groups, [t for _, t in gmsh.model.getEntities(3)])

    def profile_lines(self) -> dict:
        """On the surface through both centres: towards the other cell (to
        the mid-plane) and away from it."""
        xc = self.d / 2
        return {"between": ((xc - self.R, 0.0, 0.0), (-1.0, 0.0, 0.0), xc - self.R),
                "outside": ((xc + self.R, 0.0, 0.0), (1.0, 0.0, 0.0), self.Lx - xc - self.R)}


GEOMETRIES = {cls.__name__: cls for cls in (CellInMatrix, Substrate, SubstratePair)}


class BoundaryError(UserError):
    """A boundary condition that does not apply to the geometry."""


def boundary_conditions(geometry, boundaries: dict) -> dict:
    """All boundary kinds of a model (NOTES 9): the geometry's defaults, then
    ``boundaries`` (name → "fixed" | "roller" | "free"), checked; the axis and
    symmetry planes are rollers whatever is asked."""
    records = {b.name: b for b in geometry.boundaries if b.default is not None}
    for name, kind in (boundaries or {}).items():
        if name not in records:
            raise BoundaryError(f"unknown boundary {name!r} for {type(geometry).__name__}; "
                                f"its boundaries are {', '.join(sorted(records))}")
        if records[name].imposed:
            raise BoundaryError(f"boundary {name!r} is a symmetry axis/plane; its condition is fixed")
        validation.check("boundary", name, kind, str, choices=BOUNDARY_KINDS, error=BoundaryError)
        if kind == "roller" and records[name].normal is None:
            raise BoundaryError(f"boundary {name!r} is curved: a roller is supported on plane boundaries only")
    return {name: b.default for name, b in records.items()} | (boundaries or {})
