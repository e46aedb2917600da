"""Loads given on the cell surface (``[loading] type``): a displacement
field given at points, interpolated onto the surface as the interface's
Dirichlet data (``surface_displacement``); a traction field given at points
(``traction``) or a normal pressure (``pressure``), dead Neumann loads on
the reference surface.  All are scaled by the load factor of the load
stepping, as the contraction is.

A dead load does not follow the deformation: its work ∫ t·u dS (per unit
reference area) is linear in u, so it leaves the Jacobian the symmetric
second derivative of the energy (a follower load, t = −p J F⁻ᵀ N, would not).
With no Dirichlet condition on the cell the gel is held by its other
boundaries, which must not all be free; a net force or moment of the data
is carried by them.

Point files are CSV: '#' lines are comments (``# unit = R`` gives the
length unit), then a header naming the columns (x, y, z and ux, uy, uz, or
tx, ty, tz, in any order), then one row of numbers per point.  Lengths are
in the case's unit (``unit = "case"``, that of the geometry's lengths) or
in cell sizes R (``unit = "R"``); tractions and pressures in the unit of the
material's moduli.  The field is interpolated by
:class:`scipy.interpolate.RBFInterpolator`, kernel :data:`KERNEL` with a
linear polynomial (so an affine field is reproduced exactly), over all
points or, beyond :data:`GLOBAL_POINTS`, their :data:`NEIGHBORS` nearest;
``smoothing`` is scipy's (0 interpolates, in units of R).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from fibrousx import validation
from fibrousx.geometry.boundaries import boundary_conditions
from fibrousx.loading import LoadingError, cell_in_matrix
from fibrousx.results import read_document

#: The radial basis function of the interpolation (scipy's default).
KERNEL = "thin_plate_spline"
#: Up to this many points the interpolant uses all of them; beyond, the nearest NEIGHBORS.
GLOBAL_POINTS = 2000
NEIGHBORS = 64
#: Fewest points accepted (a linear polynomial in 3D needs 4 not coplanar).
MIN_POINTS = 10
#: Default ``max_distance`` of a point from the cell surface, in h_cell.
DISTANCE = 3.0
UNITS = ("case", "R")


def read_points(path, columns, error=LoadingError) -> tuple[np.ndarray, str | None]:
    """(rows (N, 6) in the order of ``columns``, the unit of a ``# unit =``
    comment or None) of a point file (module docstring); a row that is not
    all finite numbers is refused with its line number."""
    text = read_document(path, lambda t: t, error)
    unit, header, rows, bad = None, None, [], []
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if line.startswith("#"):
            key, _, value = line[1:].partition("=")
            if key.strip() == "unit":
                unit = value.strip().strip("\"'")
        elif line and header is None:
            header = [name.strip() for name in line.split(",")]
            if sorted(header) != sorted(columns):
                raise error(f"{path} line {number}: the header must name the columns {', '.join(columns)}; "
                            f"got {line!r}")
            order = [header.index(c) for c in columns]
        elif line:
            try:
                values = [float(v) for v in line.split(",")]
            except ValueError:
                values = []
            if len(values) != len(columns) or not np.all(np.isfinite(values)):
                bad.append(number)
            else:
                rows.append([values[i] for i in order])
    if header is None:
        raise error(f"{path}: no header line ({', '.join(columns)})")
    if bad:
        lines = ", ".join(map(str, bad[:10])) + (", …" if len(bad) > 10 else "")
        raise error(f"{path}: {len(bad)} row{'s' if len(bad) > 1 else ''} (line{'s' if len(bad) > 1 else ''} "
                    f"{lines}) {'are' if len(bad) > 1 else 'is'} not {len(columns)} finite numbers")
    return np.array(rows, dtype=float).reshape(-1, len(columns)), unit


def _check_points(path, points):
    """At least MIN_POINTS, no two alike, not all on one plane."""
    n = len(points)
    if n < MIN_POINTS:
        raise LoadingError(f"{path}: {n} point{'s' if n != 1 else ''}; at least {MIN_POINTS} are needed")
    _, first, counts = np.unique(points, axis=0, return_index=True, return_counts=True)
    if np.any(counts > 1):
        raise LoadingError(f"{path}: {int(np.sum(counts[counts > 1]))} rows repeat a point "
                           f"(e.g. data row {int(first[counts > 1][0]) + 1}); give each point once")
    if np.linalg.matrix_rank(points - points.mean(axis=0), tol=1e-9 * np.ptp(points)) < 3:
        raise LoadingError(f"{path}: all points lie on one plane or line; they must surround the cell surface")


def surface_cells(mesh):
    """The local cells with a facet on the cell surface of a :class:`fibrousx.meshing.Mesh`."""
    import dolfinx.mesh

    domain = mesh.mesh
    tdim = domain.topology.dim
    domain.topology.create_connectivity(tdim - 1, tdim)
    return dolfinx.mesh.compute_incident_entities(domain.topology, mesh.facets("cell"), tdim - 1, tdim)


def surface_nodes(V, mesh) -> np.ndarray:
    """The coordinates of the nodes of the function space ``V`` on the cell
    surface of a :class:`fibrousx.meshing.Mesh`, from every rank (N, 3)."""
    import dolfinx.fem

    dofs = dolfinx.fem.locate_dofs_topological(V, mesh.mesh.topology.dim - 1, mesh.facets("cell"))
    local = V.tabulate_dof_coordinates()[dofs[dofs < V.dofmap.index_map.size_local]]
    return np.concatenate(mesh.mesh.comm.allgather(local))


def _held(geometry, boundaries, what):
    """A Neumann load on the cell needs a boundary that holds the gel."""
    if all(kind == "free" for kind in boundary_conditions(geometry, boundaries).values()):
        raise LoadingError(f"{what}: every boundary of {type(geometry).__name__} is free, so nothing "
                           "holds the gel; make its outer boundary fixed or roller")


@dataclass(frozen=True)
class PointField:
    """A field given at points in a CSV ``file`` (module docstring), in
    ``unit`` (default the file's ``# unit =`` comment, else "case");
    ``smoothing`` of the interpolant; points farther than ``max_distance``
    (in ``unit``; default :data:`DISTANCE` h_cell) from the nearest node of
    the displacement's space on the cell surface are refused."""

    file: str
    unit: str | None = validation.param(str, choices=UNITS, optional=True, default=None)
    smoothing: float = validation.param(float, lo=0, default=0.0)
    max_distance: float | None = validation.param(float, lo=0, lo_open=True, optional=True, default=None)

    #: ``[loading] type``, the value columns, whether the values are lengths
    TYPE: ClassVar[str] = ""
    VALUES: ClassVar[tuple[str, ...]] = ()
    LENGTH_VALUES: ClassVar[bool] = False

    def __post_init__(self) -> None:
        validation.validate(self, LoadingError)
        validation.check(f"{type(self).__name__}:", "file", self.file, str, error=LoadingError)
        data, unit = read_points(self.file, ("x", "y", "z", *self.VALUES))
        if unit is not None and unit not in UNITS:
            raise LoadingError(f"{self.file}: # unit = {unit!r}: must be one of {', '.join(map(repr, UNITS))} "
                               "('case': the geometry's length unit, e.g. µm for an ImportedCell in µm; lengths "
                               "in other physical units are not converted here)")
        if unit is not None and self.unit is not None and unit != self.unit:
            raise LoadingError(f"unit = {self.unit!r} contradicts the file's # unit = {unit!r}")
        _check_points(self.file, data[:, :3])
        object.__setattr__(self, "unit", self.unit or unit or "case")
        # the points and the file's hash: set here, not fields (not keys of [loading])
        self._data: np.ndarray
        self._digest: str
        object.__setattr__(self, "_data", data)
        object.__setattr__(self, "_digest", hashlib.sha256(Path(self.file).read_bytes()).hexdigest()[:16])

    def check_case(self, geometry, boundaries):
        cell_in_matrix(geometry, f"type = {self.TYPE!r}", dim=3)

    def interpolant(self, problem):
        """(the field's interpolant in the problem's units, x (3, N) ↦
        values (3, N); what to report); points too far from the surface are
        refused (on every rank alike)."""
        from scipy.interpolate import RBFInterpolator
        from scipy.spatial import cKDTree

        scale = 1 / problem.units.length if self.unit == "case" else 1.0
        points = self._data[:, :3] * scale
        values = self._data[:, 3:] * (scale if self.LENGTH_VALUES else 1.0)
        limit = self.max_distance * scale if self.max_distance is not None else DISTANCE * problem.geometry.h_cell
        distance = cKDTree(surface_nodes(problem.V, problem.mesh)).query(points)[0]
        far = distance > limit
        unit = "R" if self.unit == "R" else "the case's unit"
        if np.any(far):
            raise LoadingError(f"{self.file}: {np.count_nonzero(far)} of {len(points)} points are farther than "
                               f"max_distance = {limit / scale:g} ({unit}) from the cell surface (the farthest "
                               f"{distance.max() / scale:.3g}); move them or raise max_distance")
        neighbors = None if len(points) <= GLOBAL_POINTS else NEIGHBORS
        rbf = RBFInterpolator(points, values, kernel=KERNEL, degree=1, smoothing=self.smoothing, neighbors=neighbors)
        report = {"file": self.file, "points": len(points), "kernel": KERNEL, "smoothing": self.smoothing,
                  "neighbors": neighbors, "largest_distance": float(distance.max() / scale), "distance_unit": unit}
        # no call with no points: scipy's evaluation then divides an integer by zero (SIGFPE)
        return (lambda x: rbf(x.T).T if x.shape[1] else np.zeros((3, 0))), report

    def parameters(self) -> dict:
        return {"type": self.TYPE, "file": self.file, "sha256": self._digest, "points": len(self._data),
                "unit": self.unit, "smoothing": self.smoothing, "max_distance": self.max_distance}


@dataclass(frozen=True)
class SurfaceDisplacement(PointField):
    """The interface displacement (ux, uy, uz) given at points (a measured
    cell-surface displacement), interpolated onto the surface nodes."""

    TYPE = "surface_displacement"
    VALUES = ("ux", "uy", "uz")
    LENGTH_VALUES = True
    neumann = False

    def interface_displacement(self, problem):
        """(x ↦ u at full load, for x of shape (3, N); what to report)."""
        return self.interpolant(problem)


@dataclass(frozen=True)
class SurfaceTraction(PointField):
    """The traction (tx, ty, tz) the cell exerts on the gel, per unit
    reference area, given at points: a dead load."""

    TYPE = "traction"
    VALUES = ("tx", "ty", "tz")
    neumann = True

    def check_case(self, geometry, boundaries):
        super().check_case(geometry, boundaries)
        _held(geometry, boundaries, f"type = {self.TYPE!r}")

    def traction(self, problem):
        """(t at full load in the problem's units, a Function on the cells at the surface; what to report)."""
        import dolfinx.fem

        values, report = self.interpolant(problem)
        t = dolfinx.fem.Function(problem.V, name="traction")
        t.interpolate(lambda x: values(x) / problem.units.stress, cells0=surface_cells(problem.mesh))
        return t, report


@dataclass(frozen=True)
class Pressure:
    """A uniform pressure ``value`` of the cell on the gel (in the unit of
    the material's moduli; > 0 pushes the gel away from the cell): the dead
    traction t = −p N, N the gel's outward reference normal."""

    value: float = validation.param(float, doc="pressure of the cell on the gel")

    neumann = True

    def __post_init__(self):
        validation.validate(self, LoadingError)
        if self.value == 0:
            raise LoadingError("[loading] pressure value = 0: a zero load leaves the gel at rest (u = 0, no "
                               "reaction to measure convergence against); give a nonzero pressure")

    def check_case(self, geometry, boundaries):
        cell_in_matrix(geometry, "type = 'pressure'")
        _held(geometry, boundaries, "type = 'pressure'")

    def traction(self, problem):
        import ufl

        return -(self.value / problem.units.stress) * ufl.FacetNormal(problem.mesh.mesh), {"pressure": self.value}

    def parameters(self) -> dict:
        return {"type": "pressure", "value": self.value}
