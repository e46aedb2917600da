"""A converged displacement field in a file that reloads on any number of
ranks: ``solution.npz`` of a run folder.

It holds the mesh as it was read (the geometry nodes ``x`` in their input
order, and each cell's nodes in the original cell order, so the file does
not depend on the partition it was written from), the coordinate element's
cell type and degree, and the displacement at the geometry nodes, in the
user's length unit (lengths and displacements alike).  The displacement is
interpolated into the Lagrange space of the geometry's degree first, which
holds it exactly when the element degree is at most the geometry's (a case
of degree 2 has curved, second-order geometry: :class:`fibrousx.case.Case`).
``axisymmetric`` says the coordinates are (r, z), ``mirrors`` which
coordinate planes are symmetry planes (:func:`fibrousx.sampling.mirror_planes`).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
from mpi4py import MPI

from fibrousx import compat
from fibrousx.sampling import mirror_planes


def _node_space(mesh):
    import dolfinx.fem

    return dolfinx.fem.functionspace(mesh, ("Lagrange", compat.coordinate_element(mesh).degree, (mesh.geometry.dim,)))


def _cell_nodes(mesh, V):
    """(input node index, V's DOF) of each local cell's geometry nodes: the
    coordinate element and V's have the same reference layout."""
    nodes = compat.geometry_dofmap(mesh)
    n = mesh.topology.index_map(mesh.topology.dim).size_local
    inputs = np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)[nodes[:n]]
    dofs = np.array([V.dofmap.cell_dofs(c) for c in range(n)], dtype=np.int64).reshape(inputs.shape)
    return inputs, dofs


def save(problem, path):
    """Write ``problem.u`` (converged) and its mesh to ``path`` (rank 0 writes;
    collective)."""
    import dolfinx.fem

    mesh = problem.mesh.mesh
    if problem.degree > compat.coordinate_element(mesh).degree:
        raise ValueError(f"solution file: element degree {problem.degree} above the geometry's "
                         f"{compat.coordinate_element(mesh).degree} (the nodes do not hold the field)")
    V = _node_space(mesh)
    u = dolfinx.fem.Function(V)
    u.interpolate(problem.u)
    inputs, dofs = _cell_nodes(mesh, V)
    gdim, bs = mesh.geometry.dim, V.dofmap.index_map_bs
    n = len(inputs)
    nodes = compat.geometry_dofmap(mesh)[:n]
    parts = mesh.comm.gather((np.asarray(mesh.topology.original_cell_index[:n], dtype=np.int64), inputs,
                              mesh.geometry.x[nodes.ravel(), :gdim],
                              u.x.array.reshape(-1, bs)[dofs.ravel()]), root=0)
    if mesh.comm.rank == 0:
        order = np.concatenate([p[0] for p in parts])
        cells = np.concatenate([p[1] for p in parts])[np.argsort(order)]
        index = np.concatenate([p[1].ravel() for p in parts])
        x = np.zeros((index.max() + 1, gdim))
        values = np.zeros_like(x)
        x[index] = np.concatenate([p[2] for p in parts])
        values[index] = np.concatenate([p[3] for p in parts])
        scale = problem.units.length
        np.savez(path, x=x * scale, cells=cells, u=values * scale, cell_type=mesh.topology.cell_name(),
                 geometry_degree=compat.coordinate_element(mesh).degree, axisymmetric=problem.axisymmetric,
                 mirrors=np.array(mirror_planes(problem.geometry), dtype=int))
    mesh.comm.barrier()


def load(path, comm=MPI.COMM_WORLD):
    """(displacement Function on the file's mesh, partitioned over ``comm``,
    axisymmetric, mirror planes: see :class:`fibrousx.sampling.SymmetryMap`) from a file of :func:`save`; a
    missing or foreign file raises :class:`fibrousx.errors.UserError` naming it."""
    import basix.ufl
    import dolfinx.fem

    from fibrousx.errors import UserError

    path = Path(path)
    try:
        data = np.load(path)
        x, cells, values = data["x"], data["cells"], data["u"]
        cell_type, degree = str(data["cell_type"]), int(data["geometry_degree"])
        axisymmetric, mirrors = bool(data["axisymmetric"]), tuple(int(k) for k in data["mirrors"])
    except FileNotFoundError:
        raise UserError(f"{path}: no such file (a converged `fibrousx run` writes it, unless --no-fields)") from None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:  # truncated: BadZipFile, EOFError
        raise UserError(f"{path}: not a fibrousx solution file, or cut short ({exc})") from None
    gdim = x.shape[1]
    element = basix.ufl.element("Lagrange", cell_type, degree, shape=(gdim,))
    first = comm.rank == 0
    mesh = compat.create_mesh(comm, cells if first else np.zeros((0, cells.shape[1]), dtype=np.int64),
                              x if first else np.zeros((0, gdim)), element)
    V = _node_space(mesh)
    u = dolfinx.fem.Function(V, name="displacement")
    inputs, dofs = _cell_nodes(mesh, V)
    u.x.array.reshape(-1, V.dofmap.index_map_bs)[dofs.ravel()] = values[inputs.ravel()]
    u.x.scatter_forward()
    return u, axisymmetric, mirrors
