"""Level-set measures read from a recovered field by root-finding along rays
from the cell surface (issue 13 §2, issue 11 §3): the reach X_t of the
aligned region λ1 ≥ λc (NOTES 10) and the sensing distance X_c (NOTES 11).

:func:`fibrousx.measures.aligned_region` thresholds λ1 at cell midpoints, so
its X_t moves in steps of an element (2R wide at the end of the region on
the studies' quick meshes).  Here λ1, the largest principal stretch (Eq. 2),
is recovered as a continuous field, its L² projection onto Lagrange
elements (:func:`largest_stretch`), and the level set λ1 = λc is found along
a ray by bracketing it between samples and :func:`scipy.optimize.brentq`
inside the bracket (:func:`first_crossing`).

A ray starts at the cell's centre (its centroid, ``problem.cell_centre``) and
is measured from where it leaves the cell (:func:`ray_through_matrix`): on
the analytic surface of a spheroidal cell, else at its first crossing with
the mesh's cell-interface facets, so that a cell read from a file needs no
analytic surface.  It ends at its next crossing with any boundary facet (the
outer boundary, or the cell again for a cell that is not star-shaped about
its centroid).  A level set beyond that end is censored (``{"bound": ">",
"value": ...}``, :func:`fibrousx.results.censored`).

Under MPI every evaluation takes the value in the owning cell
(:func:`fibrousx.measures.point_values`), so brentq sees the same numbers and
returns the same root on every rank.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import dolfinx
import dolfinx.fem
import dolfinx.fem.petsc
import dolfinx.geometry
import dolfinx.mesh
import numpy as np
import ufl
from petsc4py import PETSc
from scipy.optimize import brentq

from fibrousx import compat, measures
from fibrousx.results import censored, is_censored
from fibrousx.sampling import locate

#: A crossing of the mesh's cell facets this close (relative) to a spheroidal
#: cell's analytic surface is that surface (:func:`ray_through_matrix`).
SURFACE_GAP = 1e-2

#: Samples along a ray that bracket its first crossing (a gap in the level set
#: shorter than length/SAMPLES can be missed).
SAMPLES = 400


def largest_stretch(problem, degree=None):
    """λ1 = max_a λ_a (Eq. 2; the hoop stretch included when axisymmetric)
    of the converged state, L²-projected onto continuous Lagrange elements of
    ``degree`` (default the displacement's; the mass matrix solved by CG to
    1e-12)."""
    mesh = problem.mesh.mesh
    stretches = measures.kinematics(problem).principal_stretches()
    lam1 = stretches[0]
    for lam in stretches[1:]:
        lam1 = ufl.max_value(lam1, lam)
    return project(lam1, mesh, degree or problem.degree, name="largest_stretch")


def project(expr, mesh, degree, name=None):
    """The L² projection of the scalar UFL ``expr`` onto Lagrange elements of
    ``degree`` on ``mesh``."""
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", degree))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    dx = ufl.dx(domain=mesh, metadata={"quadrature_degree": 2 * degree + 2})
    A = dolfinx.fem.petsc.assemble_matrix(compat.form(u * v * dx))
    A.assemble()
    b = dolfinx.fem.petsc.assemble_vector(compat.form(expr * v * dx))
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    f = dolfinx.fem.Function(V, name=name)
    ksp = PETSc.KSP().create(mesh.comm)
    ksp.setOperators(A)
    ksp.setType("cg")
    ksp.getPC().setType("jacobi")
    ksp.setTolerances(rtol=1e-12, atol=0.0, max_it=10000)
    ksp.solve(b, f.x.petsc_vec)
    converged = ksp.getConvergedReason() > 0
    for obj in (ksp, A, b):
        obj.destroy()
    if not converged:
        raise RuntimeError("the L2 projection's CG solve did not converge")
    f.x.scatter_forward()
    return f


def first_crossing(evaluate, length, level, samples=SAMPLES, xtol=None):
    """The first s in (0, length) where ``evaluate(s)`` (an array of s → an
    array, the same on every rank) falls below ``level``: bracketed between
    ``samples`` points and found by brentq to ``xtol`` (default 1e-10 of
    ``length``).  0.0 if it starts below; censored (> length) if it never
    falls below."""
    s = np.linspace(0.0, length, samples)
    values = np.asarray(evaluate(s), dtype=float)
    if values[0] < level:
        return 0.0
    below = np.flatnonzero(values < level)
    if len(below) == 0:
        return censored(length)
    i = below[0]
    return float(brentq(lambda x: float(evaluate(np.array([x]))[0]) - level, s[i - 1], s[i],
                        xtol=xtol or 1e-10 * length, rtol=1e-14))


@dataclass(frozen=True)
class Ray:
    """The part of a ray from the cell centre that runs through the matrix:
    ``start`` on the cell surface, unit ``direction``, ``length`` to the
    next boundary facet; ``offset`` the distance of ``start`` from the
    centre."""

    start: np.ndarray
    direction: np.ndarray
    length: float
    offset: float

    def points(self, s):
        return self.start + np.outer(s, self.direction)


def boundary_facets(mesh, facets=None, curved=False):
    """Vertex coordinates (K, tdim, gdim) of the given local facets, or of
    every exterior facet, gathered from all ranks (straight facets through
    the vertices of curved ones); ``curved``: all the facets' geometry
    nodes (K, nodes, gdim), a quadratic triangle's as (v0, v1, v2, m12,
    m02, m01), mᵢⱼ the node on the edge vᵢvⱼ (:func:`ray_surface_crossings`)."""
    tdim = mesh.topology.dim
    fdim = tdim - 1
    mesh.topology.create_connectivity(fdim, tdim)
    if facets is None:
        facets = dolfinx.mesh.exterior_facet_indices(mesh.topology)
    owned = np.asarray(facets, dtype=np.int32)
    owned = owned[owned < mesh.topology.index_map(fdim).size_local]
    gdim = mesh.geometry.dim
    nodes = compat.entity_nodes(mesh, fdim, owned)
    coords = mesh.geometry.x[nodes if curved else nodes[:, :tdim]][..., :gdim]
    if curved and coords.shape[1] == 6:  # a quadratic triangle: each edge node to its edge's place
        vertex = coords[:, :3]
        middles = np.stack([(vertex[:, j] + vertex[:, k]) / 2 for j, k in ((1, 2), (0, 2), (0, 1))], axis=1)
        nearest = np.linalg.norm(coords[:, 3:, None] - middles[:, None], axis=-1).argmin(axis=2)  # node → edge
        mixed = int(np.count_nonzero((np.sort(nearest, axis=1) != np.arange(3)).any(axis=1)))
        if mixed:
            raise RuntimeError(f"{mixed} of {len(coords)} quadratic facets have two edge nodes nearest the "
                               "same edge's midpoint: their edge nodes cannot be ordered by edge")
        edge_nodes = np.empty_like(coords[:, 3:])
        np.put_along_axis(edge_nodes, nearest[..., None], coords[:, 3:], axis=1)
        coords = np.concatenate([vertex, edge_nodes], axis=1)
    gathered = [c for c in mesh.comm.allgather(coords) if len(c)]  # a rank without facets has no nodes' shape
    return np.concatenate(gathered) if gathered else coords


def _triangle_crossings(origin, direction, p0, e1, e2, eps=1e-9):
    """Möller–Trumbore: where the line origin + t·direction meets the plane
    of each triangle p0 + ξ e1 + η e2 (K, 3): (whether it does, not
    parallel to it; ξ; η; t), ξ, η, t 0 where it does not."""
    pvec = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    ok = np.abs(det) > eps * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    inv = np.where(ok, 1 / np.where(ok, det, 1.0), 0.0)
    tvec = origin - p0
    qvec = np.cross(tvec, e1)
    return (ok, np.einsum("ij,ij->i", tvec, pvec) * inv, qvec @ direction * inv,
            np.einsum("ij,ij->i", e2, qvec) * inv)


def ray_facet_crossings(origin, direction, facets, eps=1e-9):
    """Distances t > 0 (sorted) at which the ray origin + t·direction crosses
    the straight ``facets`` (K, tdim, gdim): segments in 2D, triangles in 3D
    (:func:`_triangle_crossings`).  Facets that contain the ray's line (an
    axis, a symmetry plane) are not crossings."""
    o, d = np.asarray(origin, dtype=float), np.asarray(direction, dtype=float)
    p0 = facets[:, 0]
    if facets.shape[-1] == 2:
        e = facets[:, 1] - p0
        cross = lambda a, b: a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]  # noqa: E731
        denom = cross(d, e)
        ok = np.abs(denom) > eps * np.linalg.norm(e, axis=1)
        w = p0[ok] - o
        t, u = cross(w, e[ok]) / denom[ok], cross(w, d) / denom[ok]
        t = t[(u >= -eps) & (u <= 1 + eps)]
    else:
        ok, u, v, t = _triangle_crossings(o, d, p0, facets[:, 1] - p0, facets[:, 2] - p0, eps)
        t = t[ok & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps)]
    return np.sort(t[t > eps])


def _quadratic_triangle(xi, eta, nodes):
    """Position (K, gdim) and tangents ∂x/∂ξ, ∂x/∂η of the quadratic
    triangles ``nodes`` (K, 6, gdim; :func:`boundary_facets` with
    ``curved``) at reference points (ξ, η) (K,)."""
    L = np.stack([1 - xi - eta, xi, eta])  # barycentric coordinates (3, K)
    shape = np.concatenate([L * (2 * L - 1), 4 * np.stack([L[1] * L[2], L[0] * L[2], L[0] * L[1]])])
    dL = np.array([[-1.0, 1.0, 0.0], [-1.0, 0.0, 1.0]])  # ∂L/∂(ξ, η)
    pairs = ((1, 2), (0, 2), (0, 1))
    dshape = np.stack([np.concatenate([d[:, None] * (4 * L - 1),
                                       4 * np.stack([d[j] * L[k] + d[k] * L[j] for j, k in pairs])])
                       for d in dL])  # (2, 6, K)
    return (np.einsum("nk,knd->kd", shape, nodes), np.einsum("nk,knd->kd", dshape[0], nodes),
            np.einsum("nk,knd->kd", dshape[1], nodes))


def ray_surface_crossings(origin, direction, facets, iterations=20, tol=1e-12):
    """Distances t > 0 (sorted) at which the ray origin + t·direction
    crosses the mesh's own boundary ``facets`` (:func:`boundary_facets`):
    straight facets by :func:`ray_facet_crossings`; quadratic triangles
    (a P2 geometry, whose faces bulge off the plane of their vertices by
    O(h²/R)) by Newton's method on x(ξ, η) = origin + t·direction from the
    crossing of the straight triangle, for every triangle whose straight
    crossing lies within a quarter of its reference triangle beyond its
    edges (the curved crossing can fall in a neighbour's)."""
    if facets.shape[1] != 6:
        return ray_facet_crossings(origin, direction, facets)
    o, d = np.asarray(origin, dtype=float), np.asarray(direction, dtype=float)
    e1 = facets[:, 1] - facets[:, 0]
    ok, xi, eta, t = _triangle_crossings(o, d, facets[:, 0], e1, facets[:, 2] - facets[:, 0])
    near = ok & (xi >= -0.25) & (eta >= -0.25) & (xi + eta <= 1.25)
    nodes, xi, eta, t = facets[near], xi[near], eta[near], t[near]
    scale = np.linalg.norm(e1[near], axis=1)
    for _ in range(iterations):
        x, dxi, deta = _quadratic_triangle(xi, eta, nodes)
        residual = x - o - t[:, None] * d
        jacobian = np.stack([dxi, deta, np.broadcast_to(-d, dxi.shape)], axis=-1)
        step = -np.einsum("kij,kj->ki", np.linalg.pinv(jacobian), residual)  # pinv: a tangent ray stops, not raises
        xi, eta, t = xi + step[:, 0], eta + step[:, 1], t + step[:, 2]
        if np.all(np.abs(step) <= tol * np.maximum(1.0, np.abs(t))[:, None]):
            break
    x = _quadratic_triangle(xi, eta, nodes)[0]
    converged = np.linalg.norm(x - o - t[:, None] * d, axis=1) <= 1e-9 * scale
    eps = 1e-9
    hit = converged & (xi >= -eps) & (eta >= -eps) & (xi + eta <= 1 + eps) & (t > eps)
    return np.sort(t[hit])


def _segment_distances(points, a, b):
    """Distances (N, K) of points (N, gdim) to the segments a→b (K, gdim)."""
    e = b - a
    w = points[:, None, :] - a[None]
    t = np.clip(np.einsum("nkd,kd->nk", w, e) / np.einsum("kd,kd->k", e, e), 0.0, 1.0)
    return np.linalg.norm(w - t[..., None] * e[None], axis=-1)


def _distance_to_quadratic_triangles(points, facets, iterations=30, tol=1e-12):
    """The distance of each point (N, 3) to the nearest of the quadratic
    triangles ``facets`` (K, 6, 3): on each triangle the nearest point by
    Gauss–Newton on (x(ξ, η) − p)·∂x/∂(ξ, η) = 0 from its centroid, kept in
    the reference triangle (ξ, η ≥ 0, ξ + η ≤ 1) after every step."""
    n, k = len(points), len(facets)
    nodes = np.broadcast_to(facets, (n, *facets.shape)).reshape(n * k, 6, 3)
    p = np.repeat(points, k, axis=0)
    xi, eta = np.full(n * k, 1 / 3), np.full(n * k, 1 / 3)
    for _ in range(iterations):
        x, dxi, deta = _quadratic_triangle(xi, eta, nodes)
        jacobian = np.stack([dxi, deta], axis=-1)  # (n k, 3, 2)
        step = -np.einsum("kij,kj->ki", np.linalg.pinv(jacobian), x - p)
        new_xi = np.clip(xi + step[:, 0], 0.0, 1.0)
        new_eta = np.clip(eta + step[:, 1], 0.0, 1.0 - new_xi)
        moved = max(np.abs(new_xi - xi).max(), np.abs(new_eta - eta).max())
        xi, eta = new_xi, new_eta
        if moved <= tol:
            break
    x = _quadratic_triangle(xi, eta, nodes)[0]
    return np.linalg.norm(x - p, axis=1).reshape(n, k).min(axis=1)


def distance_to_facets(points, facets):
    """The distance of each point (N, gdim) to the nearest of ``facets``
    (:func:`boundary_facets`): straight segments in 2D, straight triangles
    (K, 3, 3) in 3D (the distance to the plane where the point projects
    inside, else to the nearest edge), or quadratic triangles (K, 6, 3),
    the curved surface the rays start on
    (:func:`_distance_to_quadratic_triangles`)."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    if facets.shape[1] == 6:
        return _distance_to_quadratic_triangles(points, facets)
    if facets.shape[-1] == 2:
        return _segment_distances(points, facets[:, 0], facets[:, 1]).min(axis=1)
    p0, e1, e2 = facets[:, 0], facets[:, 1] - facets[:, 0], facets[:, 2] - facets[:, 0]
    normal = np.cross(e1, e2)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    w = points[:, None, :] - p0[None]
    height = np.einsum("nkd,kd->nk", w, normal)
    q = w - height[..., None] * normal[None]  # the projection, relative to p0
    g = np.array([[np.einsum("kd,kd->k", x, y) for y in (e1, e2)] for x in (e1, e2)])  # Gram matrix (2, 2, K)
    rhs = np.stack([np.einsum("nkd,kd->nk", q, e1), np.einsum("nkd,kd->nk", q, e2)])
    det = g[0, 0] * g[1, 1] - g[0, 1] ** 2
    u = (g[1, 1] * rhs[0] - g[0, 1] * rhs[1]) / det
    v = (g[0, 0] * rhs[1] - g[0, 1] * rhs[0]) / det
    inside = (u >= 0) & (v >= 0) & (u + v <= 1)
    edges = np.minimum.reduce([_segment_distances(points, facets[:, i], facets[:, j])
                               for i, j in ((0, 1), (1, 2), (2, 0))])
    return np.where(inside, np.abs(height), edges).min(axis=1)


def _located(mesh, origin, direction, t, tree=None):
    """The first of the distances ``t`` along the ray at which DOLFINx
    locates a point in the mesh (``tree``: its cells' bounding-box tree, if
    the caller keeps one).  A quadratic cell face bulges beyond the
    convex hull of its nodes (by a third of its edge nodes' offset at its
    centre), and DOLFINx finds a point's cell in that hull: a point on the
    curved surface itself can be in no cell it finds."""
    points = np.asarray(origin, dtype=float) + np.outer(t, direction)
    inside = np.setdiff1d(np.arange(len(t)), locate(mesh, points, tree)[3])
    if len(inside) == 0:
        raise ValueError(f"the ray from {tuple(origin)} along {tuple(direction)} does not enter the mesh "
                         f"within {t[-1] - t[0]:.3g} of the cell surface")
    return float(t[inside[0]])


def _entry(mesh, origin, direction, t, tree=None):
    """The ray's entry into the matrix at its crossing ``t`` with the curved
    cell surface, moved on by at most 1e-2 t into the cells DOLFINx finds
    (:func:`_located`)."""
    return _located(mesh, origin, direction, t * (1 + np.concatenate([[0.0], np.geomspace(1e-9, 1e-2, 15)])), tree)


def ray_facets(problem):
    """The facets a ray through the matrix crosses, gathered from all ranks:
    (the exterior facets other than the cell's, straight; the cell's,
    curved ones with all their nodes: :func:`boundary_facets`)."""
    mesh = problem.mesh.mesh
    cell = problem.mesh.facets("cell")
    mesh.topology.create_connectivity(mesh.topology.dim - 1, mesh.topology.dim)
    others = np.setdiff1d(dolfinx.mesh.exterior_facet_indices(mesh.topology), cell)
    return boundary_facets(mesh, others), boundary_facets(mesh, cell, curved=True)


def ray_through_matrix(problem, direction, facets=None, tree=None):
    """The :class:`Ray` from the cell centre along ``direction``: from the
    cell surface (analytic for a spheroidal cell, else the first crossing
    with the mesh's own cell-interface facets, curved ones included:
    :func:`ray_surface_crossings`) to the next crossing of a boundary facet,
    the cell's again or any other (``facets``: :func:`ray_facets`, and
    ``tree``: the cells' bounding-box tree, if a caller that casts many
    rays keeps them)."""
    mesh = problem.mesh.mesh
    centre = np.asarray(problem.cell_centre, dtype=float)
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    geo = problem.geometry
    others, cell = ray_facets(problem) if facets is None else facets
    crossings = ray_surface_crossings(centre, d, cell)
    if getattr(geo, "a", None) is not None and getattr(geo, "b", None) is not None:  # spheroid (x/a)² + (z/b)² = 1
        offset = 1.0 / np.sqrt(np.sum(d[:-1] ** 2) / geo.a**2 + d[-1] ** 2 / geo.b**2)
        # the mesh's curved cell surface lies off the analytic one by O(h³): its crossing there is the start, not
        # an end (a ray 1e-7 long was censored at once)
        crossings = crossings[np.abs(crossings - offset) > SURFACE_GAP * offset]
    else:
        if len(crossings) == 0:
            raise ValueError(f"the ray from the cell centre along {tuple(d)} does not cross the cell surface")
        offset = _entry(mesh, centre, d, float(crossings[0]), tree)
    scale = float(np.ptp(others.reshape(-1, others.shape[-1]), axis=0).max())
    ends = np.sort(np.concatenate([ray_facet_crossings(centre, d, others), crossings]))
    ends = ends[ends > offset + 1e-9 * scale]
    if len(ends) == 0:
        raise ValueError(f"the ray from the cell centre along {tuple(d)} does not leave the mesh")
    length = float(ends[0] - offset) * (1 - 1e-9)  # the end point inside the last element
    return Ray(centre + offset * d, d, length, float(offset))


@dataclass(frozen=True)
class Reach:
    """Where a level set crosses a ray: ``distance`` from the cell surface
    along the ray (issue 11 §3), ``from_centre`` the same point's distance
    from the cell centre (NOTES 10's X_t), ``to_surface`` its distance to
    the nearest cell-interface facet, on the curved surface the rays start
    from for quadratic facets (None unless the facets were given; equal to
    ``distance`` along a ray normal to the surface, e.g. a spheroid's
    axes), each censored (> the ray's end) if the level set lies
    beyond the domain; lengths in the problem's (R)."""

    distance: float | dict
    from_centre: float | dict
    ray: Ray
    to_surface: float | dict | None = None

    def to_dict(self) -> dict:
        return {"distance": self.distance, "from_centre": self.from_centre, "to_surface": self.to_surface,
                "surface_point": self.ray.start.tolist(), "direction": self.ray.direction.tolist()}


def level_reach(field, ray, level, samples=SAMPLES, tree=None, cell=None) -> Reach:
    """The first crossing of ``field`` = ``level`` (from above) along
    ``ray`` from the cell surface; ``cell``: the cell-interface facets
    (:func:`boundary_facets`), for the distance to them."""
    mesh = field.function_space.mesh
    tree = tree if tree is not None else dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
    s = first_crossing(lambda s: measures.point_values(field, ray.points(s), tree)[:, 0], ray.length, level,
                       samples)
    at = s["value"] if is_censored(s) else s
    mark = censored if is_censored(s) else float
    to_surface = None if cell is None else mark(distance_to_facets(ray.points([at]), cell)[0])
    return Reach(s, mark(at + ray.offset), ray, to_surface)


def transmission_distance(problem, lambda_c, direction=None, degree=None, samples=SAMPLES, field=None) -> Reach:
    """X_t along ``direction`` (default the long axis z): where the
    recovered λ1 (``field``, else :func:`largest_stretch` of ``degree``)
    first falls below λc, from the cell surface (:class:`Reach`)."""
    mesh = problem.mesh.mesh
    if direction is None:
        direction = np.eye(mesh.geometry.dim)[-1]
    field = largest_stretch(problem, degree) if field is None else field
    facets = ray_facets(problem)
    tree = dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
    return level_reach(field, ray_through_matrix(problem, direction, facets, tree), lambda_c, samples, tree,
                       cell=facets[1])


def default_directions(problem, n=91):
    """A fan of ``n`` directions over the model's part of the unit circle
    about the cell centre (axisymmetric: r ≥ 0; z ≥ 0 too when z = 0 through
    the centre is a symmetry plane); an octant of the sphere in 3D models
    with symmetry planes, the whole sphere (a Fibonacci lattice of 2n
    points) for a whole cell."""
    geo = problem.geometry
    if geo.dim == 2:
        lo = 0.0 if problem.cell_centre[-1] == 0 else -np.pi / 2
        theta = np.linspace(lo, np.pi / 2, n)
        return np.column_stack([np.cos(theta), np.sin(theta)])
    if getattr(geo, "whole", False):
        k = np.arange(2 * n) + 0.5
        z = 1 - 2 * k / (2 * n)
        phi = np.pi * (1 + 5**0.5) * k
        r = np.sqrt(1 - z**2)
        return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    k = max(int(np.sqrt(n)), 2)
    theta, phi = np.meshgrid(np.linspace(0, np.pi / 2, k), np.linspace(0, np.pi / 2, k), indexing="ij")
    d = np.column_stack([(np.sin(theta) * np.cos(phi)).ravel(), (np.sin(theta) * np.sin(phi)).ravel(),
                         np.cos(theta).ravel()])
    return np.unique(np.round(d, 14), axis=0)


def region_reach(problem, lambda_c, directions=None, degree=None, samples=SAMPLES, field=None) -> dict:
    """X_t over the aligned region: the largest distance from the cell
    centre at which the recovered λ1 (``field``, else :func:`largest_stretch`
    of ``degree``) first falls below λc, over a fan of rays
    (``directions``, default :func:`default_directions`).  Only the
    rays whose bracket can hold the largest root are refined by brentq.
    Returns {"from_centre": the largest (censored if a ray reaches the
    boundary aligned), "direction": its ray's, "rays": the number of rays}."""
    field = largest_stretch(problem, degree) if field is None else field
    mesh = field.function_space.mesh
    tree = dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
    facets = ray_facets(problem)
    directions = default_directions(problem) if directions is None else np.asarray(directions, dtype=float)
    rays = [ray_through_matrix(problem, d, facets, tree) for d in directions]
    t = np.linspace(0.0, 1.0, samples)
    values = measures.point_values(field, np.concatenate([r.points(t * r.length) for r in rays]), tree)
    values = values[:, 0].reshape(len(rays), samples)
    lo, hi = np.zeros(len(rays)), np.zeros(len(rays))  # bracket of each ray's crossing, from the centre
    for k, (ray, v) in enumerate(zip(rays, values)):
        below = np.flatnonzero(v < lambda_c)
        i = below[0] if len(below) else samples
        if i == 0:
            lo[k] = hi[k] = ray.offset
        elif i == samples:
            lo[k] = hi[k] = np.inf
        else:
            lo[k], hi[k] = ray.offset + t[i - 1] * ray.length, ray.offset + t[i] * ray.length
    if np.isinf(lo).any():
        k = int(np.flatnonzero(np.isinf(lo))[0])
        ray = rays[k]
        return {"from_centre": censored(ray.offset + ray.length), "direction": ray.direction.tolist(),
                "rays": len(rays)}
    best, where = -np.inf, 0  # the ray of the largest lo is always among those refined
    for j in np.flatnonzero(hi >= lo.max()):
        # a number, not censored: every ray's samples crossed λc (no lo is inf)
        reach = cast(float, level_reach(field, rays[j], lambda_c, samples, tree).from_centre)
        if reach > best:
            best, where = reach, int(j)
    return {"from_centre": float(best), "direction": rays[where].direction.tolist(), "rays": len(rays)}


def profile_ray(problem, name, tree=None) -> Ray:
    """The geometry's profile line ``name`` as a :class:`Ray` through the
    mesh: from its start on the cell surface, except for a cell without an
    analytic surface (a remeshed surface file: its mesh's surface lies up to
    O(h_cell²/R) off the file's), where it starts at the crossing of the
    line with the mesh's own cell facets nearest the file's surface
    (:func:`ray_surface_crossings`); ``offset``: the start's distance from
    the cell centre; ``tree``: the cells' bounding-box tree, if the caller
    keeps one."""
    start, direction, length = (np.asarray(v, dtype=float) for v in problem.geometry.profile_lines()[name])
    centre = np.asarray(problem.cell_centre, dtype=float)
    geo = problem.geometry
    if getattr(geo, "a", None) is None or getattr(geo, "b", None) is None:
        origin = start - float(np.dot(start - centre, direction)) * direction  # the line's foot nearest the centre
        cell = boundary_facets(problem.mesh.mesh, problem.mesh.facets("cell"), curved=True)
        crossings = ray_surface_crossings(origin, direction, cell)
        if len(crossings):
            s = float(np.dot(start - origin, direction))
            t = _entry(problem.mesh.mesh, origin, direction, float(crossings[np.argmin(np.abs(crossings - s))]),
                       tree)
            start, length = origin + t * direction, length - (t - s)
    return Ray(start, direction, float(length) * (1 - 1e-9), float(np.linalg.norm(start - centre)))


def sensing_distance(problem, name=None, level=0.1, samples=SAMPLES):
    """X_c (NOTES 11) along the geometry's profile line ``name`` (default its
    first): where u·e/u0 (u0 that component at the line's start on the cell)
    first falls to ``level``, by brentq on the displacement field; distance
    from the centre (as :func:`fibrousx.measures.sensing_distance`), None if
    u0 = 0, censored beyond the line's end."""
    mesh = problem.mesh.mesh
    tree = dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
    ray = profile_ray(problem, name or next(iter(problem.geometry.profile_lines())), tree)
    along = lambda s: measures.point_values(problem.u, ray.points(s), tree) @ ray.direction  # noqa: E731
    u0 = float(along(np.zeros(1))[0])
    if u0 == 0:
        return None
    s = first_crossing(lambda s: along(s) / u0, ray.length, level, samples)
    return censored(s["value"] + ray.offset) if is_censored(s) else s + ray.offset
