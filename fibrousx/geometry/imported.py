"""A cell of any shape, read from a closed triangulated surface, in a gel
(issue 11, §2): :class:`ImportedCell`.

The cell's surface (:class:`~fibrousx.geometry.surfaces.TriangulatedSurface`:
STL, PLY, OBJ, ``.msh``, ``.vtk``, ``.vtu``; or a segmented image, a binary or
label mask ``.tif``/``.tiff``/``.npy`` turned into a smooth closed surface in
micrometres by :mod:`fibrousx.geometry.segmentation`, with ``voxel_size``
(dz, dy, dx), ``label`` and ``smoothing``) is placed by x ↦ Q (scale·x) + t
and embedded in a gel centred on its centroid: the box [c − L, c + L]³ with a
condition per face (``outer_x_min`` is the face x = c_x − L, ``outer_x_max``
x = c_x + L, and so on; rollers by default, as :class:`FullBoxCell`'s
``outer_x``), optionally with the bottom of a dish (``bottom``, the plane at
``dish_distance`` below the cell's lowest point, fixed, in place of
``outer_z_min``), or the ball |x − c| ≤ L (``outer``, fixed).  L is
``gel_size`` times the cell's equivalent radius R = (3V/4π)^(1/3)
(``gel_size_unit = "R"``) or a length (``"length"``).

Lengths: with ``unit = "um"`` the file's coordinates times ``scale`` are
micrometres and so are h_cell, h_max, the translation and, with
``gel_size_unit = "length"``, gel_size and dish_distance; with ``unit = "R"``
the surface is scaled to R = 1 (``scale`` is not used) and every length is in
cell sizes.

The surface is the reference (relaxed) configuration of the gel: the cell's
contraction (:mod:`fibrousx.loading`) moves it, about its centroid, from
there.  A surface segmented while the cell contracts (``configuration =
"contracted"``) is not a reference configuration and is refused: mapping it
back needs the measured displacements of the cell surface.

The mesh (:meth:`ImportedCell.build`): the triangles become a discrete gmsh
surface, ``classifySurfaces`` splits it into patches that
``createGeometry`` reparametrises, and gmsh remeshes them at h_cell (not at the
file's triangle size); the gel is built with the built-in kernel (OCC
booleans refuse discrete surfaces) and the volume between the gel's surface
loop and the cell's is meshed with the size graded from the cell surface
(:meth:`~fibrousx.geometry.base.Geometry.size_field`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fibrousx import validation
from fibrousx.geometry.base import CELL, Boundary, Geometry, GeometryError, length
from fibrousx.geometry.cells import OUTER_SPHERE
from fibrousx.geometry.surfaces import MASK_FORMATS, TriangulatedSurface, rotation_matrix

#: The box faces: (name, physical tag, normal axis, side); rollers unless asked.
_BOX_FACES = tuple((f"outer_{'xyz'[k]}_{side}", 2 + 2 * k + s, k, s)
                   for k in range(3) for s, side in enumerate(("min", "max")))
#: The bottom of a dish, clamped (as a substrate's, NOTES 13), in place of outer_z_min.
DISH = Boundary("bottom", 6, 2, "fixed")


@functools.lru_cache(maxsize=8)
def _read(path: str, stamp, mask: tuple = ()) -> tuple[TriangulatedSurface, str]:
    """The surface of a file as it is (checked) and the sha256 of its bytes;
    ``stamp`` (modification time, size) renews the cache when the file
    changes; ``mask``: the segmentation's keywords for a mask file."""
    surface = TriangulatedSurface.read(path, mask=dict(mask))  # refuses a missing or unreadable file in one sentence
    return surface, hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _vector(owner, name, value):
    try:
        v = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v) or any(isinstance(x, bool) for x in value):
        raise GeometryError(f"{owner} {name} = {validation.show(value)}: must be three finite numbers [x, y, z]")
    return v


