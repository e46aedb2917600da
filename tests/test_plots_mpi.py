"""Plots under MPI draw every rank's cells (issue 13, section 5): the
contour fields of Fig. 3/4 (aligned regions) and Fig. 6 (strain and fibre
direction) are gathered on rank 0, and under mpirun -n 2 they hold the same
cells and values as the serial run's."""

import numpy as np
import pytest
from mpi4py import MPI
from test_failures import case_dict

from fibrousx.case import Case
from fibrousx.run import run
from fibrousx.studies import fig3, fig6

pytestmark = [pytest.mark.mpi, pytest.mark.skipif(MPI.COMM_WORLD.size != 2, reason="needs mpirun -n 2")]


def fields(comm, out):
    kept = []
    run(Case.from_dict(case_dict("c")), out, comm=comm, fields=False, quiet=True,
        on_converged=lambda problem, results: kept.append((fig3.aligned_field(problem),
                                                            fig6._strain_field(problem))))
    return kept[0]


def cell_values(triangles, points, values):
    """Each triangle as its sorted vertex coordinates, with its value, in a
    partition-independent order."""
    keys = np.sort(np.round(points[triangles].reshape(len(triangles), -1), 10), axis=1)
    order = np.lexsort(keys.T)
    return keys[order], values[order]


def test_contour_fields_gather_every_ranks_cells(tmp_path_factory):
    comm = MPI.COMM_WORLD
    out = comm.bcast(str(tmp_path_factory.mktemp("plots")) if comm.rank == 0 else None, root=0)
    aligned, strain = fields(comm, f"{out}/mpi")
    local_cells = comm.allgather(strain is None)  # rank 1 holds nothing
    assert local_cells == [False, True]
    if comm.rank == 0:
        serial_aligned, serial_strain = fields(MPI.COMM_SELF, f"{out}/serial")
        assert len(aligned.triangles) == len(serial_aligned.triangles)  # was rank 0's cells only
        for parallel, serial, name in ((aligned, serial_aligned, "largest_stretch"), (strain, serial_strain, "strain")):
            keys, values = cell_values(parallel.triangles, parallel.points, getattr(parallel, name))
            serial_keys, serial_values = cell_values(serial.triangles, serial.points, getattr(serial, name))
            assert np.array_equal(keys, serial_keys)
            # measured largest difference 4.4e-16 (round-off of the eigenvalues); tolerance 1.5e-15
            print(f"{name}: {len(values)} cells, largest difference {np.abs(values - serial_values).max():.1e}")
            assert np.allclose(values, serial_values, rtol=0, atol=1.5e-15)
        assert len(strain.midpoints) == len(strain.direction) == len(strain.triangles)
