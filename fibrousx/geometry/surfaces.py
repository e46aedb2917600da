"""A closed triangulated surface: the boundary of a cell read from a file
(issue 11, §2), checked and measured before any meshing.

:meth:`TriangulatedSurface.read` takes STL, PLY, OBJ or a gmsh/meshio mesh
(``.msh``, ``.vtk``, ``.vtu``) with triangles, through meshio, and places it:
x ↦ Q (scale·x) + t, with Q a proper rotation matrix (3×3, rows the images'
components; about the file's origin) and t a translation.  The constructor
refuses, each in one sentence (:class:`~fibrousx.geometry.base.GeometryError`),
a surface that cannot bound a cell: no triangles, degenerate triangles, an
open or non-manifold surface, several separate pieces, an inconsistently
oriented one, a self-intersecting one.  A consistently inverted surface
(normals pointing in) is flipped, with a warning.

The enclosed region's volume V, centroid and second moments are integrals of
polynomials over a polyhedron, exact by the divergence theorem: each face
(a, b, c) spans the tetrahedron (o, a, b, c) with a reference point o, of
signed volume (a−o)·((b−o)×(c−o))/6, whose moments are closed forms
(∫ x x^T dV = V/20 (Σ p_k p_k^T + (Σ p_k)(Σ p_k)^T) over its four vertices).
The equivalent radius is R = (3V/4π)^(1/3); the principal axes are the
eigenvectors of the second-moment tensor about the centroid, longest first,
with the semi-axes √(5 λ_k/V) (the semi-axes of an ellipsoid, exactly).
Needs numpy, scipy and meshio; neither gmsh nor DOLFINx.

Example inputs are made by code, not downloaded: :func:`icosphere` (a
sphere independent of gmsh's analytic meshes) and :func:`protrusion_cell`
(a cell body with protrusions), written to any format by
:meth:`TriangulatedSurface.write`.
"""

from __future__ import annotations

import functools
import logging
import math
from pathlib import Path
from typing import cast

import numpy as np

from fibrousx.geometry.base import GeometryError

log = logging.getLogger(__name__)

#: File suffixes read through meshio.
FORMATS = (".stl", ".ply", ".obj", ".msh", ".vtk", ".vtu")
#: Segmented images (:mod:`fibrousx.geometry.segmentation`): a binary or label mask.
MASK_FORMATS = (".tif", ".tiff", ".npy")


def rotation_matrix(rotation, owner="rotation") -> np.ndarray:
    """``rotation`` as a proper rotation matrix (3×3, orthonormal to 1e-6, det +1)."""
    try:
        Q = np.asarray(rotation, dtype=float)
    except (TypeError, ValueError):
        Q = None
    if Q is None or Q.shape != (3, 3) or not np.all(np.isfinite(Q)):
        raise GeometryError(f"{owner} = {rotation!r}: must be a 3×3 matrix of finite numbers (a list of three rows)")
    if not np.allclose(Q @ Q.T, np.eye(3), atol=1e-6) or np.linalg.det(Q) < 0:
        raise GeometryError(f"{owner} = {rotation!r}: must be a rotation (orthonormal rows, determinant +1)")
    return Q