@dataclass(frozen=True, kw_only=True)
class ImportedCell(Geometry):
    """A cell from a closed triangulated surface file, in a box or ball of gel
    (see the module docstring for the keys, names and units)."""

    surface: str = validation.param(str, default=None, doc="file of the cell's closed triangulated surface")
    unit: str = validation.param(str, choices=("um", "R"), default="um", doc="length unit of the case")
    scale: float = length(1.0, "factor from the file's coordinates to micrometres (unit = 'um')")
    rotation: tuple | None = dataclasses.field(default=None, metadata={"doc": "3×3 rotation matrix (rows), or none"})
    translation: tuple = dataclasses.field(default=(0.0, 0.0, 0.0), metadata={"doc": "translation [x, y, z]"})
    gel: str = validation.param(str, choices=("box", "sphere"), default="box", doc="shape of the gel")
    gel_size: float = length(5.0, "half-width of the box or radius of the ball")
    gel_size_unit: str = validation.param(str, choices=("R", "length"), default="R",
                                          doc="gel_size and dish_distance in cell sizes R or in `unit`")
    dish_distance: float | None = validation.param(float, 0, lo_open=True, optional=True, default=None,
                                                   doc="distance of a clamped dish bottom below the cell")
    configuration: str = validation.param(str, choices=("relaxed", "contracted"), default="relaxed",
                                          doc="state of the cell when the surface was segmented")
    voxel_size: tuple | None = dataclasses.field(default=None, metadata={
        "doc": "a mask's voxel size (dz, dy, dx) in µm (default: the one its ImageJ TIFF records)"})
    label: int | None = validation.param(int, 0, lo_open=True, optional=True, default=None,
                                         doc="the cell's label in a label mask")
    smoothing: float | None = validation.param(float, 0, optional=True, default=None,
                                               doc="σ (µm) of the mask's Gaussian smoothing (default: a third of "
                                                   "the largest voxel edge)")

    dim = 3
    axisymmetric = False
    whole = True  # no symmetry plane
    EXTENT = ("gel_size",)
    #: dihedral angle above which classifySurfaces splits the surface into patches (a feature edge)
    FEATURE_ANGLE = math.radians(40)

    def check(self):
        name = type(self).__name__ + ":"
        if self.surface is None:
            raise GeometryError(f"{name} surface: give the file of the cell's closed triangulated surface "
                                "(STL, PLY, OBJ, .msh, .vtk or .vtu)")
        object.__setattr__(self, "translation", _vector(name, "translation", self.translation))
        if self.voxel_size is not None:
            object.__setattr__(self, "voxel_size", _vector(name, "voxel_size", self.voxel_size))
        mask_keys = [k for k in ("voxel_size", "label", "smoothing") if getattr(self, k) is not None]
        if mask_keys and Path(self.surface).suffix.lower() not in MASK_FORMATS:
            raise GeometryError(f"{name} {', '.join(mask_keys)}: only for a mask file ({', '.join(MASK_FORMATS)}), "
                                f"not {self.surface}")
        if self.rotation is not None:
            object.__setattr__(self, "rotation", tuple(map(tuple, rotation_matrix(self.rotation, f"{name} rotation"))))
        super().check()
        if self.configuration == "contracted":
            raise GeometryError(f"{name} configuration = 'contracted': the surface must be the cell's relaxed "
                                "(reference) state, since mapping a contracted surface back needs the measured "
                                "displacements of the cell surface (segment it after relaxing the cell, "
                                "e.g. with cytochalasin D)")
        if self.dish_distance is not None and self.gel != "box":
            raise GeometryError(f"{name} dish_distance needs gel = 'box' (the dish bottom replaces outer_z_min)")
        cell = self.cell_surface  # reads and checks the file
        semi = self.principal_axes[1]
        if self.h_cell > semi[-1] / 2:
            raise GeometryError(f"{name} h_cell = {self.h_cell:g} is too coarse for a cell whose shortest "
                                f"principal semi-axis is {semi[-1]:.3g}")
        lo, hi = self._gel_box
        clearance = min(np.min(cell.vertices - lo), np.min(hi - cell.vertices))
        if self.gel == "sphere":
            clearance = self.L - np.max(np.linalg.norm(cell.vertices - self.cell_centre, axis=1))
        if clearance <= self.h_cell:
            where = (f"reaches {-clearance:.3g} beyond the gel's boundary" if clearance <= 0 else
                     f"comes within {clearance:.3g} of the gel's boundary, less than h_cell = {self.h_cell:g}")
            raise GeometryError(f"{name} the cell {'leaves' if clearance <= 0 else 'touches'} the gel: its surface "
                                f"{where} (gel_size = {self.gel_size:g} {self.gel_size_unit}, L = {self.L:.3g})")

    # -- the cell -------------------------------------------------------------
    @property
    def _file(self) -> tuple[TriangulatedSurface, str]:
        path = Path(self.surface).expanduser()
        stat = path.stat() if path.is_file() else None
        mask = tuple((k, getattr(self, k)) for k in ("voxel_size", "label", "smoothing")
                     if getattr(self, k) is not None)
        return _read(str(path), stat and (stat.st_mtime_ns, stat.st_size), mask)

    @functools.cached_property
    def cell_surface(self) -> TriangulatedSurface:
        """The placed surface, in the case's length unit."""
        raw, _ = self._file
        scale = 1 / raw.equivalent_radius if self.unit == "R" else self.scale
        return raw.transformed(scale, self.rotation, self.translation)

    @property
    def R(self) -> float:
        return self.cell_surface.equivalent_radius

    @property
    def length_unit(self) -> str:
        """The name of the case's length unit (results.json's ``units``)."""
        return {"um": "µm", "R": "R"}[self.unit]

    @property
    def cell_centre(self) -> tuple:
        """The centroid of the enclosed volume (the contraction's centre)."""
        return tuple(float(c) for c in self.cell_surface.centroid)

    @property
    def principal_axes(self):
        """(axes, semi_axes): the unit principal axes of the cell's inertia
        tensor as rows, longest first, and the semi-axes of the ellipsoid of
        the same second moments."""
        return self.cell_surface.principal_axes

    def parameters(self) -> dict:
        """The parameters and the sha256 of the surface file's bytes (so an
        edited file is a new mesh in :mod:`fibrousx.meshing`'s cache)."""
        return {**super().parameters(), "surface_sha256": self._file[1]}

    def nondimensional(self):
        """The same geometry in units of R (``unit = "R"``)."""
        R = self.R
        gel = {} if self.gel_size_unit == "R" else {
            "gel_size": self.gel_size / R, "dish_distance": self.dish_distance and self.dish_distance / R}
        return dataclasses.replace(self, unit="R", h_cell=self.h_cell / R, h_max=self.h_max / R,
                                   translation=tuple(t / R for t in self.translation), **gel)

    # -- the gel --------------------------------------------------------------
    @property
    def L(self) -> float:
        """Half-width of the box, radius of the ball."""
        return self.gel_size * (self.R if self.gel_size_unit == "R" else 1.0)

    @property
    def _gel_box(self):
        """Lower and upper corners of the gel's bounding box."""
        c = np.asarray(self.cell_centre)
        lo, hi = c - self.L, c + self.L
        if self.dish_distance is not None:
            scale = self.R if self.gel_size_unit == "R" else 1.0
            lo[2] = self.cell_surface.vertices[:, 2].min() - self.dish_distance * scale
        return lo, hi

    gel_box = property(lambda self: self._gel_box, doc="Lower and upper corners of the gel's bounding box.")

    def in_gel(self, points):
        """Whether each point (n, 3) lies in the gel: outside the cell and, for a ball of gel, inside it."""
        return self._refinement()[2](points)

    @property
    def boundaries(self):
        """The cell; the six box faces (or the dish bottom for the lowest), or the ball's surface."""
        if self.gel == "sphere":
            return (CELL, OUTER_SPHERE)
        faces = tuple(Boundary(n, tag, k, "roller") for n, tag, k, _ in _BOX_FACES)
        if self.dish_distance is not None:
            faces = tuple(DISH if b.name == "outer_z_min" else b for b in faces)
        return (CELL, *faces)

    def _refinement(self):
        cell = self.cell_surface
        x, f = cell.vertices, cell.faces
        normals = np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]])  # twice the area, outward
        vertex_normal = np.zeros_like(x)
        for k in range(3):
            np.add.at(vertex_normal, f[:, k], normals)
        lo, hi = self._gel_box
        c, L = np.asarray(self.cell_centre), self.L
        from scipy.spatial import cKDTree

        tree = cKDTree(x)

        def inside(p):  # in the gel and outside the cell (the side of the nearest vertex's pseudo-normal)
            d, i = tree.query(p)
            far = ~np.isfinite(d)  # a domain beyond floats: outside the cell (and refused by the count)
            i = np.where(far, 0, i)
            outside = far | (np.einsum("ij,ij->i", p - x[i], vertex_normal[i]) > 0)
            return outside & (np.linalg.norm(p - c, axis=1) <= L if self.gel == "sphere" else True)

        area = 0.5 * float(np.linalg.norm(normals, axis=1).sum())
        return lo, hi, inside, np.vstack([x, x[f].mean(axis=1)]), area

    def profile_lines(self) -> dict:
        """From the cell surface outwards along each principal axis (longest
        first): name → (start on the cell, unit direction, length to the gel)."""
        c = np.asarray(self.cell_centre)
        lo, hi = self._gel_box
        lines = {}
        for k, e in enumerate(self.principal_axes[0]):
            s = _exit_distance(self.cell_surface, c, e)
            if self.gel == "sphere":
                far = self.L
            else:
                with np.errstate(divide="ignore"):
                    far = np.min(np.where(e > 0, (hi - c) / e, np.where(e < 0, (lo - c) / e, np.inf)))
            lines[f"axis_{k + 1}"] = (tuple(c + s * e), tuple(e), float(far - s))
        return lines

    # -- gmsh -----------------------------------------------------------------
    def build(self, gmsh):
        cell = self._cell_patches(gmsh)
        geo = gmsh.model.geo
        inner = geo.addSurfaceLoop(cell)
        faces = self._gel_faces(gmsh)
        volume = geo.addVolume([geo.addSurfaceLoop([t for tags in faces.values() for t in tags]), inner])
        geo.synchronize()
        self.size_field(gmsh, cell, 2)
        self.name_groups(gmsh, {"cell": cell, **faces}, [volume])
        gmsh.option.setNumber("Mesh.SecondOrderLinear", 1)  # edge nodes straight: place_high_order_nodes curves them

    def place_high_order_nodes(self, gmsh):
        """The edge nodes of the cell's quadratic triangles at the point of
        the file's surface nearest to the edge's midpoint (and the ball's on
        the sphere, radially).  gmsh's own placement, through the
        parametrisation ``createGeometry`` gives each patch of a discrete
        surface, puts some of them up to 1.2 edge lengths off their edge (a
        spheroid STL at h_cell 0.35R), so that the cells there fold and
        DOLFINx's pull-back of points near them does not converge."""
        tags, x, _ = gmsh.model.mesh.getNodes()
        where = np.zeros(int(tags.max()) + 1, dtype=np.int64)
        where[tags.astype(np.int64)] = np.arange(len(tags))
        x = x.reshape(-1, 3)

        def edge_nodes(tag):
            """(edge node tags, midpoints of their edges) of a group's 6-node triangles."""
            nodes = np.concatenate([gmsh.model.mesh.getElementsByType(9, e)[1]
                                    for e in gmsh.model.getEntitiesForPhysicalGroup(2, tag)]).astype(np.int64)
            nodes = nodes.reshape(-1, 6)  # gmsh's order: v0, v1, v2, m01, m12, m20
            mid = np.concatenate([nodes[:, 3 + k] for k in range(3)])
            ends = np.concatenate([nodes[:, [k, (k + 1) % 3]] for k in range(3)])
            mid, first = np.unique(mid, return_index=True)
            return mid, x[where[ends[first]]].mean(axis=1)

        moves = [(*edge_nodes(CELL.tag), self.cell_surface.closest_points)]
        if self.gel == "sphere":
            c = np.asarray(self.cell_centre)
            moves.append((*edge_nodes(OUTER_SPHERE.tag),
                          lambda m: c + self.L * (m - c) / np.linalg.norm(m - c, axis=1, keepdims=True)))
        for mid, midpoint, project in moves:
            for tag, point in zip(mid, project(midpoint)):
                gmsh.model.mesh.setNode(int(tag), point.tolist(), [])

    def _cell_patches(self, gmsh) -> list:
        """The cell's triangles as a discrete surface, classified into patches
        and reparametrised (remeshed later at the size field's h_cell)."""
        cell = self.cell_surface
        surface = gmsh.model.addDiscreteEntity(2)
        gmsh.model.mesh.addNodes(2, surface, np.arange(1, len(cell.vertices) + 1), cell.vertices.ravel())
        gmsh.model.mesh.addElementsByType(surface, 2, [], (cell.faces + 1).ravel())  # type 2: 3-node triangle
        gmsh.model.mesh.classifySurfaces(self.FEATURE_ANGLE, True, True, math.pi)
        gmsh.model.mesh.createGeometry()
        return [tag for _, tag in gmsh.model.getEntities(2)]

    def _gel_faces(self, gmsh) -> dict:
        """The gel's boundary surfaces with the built-in kernel: name → tags."""
        geo = gmsh.model.geo
        if self.gel == "sphere":
            return {OUTER_SPHERE.name: self._ball(geo, self.cell_centre, self.L)}
        lo, hi = self._gel_box
        corner = {key: geo.addPoint(*(hi[k] if key[k] else lo[k] for k in range(3))) for key in np.ndindex(2, 2, 2)}
        edge = self._oriented(lambda a, b: geo.addLine(corner[a], corner[b]))

        faces = {}
        for name, _, k, side in _BOX_FACES:
            u, w = [j for j in range(3) if j != k]
            keys = []
            for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1)):
                key = [0, 0, 0]
                key[k], key[u], key[w] = side, du, dw
                keys.append(tuple(key))
            loop = geo.addCurveLoop([edge(keys[n], keys[(n + 1) % 4]) for n in range(4)])
            if name == "outer_z_min" and self.dish_distance is not None:
                name = DISH.name
            faces[name] = [geo.addPlaneSurface([loop])]
        return faces

    @staticmethod
    def _oriented(create):
        """The curve from key a to key b, made once by ``create(a, b)``; from b
        to a, the same curve's tag negated (a reversed curve in a loop)."""
        made = {}

        def curve(a, b):
            if (b, a) in made:
                return -made[b, a]
            if (a, b) not in made:
                made[a, b] = create(a, b)
            return made[a, b]

        return curve

    @staticmethod
    def _ball(geo, centre, radius) -> list:
        """The sphere |x − centre| = radius as eight octant patches (built-in
        kernel): returns their tags."""
        c = geo.addPoint(*centre)
        pole = {}
        for k in range(3):
            for s in (1, -1):
                p = np.array(centre, dtype=float)
                p[k] += s * radius
                pole[k, s] = geo.addPoint(*p)
        arc = ImportedCell._oriented(lambda a, b: geo.addCircleArc(pole[a], c, pole[b]))

        patches = []
        for sx, sy, sz in np.ndindex(2, 2, 2):
            X, Y, Z = (0, 1 - 2 * sx), (1, 1 - 2 * sy), (2, 1 - 2 * sz)
            loop = geo.addCurveLoop([arc(X, Y), arc(Y, Z), arc(Z, X)])
            patches.append(geo.addSurfaceFilling([loop], sphereCenterTag=c))
        return patches


def _exit_distance(surface, origin, direction) -> float:
    """The largest s at which the ray origin + s·direction crosses the
    surface (Möller–Trumbore on every triangle): beyond it the ray is outside."""
    x = surface.vertices[surface.faces]
    e1, e2 = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-14 * surface.extent**2
    inv = np.where(ok, 1 / np.where(ok, det, 1), 0)
    t = origin - x[:, 0]
    u = np.einsum("ij,ij->i", t, p) * inv
    q = np.cross(t, e1)
    v = (q @ direction) * inv
    s = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (s > 0)
    return float(s[hit].max())
