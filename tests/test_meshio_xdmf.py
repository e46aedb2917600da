"""Meshes converted once to XDMF/HDF5 and read in parallel (fibrousx.meshing):
the mesh read on N ranks is gmsh's mesh read serially, node by node and tag
by tag."""

import numpy as np
import pytest
from mpi4py import MPI

from fibrousx.geometry import AxisymmetricCell, OctantCell

GEOMETRIES = {"octant": OctantCell(L=6.0, order=2, h_cell=0.5, growth=0.3, h_max=2.0),
              "axisymmetric": AxisymmetricCell.spheroid(alpha=0.5, L=6.0, order=2, h_cell=0.3, growth=0.3)}


def summary(mesh, cell_tags, facet_tags, groups):
    """Cell count, volume, per physical group the number of tagged entities
    and their measure, all reduced over the mesh's ranks."""
    import dolfinx
    import ufl

    comm = mesh.comm
    tdim = mesh.topology.dim
    owned = [mesh.topology.index_map(d).size_local for d in (tdim - 1, tdim)]

    def integral(measure):
        return comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * measure)))

    out = {"cells": comm.allreduce(owned[1]), "volume": integral(ufl.dx(domain=mesh))}
    for name, (dim, tag) in groups.items():
        tags = cell_tags if dim == tdim else facet_tags
        kind = "dx" if dim == tdim else "ds"
        measure = ufl.Measure(kind, domain=mesh, subdomain_data=tags)(tag)
        entities = tags.find(tag)
        out[name] = (comm.allreduce(int((entities < owned[dim == tdim]).sum())), integral(measure))
    return out


def nodes_in_input_order(mesh):
    """Every node's coordinates, rows in the mesh file's order, on every rank."""
    n = mesh.geometry.index_map().size_local
    parts = mesh.comm.allgather((np.asarray(mesh.geometry.input_global_indices[:n]), mesh.geometry.x[:n]))
    out = np.full((mesh.geometry.index_map().size_global, 3), np.nan)
    for index, x in parts:
        out[index] = x
    return out


@pytest.mark.mpi
@pytest.mark.parametrize("kind", sorted(GEOMETRIES))
def test_parallel_read_equals_the_serial_gmsh_mesh(kind):
    """The XDMF mesh on every rank of COMM_WORLD (under mpirun -n 2: each
    rank reads half of the cells and nodes) against gmsh's .msh read on one
    rank by DOLFINx's gmsh reader: the same cells, volume, tagged facets and
    their areas, physical names, and every node at the same place under the
    same input index (so fields saved in input order reload on either)."""
    from fibrousx import compat, meshing

    geo = GEOMETRIES[kind]
    comm = MPI.COMM_WORLD
    converted = meshing.mesh(geo, comm)
    assert converted.path.suffix == ".msh"
    xdmf = comm.bcast(meshing.converted(converted.path), root=0)
    assert xdmf.exists() and xdmf.with_suffix(".h5").exists()
    serial = compat.read_msh(comm.bcast(converted.path, root=0), MPI.COMM_SELF, gdim=geo.dim)
    assert serial[3] == converted.physical_groups
    got = summary(converted.mesh, converted.cell_tags, converted.facet_tags, converted.physical_groups)
    want = summary(*serial)
    assert got.keys() == want.keys()
    assert all(want[k][0] > 0 for k in want if k not in ("cells", "volume"))  # every group has entities
    for key in want:
        # measured: the same quadrature over the same cells in another order, ≤ 1e-14 relative
        np.testing.assert_allclose(got[key], want[key], rtol=1e-12, err_msg=key)
    assert np.array_equal(nodes_in_input_order(converted.mesh), nodes_in_input_order(serial[0]))
    n = converted.mesh.topology.index_map(converted.mesh.topology.dim).size_local
    cells = np.sort(np.concatenate(comm.allgather(np.asarray(converted.mesh.topology.original_cell_index[:n]))))
    assert np.array_equal(cells, np.arange(want["cells"]))


def test_conversion_is_reused(mesh_cache):
    """The converted file is written once and then read, not rewritten."""
    from fibrousx import meshing

    geo = GEOMETRIES["axisymmetric"]
    first = meshing.mesh(geo, MPI.COMM_SELF)
    xdmf = meshing.converted(first.path)
    stamp = xdmf.stat().st_mtime_ns, xdmf.with_suffix(".h5").stat().st_mtime_ns
    meshing.mesh(geo, MPI.COMM_SELF)
    assert (xdmf.stat().st_mtime_ns, xdmf.with_suffix(".h5").stat().st_mtime_ns) == stamp
    assert xdmf.parent == mesh_cache


def test_a_damaged_conversion_is_made_again(mesh_cache):
    """An HDF5 file cut short after it was written (a full disk, an
    interrupted copy: shorter than its superblock's end-of-file address) or
    overwritten is converted again, not read collectively; a conversion by another version
    of the converter is not reused (its name carries the converter's hash)."""
    from fibrousx import meshing

    geo = GEOMETRIES["axisymmetric"]
    first = meshing.mesh(geo, MPI.COMM_SELF)
    xdmf = meshing.converted(first.path)
    assert xdmf.name.endswith(f"-x{meshing.converter_hash()}.xdmf")
    h5 = xdmf.with_suffix(".h5")
    size = h5.stat().st_size
    whole = h5.read_bytes()
    h5.write_bytes(whole[: size // 2])  # the signature kept, the data cut short
    assert not meshing.readable(xdmf)
    h5.write_bytes(b"\0" * 100)
    assert not meshing.readable(xdmf)
    again = meshing.mesh(geo, MPI.COMM_SELF)
    assert meshing.readable(xdmf) and h5.stat().st_size == size
    assert again.mesh.topology.index_map(2).size_global == first.mesh.topology.index_map(2).size_global