class TriangulatedSurface:
    """A closed, oriented (outward normals), embedded triangulated surface:
    ``vertices`` (n, 3) and ``faces`` (m, 3) indices, checked on construction."""

    def __init__(self, vertices, faces, name="surface", check=True):
        self.name = name
        vertices = np.asarray(vertices, dtype=float)
        faces = np.asarray(faces)
        if faces.size == 0:
            raise GeometryError(f"{name}: has no triangles")
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
            raise GeometryError(f"{name}: needs vertices (n, 3) and triangles (m, 3)")
        if not np.all(np.isfinite(vertices)):
            raise GeometryError(f"{name}: has vertices with non-finite coordinates")
        # merge coincident vertices (STL stores each triangle's corners apart)
        vertices, inverse = np.unique(vertices, axis=0, return_inverse=True)
        self.vertices, self.faces = vertices, inverse.reshape(-1)[faces].astype(np.int64)
        if not check:  # a placed copy of a checked surface
            return
        self._check_triangles()
        self._check_closed()
        self._check_orientation()
        self._check_intersections()

    # -- reading --------------------------------------------------------------
    @classmethod
    def read(cls, path, *, scale=1.0, rotation=None, translation=(0.0, 0.0, 0.0), mask=None):
        """The triangles of a mesh file, placed by x ↦ Q (scale·x) + t; a mask
        file (:data:`MASK_FORMATS`) is segmented first, with the keywords of
        :func:`fibrousx.geometry.segmentation.surface_from_image` in ``mask``
        (its coordinates are micrometres)."""
        path = Path(path)
        if path.suffix.lower() not in FORMATS + MASK_FORMATS:
            raise GeometryError(f"surface file {path}: unknown format {path.suffix or '(no suffix)'!r}; "
                                f"give one of {', '.join(FORMATS + MASK_FORMATS)}")
        if not path.is_file():
            raise GeometryError(f"surface file {path}: no such file")
        Q = np.eye(3) if rotation is None else rotation_matrix(rotation)
        if path.suffix.lower() in MASK_FORMATS:
            from fibrousx.geometry.segmentation import surface_from_image

            x, faces = surface_from_image(path, **(mask or {}))
            return cls(scale * x @ Q.T + np.asarray(translation, dtype=float), faces, name=f"mask file {path}")
        import meshio

        try:
            with np.errstate(over="ignore"):  # meshio's binary-STL size test overflows on ASCII files
                data = meshio.read(path)
        except Exception as exc:  # meshio raises anything from ReadError to struct.error on bad bytes
            detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise GeometryError(f"surface file {path}: cannot be read as {path.suffix} ({detail})") from None
        faces = [block.data for block in data.cells if block.type == "triangle"]
        if not faces:
            kinds = ", ".join(sorted({block.type for block in data.cells})) or "none"
            raise GeometryError(f"surface file {path}: has no triangles (cell types: {kinds})")
        x = scale * np.asarray(data.points, dtype=float)[:, :3] @ Q.T + np.asarray(translation, dtype=float)
        faces = np.concatenate(faces)
        used = np.unique(faces)  # a volume mesh's interior nodes are not the surface's
        renumber = np.zeros(len(x), dtype=np.int64)
        renumber[used] = np.arange(len(used))
        return cls(x[used], renumber[faces], name=f"surface file {path}")

    # -- checks ---------------------------------------------------------------
    @functools.cached_property
    def _edges(self):
        """Directed edges (3m, 2) of the faces, and the undirected edges' unique rows and counts."""
        f = self.faces
        directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        undirected, inverse, counts = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True,
                                                return_counts=True)
        return directed, undirected, inverse.reshape(-1), counts

    @property
    def extent(self) -> float:
        """The diagonal of the bounding box."""
        return float(np.linalg.norm(self.vertices.max(axis=0) - self.vertices.min(axis=0)))

    def _check_triangles(self):
        f = self.faces
        repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
        a, b, c = (self.vertices[f[:, k]] for k in range(3))
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        small = area <= 1e-12 * self.extent**2
        if np.any(repeated | small):
            raise GeometryError(f"{self.name}: {np.count_nonzero(repeated | small)} of {len(f)} triangles are "
                                "degenerate (zero area); repair the surface (e.g. merge its duplicate points)")

    def _check_closed(self):
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        _, _, inverse, counts = self._edges
        if np.any(counts == 1):
            raise GeometryError(f"{self.name}: is open: {np.count_nonzero(counts == 1)} edges belong to one "
                                "triangle only (a cell surface must be closed, each edge shared by two triangles)")
        if np.any(counts > 2):
            raise GeometryError(f"{self.name}: is non-manifold: {np.count_nonzero(counts > 2)} edges are shared "
                                "by more than two triangles")
        m = len(self.faces)
        face = np.tile(np.arange(m), 3)
        order = np.argsort(inverse, kind="stable")  # each edge's two faces side by side
        pairs = face[order].reshape(-1, 2)
        adjacency = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
        n, _ = connected_components(adjacency, directed=False)
        if n > 1:
            raise GeometryError(f"{self.name}: has {n} separate closed pieces; give one closed cell surface")

    def _check_orientation(self):
        directed, undirected, inverse, _ = self._edges
        forward = directed[:, 0] < directed[:, 1]  # each edge once forward and once backward if consistent
        inconsistent = np.count_nonzero(np.bincount(inverse, weights=forward, minlength=len(undirected)) != 1)
        if inconsistent:
            raise GeometryError(f"{self.name}: is inconsistently oriented: across {inconsistent} edges the "
                                "neighbouring triangles' normals disagree")
        if self._moments()[0] < 0:
            log.warning("%s: its normals point inwards (enclosed volume < 0); flipped to point outwards", self.name)
            self.faces = self.faces[:, ::-1].copy()
            self.__dict__.pop("_edges", None)

    def _check_intersections(self):
        """Refuse triangles that cross each other (pairs sharing no vertex
        whose bounding boxes overlap, found with a k-d tree of centroids;
        two triangles intersect iff an edge of one crosses the other)."""
        from scipy.spatial import cKDTree

        f, x = self.faces, self.vertices
        corners = x[f]  # (m, 3, 3)
        centroid = corners.mean(axis=1)
        reach = np.linalg.norm(corners - centroid[:, None], axis=2).max(axis=1)
        pairs = cKDTree(centroid).query_pairs(2 * reach.max(), output_type="ndarray")
        if len(pairs) == 0:
            return
        i, j = pairs.T
        lo, hi = corners.min(axis=1), corners.max(axis=1)
        overlap = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
        shared = (f[i][:, :, None] == f[j][:, None, :]).any(axis=(1, 2))
        i, j = i[overlap & ~shared], j[overlap & ~shared]
        crossing = np.zeros(len(i), dtype=bool)
        for s, t in ((i, j), (j, i)):
            for k in range(3):
                crossing |= _segment_crosses(corners[s, k], corners[s, (k + 1) % 3], corners[t], self.extent)
        if np.any(crossing):
            raise GeometryError(f"{self.name}: intersects itself: {np.count_nonzero(crossing)} pairs of triangles "
                                "cross each other")

    # -- geometric properties (divergence theorem) ----------------------------
    def _moments(self):
        """(V, ∫x dV, ∫x x^T dV) of the enclosed region, exact for the polyhedron."""
        o = self.vertices.mean(axis=0)
        a, b, c = (self.vertices[self.faces[:, k]] - o for k in range(3))
        v = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6
        s = a + b + c
        V = v.sum()
        first = (v[:, None] * s).sum(axis=0) / 4
        second = np.einsum("i,ij,ik->jk", v, a, a) + np.einsum("i,ij,ik->jk", v, b, b)
        second = (second + np.einsum("i,ij,ik->jk", v, c, c) + np.einsum("i,ij,ik->jk", v, s, s)) / 20
        # shift back from the reference point o
        second = second + np.outer(first, o) + np.outer(o, first) + V * np.outer(o, o)
        return V, first + V * o, second

    @functools.cached_property
    def volume(self) -> float:
        return float(self._moments()[0])

    @property
    def equivalent_radius(self) -> float:
        """R = (3V/4π)^(1/3)."""
        return (3 * self.volume / (4 * math.pi)) ** (1 / 3)

    @functools.cached_property
    def centroid(self) -> np.ndarray:
        V, first, _ = self._moments()
        return first / V

    @functools.cached_property
    def second_moments(self) -> np.ndarray:
        """∫ (x − c)(x − c)^T dV about the centroid c."""
        V, _, second = self._moments()
        return second - V * np.outer(self.centroid, self.centroid)

    @property
    def inertia_tensor(self) -> np.ndarray:
        """The inertia tensor of the enclosed volume (unit density) about
        its centroid: tr(M) I − M, M the second moments."""
        M = self.second_moments
        return np.trace(M) * np.eye(3) - M

    @functools.cached_property
    def principal_axes(self):
        """(axes, semi_axes): unit axis vectors as rows, longest first, and
        the semi-axes √(5 λ/V) of the equivalent ellipsoid (λ the second
        moments along the axes)."""
        lam, vectors = np.linalg.eigh(self.second_moments)
        order = np.argsort(lam)[::-1]
        return vectors[:, order].T, np.sqrt(5 * np.maximum(lam[order], 0) / self.volume)

    def write(self, path):
        """Write the surface (STL, PLY, OBJ, .msh, .vtk, .vtu by the suffix)."""
        import meshio

        meshio.write_points_cells(str(path), self.vertices, [("triangle", self.faces.astype(np.int32))])

    def closest_points(self, points) -> np.ndarray:
        """The point of the surface nearest to each of ``points`` (N, 3)
        (VTK's cell locator, through pyvista)."""
        import pyvista

        cells = np.column_stack([np.full(len(self.faces), 3), self.faces]).ravel()
        found = pyvista.PolyData(self.vertices, cells).find_closest_cell(
            np.asarray(points, dtype=float), return_closest_point=True)
        closest = cast(tuple, found)[1]
        return np.asarray(closest).reshape(-1, 3)

    def transformed(self, scale=1.0, rotation=None, translation=(0.0, 0.0, 0.0)) -> TriangulatedSurface:
        """The same surface, placed by x ↦ Q (scale·x) + t (a similarity:
        nothing checked changes)."""
        Q = np.eye(3) if rotation is None else rotation_matrix(rotation)
        return TriangulatedSurface(scale * self.vertices @ Q.T + np.asarray(translation, dtype=float), self.faces,
                                   name=self.name, check=False)


