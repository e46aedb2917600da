"""Measures of a converged state (NOTES 10–12): profiles, forces, the
aligned region and its reach X_t, the sensing distance X_c.

Every function reads a converged problem and nothing else; results are the
same on every rank (values are reduced over the communicator) and in the
problem's units (lengths in R, stresses in the reference modulus:
:mod:`fibrousx.problem`); :func:`fibrousx.run.measure` returns them in the
user's.
"""

from __future__ import annotations

import math

import dolfinx
import dolfinx.fem
import numpy as np
from mpi4py import MPI

from fibrousx import compat
from fibrousx.kinematics import Kinematics, deformation_gradient
from fibrousx.results import censored
from fibrousx.sampling import locate
from fibrousx.solver import UPDATE_TOLERANCE
from fibrousx.stress import first_piola


def point_values(f, points, tree=None):
    """Values of Function ``f`` at reference ``points`` (N, gdim), on every rank
    (each point in its owning cell, :func:`fibrousx.sampling.locate`);
    ``tree``: the mesh's cell bounding-box tree, if the caller keeps one.
    A point that lies in the hull of a curved (P2) cell's nodes but outside
    the cell, where the cell's pull-back does not converge, is nan (on the
    rank that holds it, so no rank leaves the collective reduction)."""
    mesh = f.function_space.mesh
    pts, local_cell, held, outside = locate(mesh, points, tree)
    if len(outside):
        raise ValueError(f"{len(outside)} points lie outside the mesh")
    size = f.function_space.value_size if hasattr(f.function_space, "value_size") else int(np.prod(f.ufl_shape))
    values = np.zeros((len(points), size))
    sel = np.flatnonzero(held)
    if len(sel):
        try:
            values[sel] = f.eval(pts[sel], local_cell[sel]).reshape(len(sel), -1)
        except RuntimeError:  # a curved cell's pull-back (Newton) failed for a point in its hull, not in it
            for i in sel:
                try:
                    values[i] = f.eval(pts[i : i + 1], local_cell[i : i + 1]).ravel()
                except RuntimeError:
                    values[i] = np.nan
    return mesh.comm.allreduce(values, op=MPI.SUM)


def _tensor_field(problem, expr, name):
    """Interpolate a 3×3 UFL tensor into a discontinuous field of degree p − 1
    whose interpolation points are interior (Legendre variant), so that the
    hoop term u_r/r is never evaluated on the axis r = 0."""
    import basix
    import basix.ufl

    mesh = problem.mesh.mesh
    deg = max(problem.degree - 1, 0)
    element = basix.ufl.element("DG", mesh.basix_cell(), deg, basix.LagrangeVariant.legendre, shape=(3, 3))
    V = dolfinx.fem.functionspace(mesh, element)
    f = dolfinx.fem.Function(V, name=name)
    f.interpolate(compat.expression(expr, compat.interpolation_points(V)))
    return f


def kinematics(problem):
    return Kinematics(deformation_gradient(problem.u, problem.axisymmetric), axisymmetric=problem.axisymmetric)


def axis_points(problem, axis, X):
    """Reference points at distance X from the cell centre along ``axis``
    ('r' / 'x': the equator; 'z': the long axis)."""
    centre = np.asarray(problem.cell_centre, dtype=float)
    if axis not in ("r", "x", "z"):
        raise ValueError(f"axis must be 'r' or 'z', got {axis!r}")
    direction = np.zeros(len(centre))
    direction[0 if axis in ("r", "x") else -1] = 1.0
    return centre + np.outer(X, direction)


def line_profile(problem, name, samples=200):
    """Distances X from the cell centre along a profile line of the geometry
    (from the mesh's own cell surface: :func:`fibrousx.level_sets.profile_ray`)
    and the displacement component along the line there."""
    from fibrousx.level_sets import profile_ray  # level_sets evaluates through this module

    ray = profile_ray(problem, name)
    s = ray.length * np.linspace(0, 1, samples) ** 2  # dense near the cell
    u = point_values(problem.u, ray.points(s)) @ ray.direction
    return ray.offset + s, u


def displacement_profile(problem, axis, X):
    """Displacement along ``axis`` (the component along it) at distances X."""
    gdim = problem.mesh.mesh.geometry.dim
    component = 0 if axis in ("r", "x") else gdim - 1
    return point_values(problem.u, axis_points(problem, axis, X))[:, component]


def force_profile(problem, X):
    """F(X) = 4π X² P_RR(X) on the equator of a spherical cell: the radial
    force through the sphere of reference radius X, from the nominal (first
    Piola–Kirchhoff) stress; equal to 4π x² σ_rr on the deformed sphere."""
    P = _tensor_field(problem, first_piola(problem.symbolic, kinematics(problem)), "P")
    values = point_values(P, axis_points(problem, "r", X)).reshape(-1, 3, 3)
    return 4 * math.pi * X**2 * values[:, 0, 0]


def cell_states(problem):
    """Per cell (at its midpoint): C (N, 3, 3) and the midpoint coordinates."""
    mesh = problem.mesh.mesh
    tdim = mesh.topology.dim
    n = mesh.topology.index_map(tdim).size_local
    X = np.full((1, tdim), 1.0 / (tdim + 1))
    C = compat.expression(kinematics(problem).C, X).eval(mesh, np.arange(n, dtype=np.int32))
    midpoints = dolfinx.mesh.compute_midpoints(mesh, tdim, np.arange(n, dtype=np.int32))
    return np.asarray(C).reshape(n, 3, 3), midpoints[:, : mesh.geometry.dim]


def principal_state(C):
    """Principal stretches (descending) and the direction of the largest, of C."""
    mu, N = np.linalg.eigh(C)
    lam = np.sqrt(np.maximum(mu, 0))[:, ::-1]
    return lam, N[:, :, -1]


