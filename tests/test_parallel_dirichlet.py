"""The cell interface's Dirichlet data agree on every rank
(:func:`fibrousx.problem.interpolate_on_cells`), on a partition chosen to
trigger the fault it fixes: the cells given are all on one rank, and some of
their DOFs are owned by a rank that holds none of them.  A plain
``Function.interpolate(cells0=...)`` then leaves those owners at 0 and the
ghost update spreads the 0 (under mpirun -n 2 this made a linear solve end
with a free residual of 0.27 of the reaction, depending on the partition)."""

import dolfinx.fem
import dolfinx.mesh
import numpy as np
import pytest
from mpi4py import MPI

from fibrousx.problem import interpolate_on_cells

comm = MPI.COMM_WORLD


def values(x):
    return np.vstack([1.0 + x[0], 2.0 + x[1]])


def cell_dof_errors(g, cells):
    """Largest |g − values| over the DOFs of ``cells`` on this rank, owned or ghost."""
    V = g.function_space
    bs = V.dofmap.index_map_bs
    blocks = np.unique(V.dofmap.list[cells].ravel())
    x = V.tabulate_dof_coordinates()[blocks]
    exact = values(x.T).T
    return np.abs(g.x.array.reshape(-1, bs)[blocks] - exact).max(initial=0.0)


@pytest.mark.mpi
@pytest.mark.skipif(comm.size < 2, reason="needs mpirun -n 2 or more")
def test_interface_data_agree_when_the_owner_holds_no_interface_cell():
    mesh = dolfinx.mesh.create_unit_square(comm, 8, 8)
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", 2, (2,)))
    index_map = V.dofmap.index_map
    local_cells = np.arange(mesh.topology.index_map(2).size_local, dtype=np.int32)
    ghost_blocks = np.unique(V.dofmap.list[local_cells].ravel()) >= index_map.size_local
    # The lowest rank whose cells have DOFs owned by another rank gives all its
    # cells; the others give none, so those owners hold no cell of the set.
    chosen = comm.allreduce(comm.rank if ghost_blocks.any() else comm.size, op=MPI.MIN)
    assert chosen < comm.size
    cells = local_cells if comm.rank == chosen else np.empty(0, dtype=np.int32)

    plain = dolfinx.fem.Function(V)
    plain.interpolate(values, cells0=cells)
    plain.x.scatter_forward()
    # The fault reproduced: on the chosen rank, the DOFs owned elsewhere read 0.
    assert comm.allreduce(cell_dof_errors(plain, cells), op=MPI.MAX) > 1.0

    g = dolfinx.fem.Function(V)
    interpolate_on_cells(g, values, cells)
    # Every rank, owned and ghost DOFs: the interpolated values to round-off
    # (measured 0.0; a P2 space holds the linear field exactly).
    assert comm.allreduce(cell_dof_errors(g, cells), op=MPI.MAX) < 1e-13
    # The owners that hold no chosen cell have the values too.
    bs = V.dofmap.index_map_bs
    owned = g.x.array.reshape(-1, bs)[: index_map.size_local]
    held = np.flatnonzero(np.abs(owned).sum(axis=1))
    exact = values(V.tabulate_dof_coordinates()[held].T).T
    assert np.abs(owned[held] - exact).max(initial=0.0) < 1e-13
    assert comm.allreduce(comm.rank != chosen and held.size > 0, op=MPI.LOR)