def _segment_crosses(p, q, triangles, extent):
    """Whether segments pq (k, 3) cross triangles (k, 3, 3) at an interior
    point of both (signed volumes with a relative tolerance; touching and
    coplanar contacts do not count)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    tol = 1e-12 * extent**3

    def orient(u, v, w, z):
        return np.einsum("ij,ij->i", v - u, np.cross(w - u, z - u))

    sp, sq = orient(a, b, c, p), orient(a, b, c, q)
    straddles = ((sp > tol) & (sq < -tol)) | ((sp < -tol) & (sq > tol))
    s1, s2, s3 = orient(p, q, a, b), orient(p, q, b, c), orient(p, q, c, a)
    inside = ((s1 > tol) & (s2 > tol) & (s3 > tol)) | ((s1 < -tol) & (s2 < -tol) & (s3 < -tol))
    return straddles & inside


def icosphere(subdivisions: int):
    """The unit sphere as an icosahedron subdivided ``subdivisions`` times
    (each triangle into four, new vertices projected onto the sphere):
    (vertices, faces) with outward normals, 20·4ⁿ triangles."""
    t = (1 + 5**0.5) / 2
    v = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
                  (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], dtype=float)
    f = np.array([(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
                  (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
                  (6, 2, 10), (8, 6, 7), (9, 8, 1)])
    v /= np.linalg.norm(v, axis=1)[:, None]
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = v[unique].mean(axis=1)
        ab, bc, ca = len(v) + inverse.reshape(3, -1)
        v = np.vstack([v, mid / np.linalg.norm(mid, axis=1)[:, None]])
        a, b, c = f.T
        f = np.concatenate([np.c_[a, ab, ca], np.c_[b, bc, ab], np.c_[c, ca, bc], np.c_[ab, bc, ca]])
    return v, f


#: A cell body with three protrusions: (direction, length over the body radius).
PROTRUSIONS = (((0.0, 0.0, 1.0), 1.2), ((0.3, 0.0, -1.0), 0.8), ((0.0, 1.0, 0.2), 0.6))


def protrusion_cell(subdivisions=4, protrusions=PROTRUSIONS, sharpness=12) -> TriangulatedSurface:
    """A star-shaped cell: the unit sphere's icosphere moved radially to
    r(n) = 1 + Σ ℓ_k max(n·d_k, 0)^p, a body with smooth protrusions of
    lengths ℓ_k along the unit directions d_k (p = ``sharpness`` sets their
    width: half the length at the angle arccos(2^(−1/p)), 19° for p = 12)."""
    v, f = icosphere(subdivisions)
    r = np.ones(len(v))
    for direction, reach in protrusions:
        d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
        r += reach * np.maximum(v @ d, 0) ** sharpness
    return TriangulatedSurface(v * r[:, None], f, name="protrusion cell")
