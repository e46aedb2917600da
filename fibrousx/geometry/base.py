"""What every geometry has: boundary records, the mesh-size field and the
element count estimated before gmsh runs (Sec. 3).

Each geometry is a frozen dataclass: its fields are the parameters (lengths
in the user's unit; gmsh builds :meth:`Geometry.nondimensional`, in units of
the cell size R), :meth:`check` rejects impossible geometry before gmsh runs,
and :meth:`build` adds the model to an initialised gmsh session.  Each
boundary is declared once, as a :class:`Boundary` record (name, physical tag,
plane normal or curved, default condition, imposed symmetry) in
:attr:`Geometry.boundaries`; the builder names the physical groups from these
records, and the mesh read back finds a boundary by the physical name stored
in its file (:mod:`fibrousx.meshing`).  Nothing here needs gmsh or DOLFINx
until :meth:`build`.

Axisymmetric models live in the (r, z) plane (x = r, y = z), with the
symmetry axis at r = 0.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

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


#: The cell interface of a cell in a matrix, moved by the contraction (Sec. 2.3); a
#: patch on a substrate is the plane part of its top surface.
CELL = Boundary("cell", 1, None, None)


def symmetry(name, tag, normal):
    """A symmetry axis or plane: a roller, imposed."""
    return Boundary(name, tag, normal, "roller", imposed=True)


def length(default, doc=""):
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

    h_cell: float = length(0.1, "element size at the cell")
    growth: float = length(0.2, "growth of the element size per unit distance from the cell")
    h_max: float = length(5.0, "largest element size")
    order: int = validation.param(int, choices=(1, 2), default=1, doc="geometric order of the mesh")

    #: the parameters that set the domain's size
    EXTENT: ClassVar[tuple[str, ...]] = ()
    dim: ClassVar[int] = 2
    axisymmetric: ClassVar[bool] = True
    #: displacement components prescribed on the cell interface (None: all)
    interface_components: ClassVar[tuple[int, ...] | None] = None
    #: the fields that are lengths (``growth`` is a length per length)
    LENGTHS: ClassVar[tuple[str, ...]] = ("h_cell", "h_max")

    def check(self):
        validation.validate(self, GeometryError)

    #: the boundaries of the model (:class:`Boundary` records)
    boundaries: ClassVar[tuple[Boundary, ...]] = ()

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
    def size_field(self, gmsh, entities, dim):
        f = gmsh.model.mesh.field
        dist = f.add("Distance")
        f.setNumbers(dist, "CurvesList" if dim == 1 else ("SurfacesList" if dim == 2 else "PointsList"), entities)
        f.setNumber(dist, "Sampling", 200)
        size = f.add("MathEval")
        f.setString(size, "F", f"Min({self.h_cell} + {self.growth}*F{dist}, {self.h_max})")
        f.setAsBackgroundMesh(size)
        for opt in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
            gmsh.option.setNumber(f"Mesh.{opt}", 0)

    def place_high_order_nodes(self, gmsh):
        """Called after gmsh's ``setOrder``: a geometry whose curved
        boundaries gmsh cannot place its edge nodes on moves them here."""

    def name_groups(self, gmsh, groups, volume):
        """One physical group per :class:`Boundary` record, named and tagged
        by it (``groups``: name → gmsh entities), and the matrix region."""
        for b in self.boundaries:
            if not groups.get(b.name):
                raise GeometryError(f"{type(self).__name__}: boundary '{b.name}' came out empty")
            gmsh.model.addPhysicalGroup(self.dim - 1, groups[b.name], b.tag, name=b.name)
        gmsh.model.addPhysicalGroup(self.dim, volume, MATRIX_TAG, name="matrix")

    def bounding_boxes(self, gmsh):
        """Boundary entities of the model by their bounding boxes."""
        out = []
        for d, tag in gmsh.model.getEntities(self.dim - 1):
            out.append((tag, gmsh.model.getBoundingBox(d, tag)))
        return out