def aligned_region(problem, lambda_c):
    """X_t (NOTES 10): the aligned region is where λ_max ≥ λc; its part that
    touches the cell is found by a flood fill over cell neighbours on rank 0.
    Returns {"max": X_t/R over that region (from cell midpoints), "cells":
    the number of its cells}; :func:`fibrousx.level_sets.region_reach` finds
    X_t by root-finding instead."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    mesh = problem.mesh.mesh
    comm = mesh.comm
    tdim = mesh.topology.dim
    C, mid = cell_states(problem)
    lam, _ = principal_state(C)
    aligned = lam[:, 0] >= lambda_c
    n = len(lam)
    mesh.topology.create_connectivity(tdim, 0)
    c2v = mesh.topology.connectivity(tdim, 0)
    local_vertices = c2v.array.reshape(n if n else 0, -1)[:n] if n else np.zeros((0, tdim + 1), dtype=np.int64)
    vmap = mesh.topology.index_map(0)
    global_vertices = vmap.local_to_global(local_vertices.ravel().astype(np.int32)).reshape(local_vertices.shape)
    # cells touching the cell interface
    fdim = tdim - 1
    mesh.topology.create_connectivity(fdim, tdim)
    f2c = mesh.topology.connectivity(fdim, tdim)
    touching = np.zeros(n, dtype=bool)
    for f in problem.mesh.facets("cell"):
        for c in f2c.links(f):
            if c < n:
                touching[c] = True
    parts = comm.gather((mid, aligned, touching, global_vertices), root=0)
    result = None
    if comm.rank == 0:
        mid = np.concatenate([p[0] for p in parts])
        aligned = np.concatenate([p[1] for p in parts])
        touching = np.concatenate([p[2] for p in parts])
        verts = np.concatenate([p[3] for p in parts])
        idx = np.flatnonzero(aligned)
        result = {"max": 0.0, "cells": 0}
        if len(idx):
            # aligned cells sharing a vertex are connected
            sub = verts[idx]
            rows = np.repeat(np.arange(len(idx)), sub.shape[1])
            _, vid = np.unique(sub.ravel(), return_inverse=True)
            incidence = coo_matrix((np.ones(len(rows)), (rows, vid)), shape=(len(idx), vid.max() + 1)).tocsr()
            adjacency = incidence @ incidence.T
            _, labels = connected_components(adjacency, directed=False)
            keep = np.isin(labels, np.unique(labels[touching[idx]]))
            chosen = idx[keep]
            dist = np.linalg.norm(mid[chosen] - np.asarray(problem.cell_centre), axis=1)
            R = problem.geometry.R
            result["max"] = float(dist.max() / R) if len(chosen) else 0.0
            result["cells"] = int(len(chosen))
    return comm.bcast(result, root=0)


def principal_at(problem, points):
    """Principal stretches (descending) and the reference direction N of the
    largest one, at reference points (N, gdim)."""
    Cf = _tensor_field(problem, kinematics(problem).C, "C")
    return principal_state(point_values(Cf, np.asarray(points, dtype=float)).reshape(-1, 3, 3))


def long_axis_reach(problem, lambda_c, samples=2000):
    """Distance X_t/R along the long (z) axis from the cell to where λ_max
    first drops below λc."""
    geo = problem.geometry
    z_max = geo.L - problem.cell_centre[-1]
    X = np.linspace(geo.b, z_max, samples)
    X[0] += 1e-9 * geo.L
    X[-1] -= 1e-9 * geo.L
    lam, _ = principal_at(problem, axis_points(problem, "z", X))
    below = np.flatnonzero(lam[:, 0] < lambda_c)
    if len(below) == 0:
        return float(X[-1] / geo.R)
    if below[0] == 0:
        return float(geo.b / geo.R) if lam[0, 0] >= lambda_c else 0.0
    return float(X[below[0]] / geo.R)


#: A profile's u0 = u(X[0]) at most this fraction of its largest |u| is
#: zero (no displacement at the cell edge along the line), not a value to
#: normalise by: the convergence check's update tolerance (a converged u is
#: known to 1e-8 of its largest value).  Measured on β = 1 equators, where
#: u0 is zero by symmetry: |u0| / max |u| = 7.7e-17 (axisymmetric, P2),
#: 2.0e-13 (octant, nested) and 7.4e-11 (octant, 11 k DOFs, P2 load
#: stepping; the former bound 1e-12 took that for a displacement and gave
#: X_c "> 5R" where the nested solve of the same case gave None).
U0_ZERO = UPDATE_TOLERANCE


def zero_at_cell(u) -> bool:
    """Whether the profile ``u``'s value at the cell, u[0], is zero to
    within :data:`U0_ZERO` of its largest |u|."""
    u = np.asarray(u)
    return bool(abs(u[0]) <= U0_ZERO * np.abs(u).max(initial=0.0))


def sensing_distance(X, u, level=0.1):
    """X_c where the profile u(X)/u(X[0]) first falls to ``level`` (NOTES 11).
    A profile that stays above ``level`` out to the last point was measured
    to reach beyond it: the censored value ``{"bound": ">", "value": X[-1]}``
    (:func:`fibrousx.results.censored`).  None where u(X[0]) = 0
    (:func:`zero_at_cell`: no displacement at the cell edge along this
    line, X_c is undefined)."""
    u = np.asarray(u)
    if zero_at_cell(u):
        return None
    ratio = u / u[0]
    below = np.flatnonzero(ratio <= level)
    if len(below) == 0:
        return censored(X[-1])
    i = below[0]
    return float(np.interp(level, [ratio[i], ratio[i - 1]], [X[i], X[i - 1]]))
