"""Parametrised gmsh geometries with named boundaries (Sec. 3, Figs. 2–6).

Each geometry is a frozen dataclass: its fields are the parameters (lengths
in the user's unit; gmsh builds :meth:`Geometry.nondimensional`, in units of
the cell size R), :meth:`check` rejects impossible
geometry before gmsh runs, and :meth:`build` adds the model to an initialised
gmsh session.  Region and boundary tags are fixed per class (``TAGS``) so the
meshes read back carry them by name.  Meshes are generated and cached by
:mod:`fibrousx.meshing`.

Axisymmetric models live in the (r, z) plane (x = r, y = z), with the
symmetry axis at r = 0.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fibrousx.errors import UserError


class GeometryError(UserError):
    """Impossible or inconsistent geometry parameters."""


def _positive(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0 or not math.isfinite(value):
            raise GeometryError(f"{type(obj).__name__}: {name} = {value!r} must be a positive number")


@dataclass(frozen=True, kw_only=True)
class Geometry:
    """Common mesh-size parameters: size ``h_cell`` at the cell (default R/10),
    growing linearly by ``growth`` per unit distance up to ``h_max``; geometric
    ``order`` 1 or 2 (2 for P2 elements on curved boundaries)."""

    h_cell: float = 0.1
    growth: float = 0.2
    h_max: float = 5.0
    order: int = 1

    TAGS = {}
    dim = 2
    axisymmetric = True
    #: displacement components prescribed on the cell interface (None: all)
    interface_components = None
    #: the fields that are lengths (``growth`` is a length per length)
    LENGTHS = ("h_cell", "h_max")

    def check(self):
        _positive(self, "h_cell", "growth", "h_max")
        if self.order not in (1, 2):
            raise GeometryError(f"{type(self).__name__}: order = {self.order!r} must be 1 or 2")

    def __post_init__(self):
        self.check()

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
        for name, ents in groups.items():
            if not ents:
                raise GeometryError(f"{type(self).__name__}: boundary '{name}' came out empty")
            gmsh.model.addPhysicalGroup(self.dim - 1, ents, self.TAGS[name], name=name)
        gmsh.model.addPhysicalGroup(self.dim, volume, self.TAGS["matrix"], name="matrix")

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

    a: float = 1.0
    b: float = 1.0
    L: float = 20.0
    z0: float = 0.0
    outer: str = "box"
    dim: int = 2
    symmetric: bool = True

    TAGS = {"matrix": 1, "cell": 1, "axis": 2, "sym_z": 3, "outer_r": 4, "outer_z": 5,
            "sym_y": 6, "outer_y": 7, "outer": 8, "axis_top": 9}
    LENGTHS = Geometry.LENGTHS + ("a", "b", "L", "z0")

    @property
    def axisymmetric(self):
        return self.dim == 2

    @classmethod
    def spheroid(cls, *, R=1.0, alpha=0.0, **kw):
        """Prolate spheroid of size R = a^(2/3) b^(1/3) and shape α = 1 − a/b (NOTES 6)."""
        if not 0 <= alpha < 1:
            raise GeometryError(f"CellInMatrix: alpha = {alpha!r} must be in [0, 1)")
        return cls(a=R * (1 - alpha) ** (1 / 3), b=R * (1 - alpha) ** (-2 / 3), **kw)

    @property
    def R(self):
        return self.a ** (2 / 3) * self.b ** (1 / 3)

    @property
    def cell_centre(self):
        return (0.0, self.z0) if self.dim == 2 else (0.0, 0.0, 0.0)

    def check(self):
        super().check()
        _positive(self, "a", "b", "L")
        name = type(self).__name__
        if self.dim not in (2, 3):
            raise GeometryError(f"{name}: dim = {self.dim!r} must be 2 (axisymmetric) or 3")
        if self.outer not in ("box", "sphere"):
            raise GeometryError(f"{name}: outer = {self.outer!r} must be 'box' or 'sphere'")
        if self.outer == "sphere" and (self.a != self.b or self.z0):
            raise GeometryError(f"{name}: outer = 'sphere' needs a spherical cell (a = b) at the origin")
        if not self.symmetric and (self.dim != 3 or self.outer != "box"):
            raise GeometryError(f"{name}: symmetric = False is the full 3D box (dim = 3, outer = 'box')")
        if self.z0 < 0 or (self.z0 and self.dim != 2):
            raise GeometryError(f"{name}: z0 = {self.z0!r} must be >= 0 (and only for dim = 2)")
        if self.z0 and self.z0 <= self.b:
            raise GeometryError(f"{name}: cells overlap: centre distance 2 z0 = {2 * self.z0:g} <= 2b = {2 * self.b:g}")
        extent = max(self.a, self.z0 + self.b)
        if extent >= self.L:
            raise GeometryError(f"{name}: the cell (extent {extent:g}) does not fit in the matrix L = {self.L:g}")
        if self.h_cell > min(self.a, self.b) / 2:
            raise GeometryError(f"{name}: h_cell = {self.h_cell:g} is too coarse for a cell of semi-axes {self.a:g}, {self.b:g}")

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
        groups = {k: v for k, v in groups.items() if v or k in (("cell",) if not self.symmetric else ("cell", "axis", "sym_z"))}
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

    def default_boundaries(self) -> dict:
        """Outer boundaries: rollers (the paper's "symmetry"); a spherical
        outer boundary is fixed (a roller there is a fixed radial
        displacement)."""
        if self.outer == "sphere":
            return {"outer": "fixed"}
        return {n: "roller" for n in (("outer_r", "outer_y", "outer_z") if self.dim == 3 else ("outer_r", "outer_z"))}

    def boundary_names(self):
        if not self.symmetric:
            return ("cell", "outer_r", "outer_y", "outer_z")
        if self.dim == 3:
            outer = ("outer",) if self.outer == "sphere" else ("outer_r", "outer_y", "outer_z")
            return ("cell", "axis", "sym_y", "sym_z", *outer)
        names = ["cell", "axis", "sym_z"] + (["outer"] if self.outer == "sphere" else ["outer_r", "outer_z"])
        return tuple(names + (["axis_top"] if self.z0 else []))


@dataclass(frozen=True, kw_only=True)
class Substrate(Geometry):
    """A gel disc of radius L and thickness H with a circular cell patch of
    radius R on its top surface (axisymmetric, (r, z) ∈ [0, L] × [−H, 0];
    Sec. 3.4, NOTES 13)."""

    R: float = 1.0
    H: float = 2.0
    L: float = 10.0

    TAGS = {"matrix": 1, "cell": 1, "axis": 2, "bottom": 3, "side": 4, "free_top": 5}
    LENGTHS = Geometry.LENGTHS + ("R", "H", "L")
    interface_components = (0,)  # the patch's radial displacement only
    cell_centre = (0.0, 0.0)

    def check(self):
        super().check()
        _positive(self, "R", "H", "L")
        if self.R >= self.L:
            raise GeometryError(f"Substrate: the cell patch R = {self.R:g} does not fit on the disc L = {self.L:g}")
        if self.h_cell > min(self.R, self.H) / 2:
            raise GeometryError(f"Substrate: h_cell = {self.h_cell:g} is too coarse for R = {self.R:g}, H = {self.H:g}")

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

    def default_boundaries(self) -> dict:
        """Bottom clamped to the glass, all other surfaces traction-free."""
        return {"bottom": "fixed", "side": "free", "free_top": "free"}

    def boundary_names(self):
        return ("cell", "axis", "bottom", "side", "free_top")


@dataclass(frozen=True, kw_only=True)
class SubstratePair(Geometry):
    """Two circular cell patches of radius R, centre distance d, on the top
    surface z = 0 of a gel slab of thickness H (3D; Fig. 6d–e).  A quarter
    model: x = 0 is the mid-plane between the cells and y = 0 the plane
    through both centres (both symmetry planes); the slab extends to x = Lx,
    y = Ly.  The patch at (d/2, 0, 0) pulls in-plane towards its centre."""

    R: float = 1.0
    d: float = 10.0
    H: float = 2.0
    Lx: float = 15.0
    Ly: float = 10.0

    dim = 3
    axisymmetric = False
    TAGS = {"matrix": 1, "cell": 1, "sym_x": 2, "sym_y": 3, "side_x": 4, "side_y": 5, "bottom": 6, "free_top": 7}
    LENGTHS = Geometry.LENGTHS + ("R", "d", "H", "Lx", "Ly")
    interface_components = (0, 1)

    @property
    def cell_centre(self):
        return (self.d / 2, 0.0, 0.0)

    def check(self):
        super().check()
        _positive(self, "R", "d", "H", "Lx", "Ly")
        if self.d <= 2 * self.R:
            raise GeometryError(f"SubstratePair: cells overlap: d = {self.d:g} <= 2R = {2 * self.R:g}")
        if self.d / 2 + self.R >= self.Lx or self.R >= self.Ly:
            raise GeometryError(f"SubstratePair: the patches do not fit on the slab (Lx = {self.Lx:g}, Ly = {self.Ly:g})")
        if self.h_cell > min(self.R, self.H) / 2:
            raise GeometryError(f"SubstratePair: h_cell = {self.h_cell:g} is too coarse for R = {self.R:g}, H = {self.H:g}")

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

    def default_boundaries(self) -> dict:
        """Bottom clamped, the outer sides and the rest of the top free."""
        return {"bottom": "fixed", "side_x": "free", "side_y": "free", "free_top": "free"}

    def boundary_names(self):
        return ("cell", "sym_x", "sym_y", "side_x", "side_y", "bottom", "free_top")


GEOMETRIES = {cls.__name__: cls for cls in (CellInMatrix, Substrate, SubstratePair)}
